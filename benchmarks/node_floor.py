"""The transport floor of a convoy node (``scripts/bench``'s node-load rows).

What rclpy and DDS alone cost a convoy node of robot1 with the WiFi set-up
(docs/scale.md): a node in robot1's namespace, on the same executor, with
the convoy node's subscriptions (its own odometry, the target, every
neighbour's fleet state and summary, the enable topics; raw, with the
convoy node's QoS) and its publishes (on each own odometry a cmd_vel and a
u*; the fleet state and the summary at their rates, the state and v_hat at
the state's rate, the diagnostics summary once a second; no markers, which
the convoy node sends only to a subscriber), each message a fixed one
serialized once. Its callbacks do nothing else: no parsing, no checks, no
control step. Run in place of the convoy node, against the same feeder and
probe, its CPU and latency are the part of the convoy node's that the
package's own Python does not add.
"""

from __future__ import annotations

import sys
from functools import partial
from typing import Any


def floor_node(neighbours: int, rate_hz: float, fleet_state_rate_hz: float, summary_rate_hz: float,
               state_rate_hz: float, **node_options: Any) -> Any:
    """The floor node of robot1 among ``neighbours`` (robot2...); rates in
    Hz; ``node_options`` go to rclpy's Node (e.g. its context).

    Long because it is one self-contained node: its subscriptions, its
    publishers and the one callback that publishes."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import PoseStamped, Twist, Vector3Stamped
    from nav_msgs.msg import Odometry
    from rclpy.node import Node
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import MultiDOFJointState
    from std_msgs.msg import Bool

    from lttconvoy_ros.nodes.convoy_io import COMMAND_QOS, ENABLE_QOS, STATE_QOS
    from lttconvoy_ros.nodes.wire import write_fleet_state, write_twist, write_vector
    from lttconvoy_ros.recording import schema

    from .node_load import robot_names

    node = Node('convoy_node', namespace='/robot1', **node_options)
    names = robot_names(neighbours)
    for name in names[1:]:
        for topic in (schema.FLEET_STATE, schema.FLEET_SUMMARY):
            node.create_subscription(MultiDOFJointState, schema.robot_topic(name, topic), partial(_ignore, name),
                                     qos_profile_sensor_data, raw=True)
    node.create_subscription(PoseStamped, '/target/pose', partial(_ignore, 'target'), qos_profile_sensor_data,
                             raw=True)
    for topic in (schema.ENABLE, f'/{schema.ENABLE}'):
        node.create_subscription(Bool, topic, partial(_ignore, 'enable'), ENABLE_QOS)
    command = node.create_publisher(Twist, schema.CMD_VEL, COMMAND_QOS)
    u_star = node.create_publisher(Vector3Stamped, schema.DESIRED_VELOCITY, STATE_QOS)
    fleet_state = node.create_publisher(MultiDOFJointState, schema.FLEET_STATE, qos_profile_sensor_data)
    summary = node.create_publisher(MultiDOFJointState, schema.FLEET_SUMMARY, qos_profile_sensor_data)
    state = node.create_publisher(DiagnosticArray, schema.CONTROLLER_STATE, STATE_QOS)
    estimate = node.create_publisher(Vector3Stamped, schema.VELOCITY_ESTIMATE, STATE_QOS)
    diagnostics = node.create_publisher(DiagnosticArray, schema.DIAGNOSTICS_TOPIC, STATE_QOS)
    twist = write_twist((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    vector = write_vector(0, schema.WORLD_FRAME, (0.0, 0.0, 0.0))
    pose = write_fleet_state(0, schema.WORLD_FRAME, schema.child_frame('robot1'), (0.0, 0.0, 0.0),
                             (0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0))
    report = DiagnosticArray()  # about the size of the convoy node's state: a dozen key-values
    report.status = [DiagnosticStatus(name='robot1/convoy_node', message='ok',
                                      values=[KeyValue(key=f'key_{k}', value='0.000') for k in range(12)])]
    every = {'fleet state': max(1, round(rate_hz / fleet_state_rate_hz)),
             'summary': max(1, round(rate_hz / summary_rate_hz)) if summary_rate_hz else 0,
             'state': max(1, round(rate_hz / state_rate_hz)) if state_rate_hz else 1}
    ticks = {'count': 0}

    def on_odometry(_: bytes) -> None:
        ticks['count'] += 1
        count = ticks['count']
        command.publish(twist)
        u_star.publish(vector)
        if count % every['fleet state'] == 0:
            fleet_state.publish(pose)
        if every['summary'] and count % every['summary'] == 0:
            summary.publish(pose)
        if count % every['state'] == 0:
            state.publish(report)
            estimate.publish(vector)

    node.create_subscription(Odometry, schema.ODOM, on_odometry, qos_profile_sensor_data, raw=True)
    node.create_timer(1.0, lambda: diagnostics.publish(report))
    return node


def _ignore(what: str, message: Any) -> None:
    """A floor callback: the message is taken and dropped."""


if __name__ == '__main__':
    from lttconvoy_ros.nodes.common import run_node

    count, rate, fleet_rate, summary_rate, state_rate = sys.argv[1:6]
    sys.exit(run_node(partial(floor_node, int(count), float(rate), float(fleet_rate), float(summary_rate),
                              float(state_rate)), args=sys.argv[6:], events_executor=True))
