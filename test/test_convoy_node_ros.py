"""The convoy node as a ROS 2 citizen over DDS: namespaces, the enable step,
input message types and frames, one clock under use_sim_time, the summary
on /diagnostics and the RViz markers."""

from __future__ import annotations

import math
import time
from typing import Any

import pytest
from conftest import dds_test

pytestmark = dds_test
rclpy = pytest.importorskip('rclpy', reason='rclpy is installed by scripts/setup')

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, Twist  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data  # noqa: E402
from ros_harness import FLEET, Feeder, collect, convoy_node, odometry, status_of, wait_for, wait_for_more  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from std_msgs.msg import Bool  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def moving(command: Twist) -> bool:
    return abs(command.linear.x) > 1e-6 or abs(command.angular.z) > 1e-6


def solved(states: list[DiagnosticArray]) -> bool:
    return any(status_of(d).get('qp_status') == 'solved' for d in states)


def test_nested_namespaces_find_the_neighbours_under_the_fleet_namespace(ros):
    commands = collect(ros, Twist, '/fleet/a/cmd_vel')
    states = collect(ros, DiagnosticArray, '/fleet/a/convoy/state')
    node = convoy_node(ros, namespace='/fleet/a')
    Feeder(ros, FLEET, fleet_namespace='/fleet')
    wait_for(lambda: solved(states), what='a solved step in /fleet/a')
    wait_for(lambda: any(moving(c) for c in commands), what='a moving command on /fleet/a/cmd_vel')
    assert node.robot == 'a' and node.fleet_namespace == '/fleet'
    # Both neighbours were heard on /fleet/<name>/odom.
    assert {'b', 'c'} <= set(node.tracks)


def holds(states: list[DiagnosticArray], commands: list[Twist], what: str) -> None:
    """The node reports 'disabled' and its next 20 commands (and all before) are zero."""
    wait_for(lambda: any(status_of(d).get('state') == 'disabled' for d in states), what=f'the disabled state: {what}')
    wait_for_more(commands, 20)
    assert commands and not any(moving(c) for c in commands), f'a command moved: {what}'


def test_nothing_moves_until_enabled_and_a_fleet_stop_holds_every_robot(ros):
    commands = collect(ros, Twist, '/a/cmd_vel')
    states = collect(ros, DiagnosticArray, '/a/convoy/state')
    convoy_node(ros, start_enabled=False)
    Feeder(ros, FLEET)
    holds(states, commands, 'before the enable')
    fleet_enable = ros.probe.create_publisher(Bool, '/convoy/enable', LATCHED)
    fleet_enable.publish(Bool(data=True))
    wait_for(lambda: any(moving(c) for c in commands), what='motion after the fleet enable')
    # The robot's own topic: the newest word decides.
    ros.probe.create_publisher(Bool, '/a/convoy/enable', LATCHED).publish(Bool(data=False))
    wait_for(lambda: status_of(states[-1]).get('state') == 'disabled', what='disabled again')
    held_from = len(commands)
    wait_for_more(commands, 20)
    assert not any(moving(c) for c in commands[held_from + 1:]), 'a command moved after the stop'
    fleet_enable.publish(Bool(data=True))
    wait_for(lambda: any(moving(c) for c in commands[held_from:]), what='motion after enabling again')


def test_a_node_started_after_a_fleet_stop_holds(ros):
    """The fleet stop is latched: a node that starts later hears it."""
    ros.probe.create_publisher(Bool, '/convoy/enable', LATCHED).publish(Bool(data=False))
    states = collect(ros, DiagnosticArray, '/a/convoy/state')
    commands = collect(ros, Twist, '/a/cmd_vel')
    convoy_node(ros, start_enabled=True)
    Feeder(ros, FLEET)
    holds(states, commands, 'the latched stop')


def test_pose_with_covariance_input_and_a_world_frame_parameter(ros):
    states = collect(ros, DiagnosticArray, '/a/convoy/state')
    node = convoy_node(ros, pose_type='pose_with_covariance', world_frame='odom')
    Feeder(ros, FLEET, pose_type=PoseWithCovarianceStamped, frame='odom')
    wait_for(lambda: solved(states), what='a solved step from PoseWithCovarianceStamped in frame odom')
    assert node.dropped == 0


def test_poses_in_another_frame_than_the_world_frame_are_dropped_and_named(ros):
    summaries = collect(ros, DiagnosticArray, '/diagnostics')
    node = convoy_node(ros, world_frame='odom')
    Feeder(ros, FLEET, frame='map')
    wait_for(lambda: node.dropped >= 3, what='dropped messages')
    wait_for(lambda: any('frame' in status_of(d).get('last_fault', '') for d in summaries), what='the fault named')


