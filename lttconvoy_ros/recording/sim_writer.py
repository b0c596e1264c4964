"""Write a simulator run as the same rosbag2 MCAP recording the ROS fleet makes."""

from __future__ import annotations

from pathlib import Path

from ..core.simulator import SimResult
from ..core.vocabulary import RobotModel
from . import bag
from . import schema as topics
from .schema import DiagnosticKey, DiagnosticLevel, NodeState, diagnostic_values

# Simulated stamps start here (ns) rather than at 0, which ROS treats as "unset".
SIM_EPOCH_NS = 1_000_000_000


def write_sim_recording(result: SimResult, path: str | Path, overwrite: bool = False) -> Path:
    """Write ``result`` to a rosbag2 MCAP directory; returns its path."""
    names = result.robot_names
    n = result.scenario.params.dimension
    frame = topics.WORLD_FRAME
    planar = [RobotModel(robot.model).planar for robot in result.scenario.robots]
    with bag.BagWriter(path, overwrite=overwrite) as writer:
        writer.set_scenario(result.scenario)
        for k, t in enumerate(result.times):
            stamp = SIM_EPOCH_NS + int(round(t * 1e9))
            writer.write(topics.TARGET_POSE_TOPIC, topics.POSE_STAMPED, stamp,
                         bag.pose_stamped(stamp, frame, result.target[k]))
            for i, name in enumerate(names):
                centre = result.poses[k, i, :n]
                yaw = float(result.poses[k, i, n])
                if planar[i]:
                    v, omega = result.commands[k, i]
                    linear, angular = [float(v), 0.0, 0.0], float(omega)
                else:
                    linear, angular = [float(x) for x in result.u[k, i]], 0.0
                writer.write(topics.odom_topic(name), topics.ODOMETRY, stamp,
                             bag.odometry(stamp, frame, topics.child_frame(name), centre, yaw,
                                          linear, angular))
                writer.write(topics.cmd_vel_topic(name), topics.TWIST, stamp,
                             bag.twist(linear, angular))
                state = topics.controller_state_topic(name)
                if result.broken[k, i]:
                    writer.write(state, topics.DIAGNOSTIC_ARRAY, stamp, bag.diagnostic_array(stamp, [(
                        DiagnosticLevel.ERROR, topics.DIAGNOSTIC_PREFIX + name, 'broken down', name,
                        {DiagnosticKey.STATE: NodeState.BROKEN.value, DiagnosticKey.BROKEN: 'true'})]))
                    continue
                writer.write(topics.desired_velocity_topic(name), topics.VECTOR3_STAMPED, stamp,
                             bag.vector3_stamped(stamp, frame, result.u[k, i]))
                writer.write(topics.velocity_estimate_topic(name), topics.VECTOR3_STAMPED, stamp,
                             bag.vector3_stamped(stamp, frame, result.velocity_estimates[k, i]))
                fallback = bool(result.fallback[k, i])
                values = {DiagnosticKey.STATE: NodeState.RUNNING.value,
                          **diagnostic_values(float(result.slack[k, i]), float(result.min_barrier[k, i]),
                                              fallback, '', 'fallback' if fallback else 'solved')}
                writer.write(state, topics.DIAGNOSTIC_ARRAY, stamp, bag.diagnostic_array(stamp, [(
                    DiagnosticLevel.WARN if fallback else DiagnosticLevel.OK, topics.DIAGNOSTIC_PREFIX + name,
                    'QP fallback' if fallback else 'ok', name, values)]))
    return Path(path)


