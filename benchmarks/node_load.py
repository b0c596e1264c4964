"""One convoy node under a fleet's load, with simulated neighbours (``scripts/bench``).

The real ``convoy_node`` executable runs as ``ros2 run`` would start it, in
its robot's namespace. A feeder process plays the rest of the fleet at the
control rate: every neighbour's odometry and desired velocity (their
controllers are alive) or, with the compact transport, every neighbour's
fleet state at its rate (and with a fleet summary every fifth or so also
on its summary topic), the target's pose, and robot1's odometry,
integrated from robot1's own cmd_vel as a unicycle would move. The
neighbours stand on the standoff circle around a static target, robot1
starts a little off its place, so the QP has neighbours within R to avoid.

Measured: the convoy node's CPU (utime + stime from /proc over the
measured window, after a warm-up) as a fraction of one core; and, by a
probe node of its own, the time from each of robot1's odometry messages
arriving at the probe's subscription to the next cmd_vel arriving (both
on the loopback, the node's tick and both transports in between).
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from lttconvoy_ros.core.params import ConvoyParams
from lttconvoy_ros.core.qp.standoff import standoff_radii
from lttconvoy_ros.recording import schema

SENSING_RADIUS_M = 4.4
INPUT_LIMIT = 0.2


def robot_names(neighbours: int) -> list[str]:
    return [f'robot{k + 1}' for k in range(neighbours + 1)]


def ring(neighbours: int) -> np.ndarray:
    """(N + 1, 2) starts, m: everyone on the standoff circle of N + 1 robots
    around the target at the origin, robot1 0.5 m outside its place."""
    params = ConvoyParams(sensing_radius=SENSING_RADIUS_M, input_limit=INPUT_LIMIT)  # the node's defaults else
    rho, _ = standoff_radii(params, neighbours + 1)
    angles = 2 * math.pi * np.arange(neighbours + 1) / (neighbours + 1)
    points = rho * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    points[0] *= (rho + 0.5) / rho
    return points


def node_load(neighbours: int, duration_s: float, rate_hz: float = 20.0, warmup_s: float = 5.0,
              transport: str = 'odometry', fleet_state_rate_hz: float = 10.0,
              state_rate_hz: float = 0.0, fleet_summary_rate_hz: float = 0.0, floor: bool = False,
              callbacks: bool = False) -> dict[str, Any]:
    """The convoy node's CPU and the probe's latency with ``neighbours``
    simulated neighbours at ``rate_hz``, heard by ``transport`` (the node's
    neighbour_transport; fleet_state at ``fleet_state_rate_hz``, and a
    summary at ``fleet_summary_rate_hz`` if > 0), its state published at
    ``state_rate_hz`` (0: every tick). ``floor``: the transport floor
    (:mod:`.node_floor`, fleet_state only) in its place; ``callbacks``: the
    node started through :mod:`.node_callbacks`, each callback's CPU in the
    result's 'callbacks'. Must run network-isolated."""
    from lttconvoy_ros.core.errors import FleetError
    from lttconvoy_ros.fleet.isolation import is_isolated

    from . import node_callbacks
    from .node_timing import LatencyProbe, command_latencies_ms

    if not is_isolated():
        raise FleetError('node_load starts DDS: run it network-isolated (scripts/isolated, or scripts/bench)')
    names = robot_names(neighbours)
    binary = Path(sys.executable).parent / 'convoy_node'
    node_command = [str(binary), '--ros-args', '-r', '__ns:=/robot1', '-p', f'fleet:=[{",".join(names)}]',
                    '-p', 'start_enabled:=true',
                    '-p', f'sensing_radius:={SENSING_RADIUS_M}', '-p', f'input_limit:={INPUT_LIMIT}',
                    '-p', f'control_rate_hz:={rate_hz}', '-p', 'startup_wait_s:=2.0',
                    '-p', f'neighbour_transport:={transport}', '-p', f'fleet_state_rate_hz:={fleet_state_rate_hz}',
                    '-p', f'state_rate_hz:={state_rate_hz}', '-p', f'fleet_summary_rate_hz:={fleet_summary_rate_hz}',
                    '--log-level', 'warn']
    if floor:
        node_command = [sys.executable, '-m', 'benchmarks.node_floor', str(neighbours), str(rate_hz),
                        str(fleet_state_rate_hz), str(fleet_summary_rate_hz), str(state_rate_hz)]
    scratch = tempfile.TemporaryDirectory(prefix='lttconvoy-callbacks-') if callbacks else None
    callback_file = None if scratch is None else Path(scratch.name) / 'callbacks.json'
    if callback_file is not None:
        node_command = [sys.executable, '-m', 'benchmarks.node_callbacks', str(callback_file)] + node_command[1:]
    feeder_command = [sys.executable, '-m', 'benchmarks.node_load', str(neighbours), str(rate_hz),
                      str(duration_s + warmup_s + 5.0), transport, str(fleet_state_rate_hz), str(fleet_summary_rate_hz)]
    quiet = dict(stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    with LatencyProbe('robot1', arrival=True) as probe:
        feeder = subprocess.Popen(feeder_command, **quiet)
        node = subprocess.Popen(node_command, **quiet)
        try:
            time.sleep(warmup_s)
            cpu_start, wall_start = _cpu_s(node.pid), time.monotonic()
            first_command = len(probe.command_ns)
            time.sleep(duration_s)
            cpu_end, wall_end = _cpu_s(node.pid), time.monotonic()
            commands = list(probe.command_ns[first_command:])
            odometry = list(probe.odometry_ns)
            if callbacks:  # the window's last calls written out before the node stops
                time.sleep(1.5 * node_callbacks.WRITE_PERIOD_S)
        finally:
            for process in (node, feeder):
                process.send_signal(2)
            errors = [process.communicate(timeout=20)[1] for process in (node, feeder)]
    wire = command_latencies_ms(odometry, commands)
    by_callback = None
    if scratch is not None and callback_file is not None:
        by_callback = node_callbacks.summary(callback_file, wall_start, wall_end) if callback_file.exists() else None
        scratch.cleanup()
    if not len(wire) or cpu_start is None or cpu_end is None or (callbacks and by_callback is None):
        return {'neighbours': neighbours, 'transport': transport,
                'error': 'no commands measured: ' + ' | '.join(e[-500:] for e in errors)}
    window = wall_end - wall_start
    return {'neighbours': neighbours, 'transport': transport, 'floor': floor,
            'fleet_state_rate_hz': fleet_state_rate_hz if transport == 'fleet_state' else None,
            'state_rate_hz': state_rate_hz, 'fleet_summary_rate_hz': fleet_summary_rate_hz,
            'rate_hz': rate_hz, 'duration_s': round(window, 2),
            'cpu_fraction': (cpu_end - cpu_start) / window, 'commands_per_s': len(commands) / window,
            'latency_p50_ms': float(np.percentile(wire, 50)), 'latency_p99_ms': float(np.percentile(wire, 99)),
            'latency_max_ms': float(np.max(wire)), **({'callbacks': by_callback} if callbacks else {})}


def _cpu_s(pid: int) -> float | None:
    """utime + stime of a process so far, seconds (None once it is gone)."""
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def feed(neighbours: int, rate_hz: float, duration_s: float, transport: str, fleet_state_rate_hz: float,
         fleet_summary_rate_hz: float = 0.0) -> None:
    """The feeder process: the fleet around robot1 for ``duration_s``, then exit.

    Long because it is one self-contained node: its publishers, its
    unicycle and its timer."""
    import rclpy
    from geometry_msgs.msg import PoseStamped, Twist, Vector3Stamped
    from nav_msgs.msg import Odometry
    from rclpy.qos import qos_profile_sensor_data

    from lttconvoy_ros.nodes.convoy_io import COMMAND_QOS, STATE_QOS

    rclpy.init()
    node = rclpy.create_node('lttconvoy_feeder')
    names, points = robot_names(neighbours), ring(neighbours)
    headings = np.arctan2(points[:, 1], points[:, 0]) + math.pi / 2
    odometry = [node.create_publisher(Odometry, schema.odom_topic(name), qos_profile_sensor_data) for name in names]
    desired = [node.create_publisher(Vector3Stamped, schema.desired_velocity_topic(name), STATE_QOS)
               for name in names[1:]]
    states = _FleetStates(node, names[1:], fleet_state_rate_hz, fleet_summary_rate_hz)
    target = node.create_publisher(PoseStamped, '/target/pose', qos_profile_sensor_data)
    command = {'v': 0.0, 'omega': 0.0}

    def on_command(msg: Twist) -> None:
        command['v'], command['omega'] = msg.linear.x, msg.angular.z

    node.create_subscription(Twist, schema.cmd_vel_topic('robot1'), on_command, COMMAND_QOS)
    period_s = 1.0 / rate_hz
    compact = transport == 'fleet_state'

    def publish_states() -> None:
        if rclpy.ok():
            states.publish(node.get_clock().now().to_msg(), points[1:], headings[1:])

    def publish() -> None:
        if not rclpy.ok():  # stopping: the context is going away
            return
        headings[0] += command['omega'] * period_s
        points[0] += command['v'] * period_s * np.array([math.cos(headings[0]), math.sin(headings[0])])
        stamp = node.get_clock().now().to_msg()
        pose = PoseStamped()
        pose.header.stamp, pose.header.frame_id = stamp, schema.WORLD_FRAME
        target.publish(pose)
        for k in range(0 if compact else len(names) - 1, -1, -1):  # robot1 last: its tick sees this round's
            odometry[k].publish(_odometry(stamp, points[k], headings[k]))
            if k:
                alive = Vector3Stamped()
                alive.header.stamp, alive.header.frame_id = stamp, schema.WORLD_FRAME
                desired[k - 1].publish(alive)

    node.create_timer(period_s, publish)
    if compact:
        node.create_timer(1.0 / fleet_state_rate_hz, publish_states)
    _spin_for(node, duration_s)


class _FleetStates:
    """The neighbours' fleet states, and with a summary rate every so many a copy on their summary topics."""

    def __init__(self, node: Any, names: list[str], rate_hz: float, summary_rate_hz: float) -> None:
        from rclpy.qos import qos_profile_sensor_data
        from sensor_msgs.msg import MultiDOFJointState

        self.names = names
        self.states = [node.create_publisher(MultiDOFJointState, schema.fleet_state_topic(name),
                                             qos_profile_sensor_data) for name in names]
        self.summaries = [node.create_publisher(MultiDOFJointState, schema.robot_topic(name, schema.FLEET_SUMMARY),
                                                qos_profile_sensor_data) for name in names] if summary_rate_hz else []
        self.every = max(1, round(rate_hz / summary_rate_hz)) if summary_rate_hz else 0
        self.sent = 0

    def publish(self, stamp: Any, points: np.ndarray, headings: np.ndarray) -> None:
        self.sent += 1
        summary = bool(self.every) and self.sent % self.every == 0
        for k, name in enumerate(self.names):
            msg = _fleet_state(stamp, name, points[k], headings[k])
            self.states[k].publish(msg)
            if summary:
                self.summaries[k].publish(msg)


def _spin_for(node: Any, duration_s: float) -> None:
    """Spin ``node`` for ``duration_s`` (or until stopped), then shut down."""
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    executor = SingleThreadedExecutor()
    executor.add_node(node)
    deadline = time.monotonic() + duration_s
    try:
        while rclpy.ok() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def _odometry(stamp: Any, point: np.ndarray, heading: float) -> Any:
    from nav_msgs.msg import Odometry

    msg = Odometry()
    msg.header.stamp, msg.header.frame_id = stamp, schema.WORLD_FRAME
    msg.pose.pose.position.x, msg.pose.pose.position.y = float(point[0]), float(point[1])
    msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = math.sin(heading / 2), math.cos(heading / 2)
    return msg


def _fleet_state(stamp: Any, name: str, point: np.ndarray, heading: float) -> Any:
    """A neighbour's fleet state: alive (u* = 0), standing on its place."""
    from geometry_msgs.msg import Transform, Twist
    from sensor_msgs.msg import MultiDOFJointState

    msg = MultiDOFJointState()
    msg.header.stamp, msg.header.frame_id = stamp, schema.WORLD_FRAME
    msg.joint_names = [schema.child_frame(name)]
    pose = Transform()
    pose.translation.x, pose.translation.y = float(point[0]), float(point[1])
    pose.rotation.z, pose.rotation.w = math.sin(heading / 2), math.cos(heading / 2)
    msg.transforms, msg.twist = [pose], [Twist()]
    return msg


if __name__ == '__main__':
    feed(int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3]), sys.argv[4], float(sys.argv[5]), float(sys.argv[6]))