def test_one_clock_under_use_sim_time(ros):
    """A simulated clock at 1000 s: poses stamped in simulated time are used;
    poses stamped with the wall clock are from the node's future and dropped."""
    sim = {'now_s': 1000.0, 'wall_stamps': False}
    clock = ros.probe.create_publisher(Clock, '/clock', 10)
    pubs = {name: ros.probe.create_publisher(Odometry, f'/{name}/odom', qos_profile_sensor_data) for name in FLEET}
    target = ros.probe.create_publisher(PoseStamped, '/target/pose', qos_profile_sensor_data)

    def publish() -> None:
        sim['now_s'] += 0.05
        seconds = sim['now_s']
        stamp = rclpy.time.Time(seconds=seconds).to_msg()
        clock.publish(Clock(clock=stamp))
        for name, (x, y) in FLEET.items():
            msg = odometry(ros.probe, x, y)
            if not sim['wall_stamps']:
                msg.header.stamp = stamp
            pubs[name].publish(msg)
        pose = PoseStamped()
        pose.header.frame_id = 'map'
        pose.header.stamp = stamp if not sim['wall_stamps'] else ros.probe.get_clock().now().to_msg()
        pose.pose.position.x = pose.pose.position.y = 1.0
        target.publish(pose)

    ros.probe.create_timer(0.05, publish)
    states = collect(ros, DiagnosticArray, '/a/convoy/state')
    node = convoy_node(ros, use_sim_time=True)
    wait_for(lambda: solved(states), what='a solved step on simulated time')
    assert 999.0 < node.get_clock().now().nanoseconds * 1e-9 < 2000.0
    dropped = node.dropped
    sim['wall_stamps'] = True
    wait_for(lambda: node.dropped >= dropped + 3, what='wall-clock stamps dropped as future')
    wait_for(lambda: status_of(states[-1]).get('state') in ('stale own odometry', 'stale target pose'),
             what='a stop on stale input (simulated seconds)')


def test_a_summary_about_once_a_second_and_the_per_tick_state_apart(ros):
    summaries = collect(ros, DiagnosticArray, '/diagnostics')
    states = collect(ros, DiagnosticArray, '/a/convoy/state')
    convoy_node(ros)
    Feeder(ros, FLEET)
    mine = lambda: [d for d in summaries if d.status[0].name == 'lttconvoy/a']  # noqa: E731
    wait_for(lambda: len(mine()) >= 4, timeout_s=15.0, what='four summaries')
    first, last = mine()[1], mine()[-1]
    span_s = (last.header.stamp.sec - first.header.stamp.sec) + (last.header.stamp.nanosec -
                                                                  first.header.stamp.nanosec) * 1e-9
    periods = len(mine()) - 2
    assert 0.8 < span_s / periods < 1.25, (span_s, periods)
    values = status_of(last)
    assert {'state', 'enabled', 'odometry_hz', 'target_hz', 'command_hz', 'dropped_messages',
            'fallbacks', 'last_fault'} <= set(values)
    assert float(values['odometry_hz']) > 5.0 and float(values['command_hz']) > 5.0
    # The per-tick state goes elsewhere, at the control rate.
    assert len(states) > 5 * len(mine())


def test_rviz_markers_show_circles_the_hull_and_the_target(ros):
    """On the robot's own topic, and on the fleet's (/convoy/markers: the
    one topic the shipped RViz and Foxglove views show), the same view."""
    markers = collect(ros, MarkerArray, '/a/convoy/markers')
    fleet_markers = collect(ros, MarkerArray, '/convoy/markers')
    convoy_node(ros, formulation='standoff')
    Feeder(ros, FLEET)
    array = wait_for(lambda: next((m for m in markers if len(m.markers) >= 6), None), what='a full marker array')
    shared = wait_for(lambda: next((m for m in fleet_markers if len(m.markers) >= 6), None),
                      what='a full marker array on the fleet topic')
    assert {(m.ns, m.type) for m in shared.markers} == {(m.ns, m.type) for m in array.markers}
    kinds = [m.type for m in array.markers]
    assert all(m.ns == 'lttconvoy/a' and m.header.frame_id == 'map' for m in array.markers)
    assert Marker.SPHERE in kinds and Marker.ARROW in kinds and kinds.count(Marker.LINE_STRIP) >= 5
    assert len({m.id for m in array.markers}) == len(array.markers)
    points: list[Any] = [p for m in array.markers for p in m.points]
    assert points and all(math.isfinite(v) for p in points for v in (p.x, p.y, p.z))


def test_a_node_holds_still_until_every_robot_of_the_fleet_is_heard(ros):
    """A neighbour whose pose has not arrived is invisible to the QP: at
    start-up the node waits for it (zero commands, state starting)."""
    commands = collect(ros, Twist, '/a/cmd_vel')
    states = collect(ros, DiagnosticArray, '/a/convoy/state')
    convoy_node(ros, startup_wait_s=60.0)
    feeder = Feeder(ros, FLEET)
    feeder.silent.add('c')
    wait_for(lambda: any("no pose yet from ['c']" in d.status[0].message for d in states), what='the wait for c')
    wait_for_more(commands, 20)
    assert commands and not any(moving(c) for c in commands), 'moved before c was heard'
    feeder.silent.discard('c')
    wait_for(lambda: any(moving(c) for c in commands), what='a moving command once c is heard')


def test_after_the_start_up_wait_a_node_convoys_without_a_robot_never_heard(ros):
    commands = collect(ros, Twist, '/a/cmd_vel')
    convoy_node(ros, startup_wait_s=1.0)
    feeder = Feeder(ros, FLEET)
    feeder.silent.add('c')
    wait_for(lambda: any(moving(c) for c in commands), what='a moving command after the wait')


def test_once_a_stop_is_requested_the_node_neither_ticks_nor_takes_messages(ros):
    """What arrives after SIGINT/SIGTERM is left alone (run_node answers
    through watch_stop), so that a backlog on a busy machine cannot hold the
    node in its spin past its stop deadline."""
    commands = collect(ros, Twist, '/a/cmd_vel')
    node = convoy_node(ros)
    Feeder(ros, FLEET)
    wait_for(lambda: any(moving(c) for c in commands), what='a moving command')
    node.watch_stop(lambda: True)
    stamp = node.tracks['a'].stamp_ns
    count = len(commands)
    time.sleep(0.5)  # ten odometry periods
    assert node.tracks['a'].stamp_ns == stamp and len(commands) <= count + 1
