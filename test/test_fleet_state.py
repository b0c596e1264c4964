"""The compact fleet transport over DDS (``neighbour_transport: fleet_state``):
a node hears the other robots only in their convoy/fleet_state (pose and
u* in one sensor_msgs/MultiDOFJointState), sends its own, treats a robot
without a u* as not cooperating, and drops bad states without losing the
real neighbour."""

from __future__ import annotations

import math
from typing import Any

import pytest
from conftest import dds_test

pytestmark = dds_test
rclpy = pytest.importorskip('rclpy', reason='rclpy is installed by scripts/setup')

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import Transform, Twist  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.qos import qos_profile_sensor_data  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from ros_harness import (  # noqa: E402
    Feeder,
    collect,
    convoy_node,
    odometry,
    record_steps,
    status_of,
    wait_for,
    wait_for_more,
)
from sensor_msgs.msg import MultiDOFJointState  # noqa: E402

from lttconvoy_ros.core.full_rate import FullRateRange  # noqa: E402

COMPACT = dict(neighbour_transport='fleet_state', fleet_state_rate_hz=10.0, formulation='standoff')


def fleet_state(node: Any, robot: str, x: float, y: float, u: tuple[float, float] | None = (0.0, 0.0),
                frame: str = 'map', body: str | None = None) -> MultiDOFJointState:
    msg = MultiDOFJointState()
    msg.header.stamp = node.get_clock().now().to_msg()
    msg.header.frame_id = frame
    msg.joint_names = [body or f'{robot}/base_link']
    transform = Transform()
    transform.translation.x, transform.translation.y = x, y
    transform.rotation.w = 1.0
    msg.transforms = [transform]
    if u is not None:
        twist = Twist()
        twist.linear.x, twist.linear.y = u
        msg.twist = [twist]
    return msg


class StateFeeder:
    """The neighbours' convoy nodes as the compact transport sends them: their
    fleet state at 10 Hz (and with ``summary_every`` every that many a copy
    on their fleet summary); ``velocities`` (m/s) move them."""

    def __init__(self, ros: Any, positions: dict[str, tuple[float, float]], summary_every: int = 0) -> None:
        self.ros, self.positions = ros, dict(positions)
        self.velocities: dict[str, tuple[float, float]] = {}
        self.without_u: set[str] = set()
        self.pubs = {name: ros.probe.create_publisher(MultiDOFJointState, f'/{name}/convoy/fleet_state',
                                                      qos_profile_sensor_data) for name in positions}
        self.summaries = {name: ros.probe.create_publisher(MultiDOFJointState, f'/{name}/convoy/fleet_summary',
                                                           qos_profile_sensor_data) for name in positions}
        self.summary_every, self.sent = summary_every, 0
        ros.probe.create_timer(0.1, self.publish)

    def publish(self) -> None:
        self.sent += 1
        for name, (x, y) in list(self.positions.items()):
            vx, vy = self.velocities.get(name, (0.0, 0.0))
            self.positions[name] = x, y = x + 0.1 * vx, y + 0.1 * vy
            u = None if name in self.without_u else (0.0, 0.0)
            msg = fleet_state(self.ros.probe, name, x, y, u)
            self.pubs[name].publish(msg)
            if self.summary_every and self.sent % self.summary_every == 0:
                self.summaries[name].publish(msg)


def test_neighbours_are_heard_in_their_fleet_state_only_and_the_node_sends_its_own(ros):
    sent = collect(ros, MultiDOFJointState, '/a/convoy/fleet_state')
    states = collect(ros, DiagnosticArray, '/a/convoy/state')
    node = convoy_node(ros, startup_wait_s=0.5, **COMPACT)
    Feeder(ros, {'a': (0.0, 0.0), 'b': (3.0, 0.0), 'c': (0.0, 3.0)})  # odometry of all three
    StateFeeder(ros, {'b': (3.0, 0.5)})                               # a fleet state of b only
    wait_for(lambda: any(m.twist for m in sent), what="a's fleet state with its u*")
    wait_for_more(states, 20)
    assert 'c' not in node.tracks  # its odometry is not listened to
    assert node.tracks['b'].position.tolist() == pytest.approx([3.0, 0.5, 0.0])
    running = [m for m in sent if m.twist]
    for msg in running:
        assert msg.header.frame_id == 'map' and msg.joint_names == ['a/base_link'] and len(msg.transforms) == 1
        assert (msg.transforms[0].translation.x, msg.transforms[0].translation.y) == (0.0, 0.0)
        u = msg.twist[0].linear
        assert all(math.isfinite(c) and abs(c) <= 0.2 + 1e-12 for c in (u.x, u.y, u.z))
    # Sent from the tick, never more often than it.
    ticks = sum(1 for s in states if status_of(s).get('state') == 'running')
    assert 0 < len(running) <= ticks + 1


def test_a_holding_node_sends_its_pose_without_a_u_star(ros):
    sent = collect(ros, MultiDOFJointState, '/a/convoy/fleet_state')
    convoy_node(ros, start_enabled=False, **COMPACT)
    Feeder(ros, {'a': (1.0, -2.0)})
    StateFeeder(ros, {'b': (3.0, 0.0), 'c': (0.0, 3.0)})
    wait_for_more(sent, 5)
    assert not any(m.twist for m in sent)
    assert all((m.transforms[0].translation.x, m.transforms[0].translation.y) == (1.0, -2.0) for m in sent)


def test_a_neighbour_whose_state_has_no_u_star_is_not_trusted_to_share_a_pair(ros):
    diagnostics = collect(ros, DiagnosticArray, '/a/convoy/state')
    node = convoy_node(ros, **COMPACT)
    calls = record_steps(node)
    Feeder(ros, {'a': (0.0, 0.0)})
    feeder = StateFeeder(ros, {'b': (3.0, 0.0), 'c': (0.0, 3.0)})
    wait_for(lambda: calls and calls[-1] == {'moving': 2, 'static': 0}, what='two cooperating neighbours')
    feeder.without_u.add('c')
    wait_for(lambda: calls[-1] == {'moving': 1, 'static': 1}, what='c no longer cooperating')
    wait_for(lambda: any(status_of(d).get('not_cooperating') == 'c' for d in diagnostics), what='c reported')
    feeder.without_u.discard('c')
    wait_for(lambda: calls[-1] == {'moving': 2, 'static': 0}, what='c cooperating again')


def test_bad_fleet_states_are_dropped_and_counted_and_the_real_neighbour_stays_heard(ros):
    diagnostics = collect(ros, DiagnosticArray, '/a/convoy/state')
    node = convoy_node(ros, **COMPACT)
    Feeder(ros, {'a': (0.0, 0.0)})
    StateFeeder(ros, {'b': (3.0, 0.0), 'c': (0.0, 3.0)})
    wait_for(lambda: any(status_of(d).get('qp_status') == 'solved' for d in diagnostics), what='a solve')
    dropped = node.dropped
    probe = ros.probe
    bad = [fleet_state(probe, 'b', 0.1, 0.0, body='c/base_link'),  # another robot's state on b's topic
           fleet_state(probe, 'b', math.nan, 0.0), fleet_state(probe, 'b', 0.1, 0.0, frame='odom'),
           fleet_state(probe, 'b', 1e308, 0.0)]
    truncated = bytes(serialize_message(fleet_state(probe, 'b', 0.1, 0.0)))[:60]
    with ros.outside_publisher(MultiDOFJointState, '/b/convoy/fleet_state', qos_profile_sensor_data) as spoof:
        for msg in bad:
            spoof.publish(msg)
        wait_for(lambda: node.dropped >= dropped + 4, what='four bad states dropped')
        spoof.publish(truncated)
        wait_for(lambda: 'fleet state' in node.summary.last_fault, what='the truncated state dropped')
    assert node.tracks['b'].position.tolist() == pytest.approx([3.0, 0.0, 0.0])
    start = len(diagnostics)
    wait_for(lambda: any(status_of(d).get('state') == 'running' for d in diagnostics[start:]), timeout_s=15,
             what='running again once the spoofer is gone')


def test_a_lower_state_rate_spaces_the_states_by_its_period_unless_something_changed(ros):
    states = collect(ros, DiagnosticArray, '/a/convoy/state')
    commands = collect(ros, Twist, '/a/cmd_vel')
    convoy_node(ros, state_rate_hz=2.0)
    Feeder(ros, {'a': (0.0, 0.0), 'b': (3.0, 0.0), 'c': (0.0, 3.0)})
    wait_for(lambda: any(status_of(s).get('state') == 'running' for s in states), what='running')
    wait_for_more(commands, 60)
    said = [(status_of(s)['state'], s.status[0].level, s.status[0].message,
             s.header.stamp.sec + 1e-9 * s.header.stamp.nanosec) for s in list(states)]
    assert len(said) >= 2
    for before, after in zip(said, said[1:], strict=False):
        if before[:3] == after[:3]:  # nothing changed: a period apart (half a 20 Hz tick early at most)
            assert after[3] - before[3] >= 0.5 - 0.025 - 1e-6, (before, after)
    running = [s for s in states if status_of(s).get('state') == 'running']
    assert running and all('qp_status' in status_of(s) and 'active' in status_of(s) for s in running)


def test_a_node_whose_own_odometry_stops_sends_no_pose_twice(ros):
    """The others refuse a stamp they have had, and a few refusals mark a
    stream as conflicting: a stale robot must not make its neighbours stop."""
    sent = collect(ros, MultiDOFJointState, '/a/convoy/fleet_state')
    states = collect(ros, DiagnosticArray, '/a/convoy/state')
    convoy_node(ros, **COMPACT)
    feeder = Feeder(ros, {'a': (0.0, 0.0)})
    StateFeeder(ros, {'b': (3.0, 0.0), 'c': (0.0, 3.0)})
    wait_for(lambda: any(m.twist for m in sent), what='a running fleet state')
    feeder.silent.add('a')
    wait_for(lambda: any(status_of(s).get('state') == 'stale own odometry' for s in states), what='stale odometry')
    wait_for_more(states, 10)  # ten more ticks without a new own pose
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in list(sent)]
    assert stamps == sorted(set(stamps)), 'a pose sent twice, or out of order'


SUMMARY = dict(COMPACT, fleet_summary_rate_hz=2.0, max_plausible_speed=5.0)


def _stamp_s(msg: Any) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def test_with_a_summary_near_robots_are_heard_at_the_full_rate_and_far_ones_in_their_summary(ros):
    sent = collect(ros, MultiDOFJointState, '/a/convoy/fleet_state')
    summaries = collect(ros, MultiDOFJointState, '/a/convoy/fleet_summary')
    diagnostics = collect(ros, DiagnosticArray, '/a/convoy/state')
    node = convoy_node(ros, **SUMMARY)
    calls = record_steps(node)
    Feeder(ros, {'a': (0.0, 0.0)})
    StateFeeder(ros, {'b': (3.0, 0.0), 'c': (0.0, 20.0)}, summary_every=5)
    wait_for(lambda: set(node.full_rate) == {'b'} and 'c' in node.tracks and calls, what='b at full rate, c heard')
    # Both topics of every neighbour are watched for a second publisher, subscribed to or not.
    assert {f'/{r}/convoy/{t}' for r in 'bc' for t in ('fleet_state', 'fleet_summary')} <= set(node.guarded)
    wait_for(lambda: any(status_of(d).get('full_rate_neighbours') == 'b' for d in diagnostics), what='reported')
    start = len(diagnostics)
    wait_for_more(diagnostics, 40)  # two seconds: c is heard four times in its summary
    assert node.dropped == 0, node.summary.last_fault  # the copies of a state on both topics are taken once
    assert calls[-1] == {'moving': 2, 'static': 0}    # c cooperates, though heard at 2 Hz
    later = [status_of(d) for d in diagnostics[start:]]
    assert later and all(s['state'] == 'running' and not s['stale_neighbours'] for s in later)
    assert node.view.summary_heard == {'c': 0.5} and set(node.full_rate) == {'b'}
    # This node's summary: copies of its fleet states, a summary period apart (half a tick early at most).
    wait_for(lambda: len(summaries) >= 3, what="a's summaries")
    stamps = {_stamp_s(m) for m in list(sent)}
    times = [_stamp_s(m) for m in list(summaries)]
    assert all(t in stamps for t in times)
    assert all(later - before >= 0.5 - 0.025 - 1e-6 for before, later in zip(times, times[1:], strict=False))


def test_a_robot_coming_near_is_heard_at_the_full_rate_and_one_going_away_in_its_summary(ros):
    _comes_near_and_goes_away(ros)


def test_subscriptions_come_and_go_under_the_events_executor_the_node_runs_in(events_ros):
    _comes_near_and_goes_away(events_ros)


def _comes_near_and_goes_away(ros: Any) -> None:
    states = collect(ros, DiagnosticArray, '/a/convoy/state')
    node = convoy_node(ros, **SUMMARY)
    Feeder(ros, {'a': (0.0, 0.0)})
    reach = FullRateRange.for_fleet(node.params.sensing_radius, node.transport.full_rate_margin_m,
                                    max(node.offsets.values()))
    feeder = StateFeeder(ros, {'b': (-3.0, 0.0), 'c': (0.0, reach.reach_m + 1.0)}, summary_every=5)
    if not ros.thread.is_alive():
        ros.start()  # the events executor: once everything is made
    wait_for(lambda: 'c' in node.tracks and set(node.full_rate) == {'b'}, what='c far')
    feeder.velocities['c'] = (0.0, -0.5)
    wait_for(lambda: 'c' in node.full_rate and 'c' in node.link.full_rate_heard_s, what='c heard at the full rate')
    assert node.tracks['c'].position[1] > reach.reach_m - 1.0  # before it counts for a collision row
    assert 'c' not in node.view.summary_heard
    feeder.velocities['c'] = (0.0, 0.5)
    wait_for(lambda: 'c' not in node.full_rate, what='c let go')
    assert node.tracks['c'].position[1] > reach.release_m
    assert node.view.summary_heard == {'c': 0.5}
    wait_for(lambda: node.tracks['c'].position[1] > reach.release_m + 1.0, what='c farther')
    assert node.dropped == 0, node.summary.last_fault
    assert all(status_of(s).get('state') in ('starting', 'running') for s in states)


def test_a_node_with_a_second_source_on_its_own_odometry_sends_no_pose_until_it_is_gone(ros):
    """A spoofer on a's own odometry (2.2 m off, stamped 0.45 s ahead, 100 Hz):
    a's track may follow either source, so a sends no fleet state at all
    while it holds, and the others keep it where it really was; never the
    spoofed pose. Once the spoofer is gone a sends its pose again."""
    import time

    sent = collect(ros, MultiDOFJointState, '/a/convoy/fleet_state')
    diagnostics = collect(ros, DiagnosticArray, '/a/convoy/state')
    convoy_node(ros, **COMPACT)
    Feeder(ros, {'a': (0.0, 0.0)})
    StateFeeder(ros, {'b': (3.0, 0.0), 'c': (0.0, 3.0)})
    wait_for(lambda: any(m.twist for m in sent), what="a's fleet state while it runs")
    with ros.outside_publisher(Odometry, '/a/odom', qos_profile_sensor_data) as spoof:
        began, held_at = time.monotonic(), None
        while time.monotonic() - began < 4.0:
            msg = odometry(ros.probe, 2.2, 0.0)
            msg.header.stamp.nanosec += 450_000_000  # the stamp's fraction carries into the seconds below
            msg.header.stamp.sec += msg.header.stamp.nanosec // 1_000_000_000
            msg.header.stamp.nanosec %= 1_000_000_000
            spoof.publish(msg)
            if held_at is None and any(status_of(d).get('state') == 'untrusted input' for d in diagnostics):
                held_at = len(sent)
            time.sleep(0.01)
        assert held_at is not None, 'a never held on its two sources'
        assert len(sent) <= held_at + 1  # at most one already on its way when it held
    assert all(abs(m.transforms[0].translation.x) < 0.5 for m in sent), 'the spoofed pose was sent'
    count = len(sent)
    wait_for(lambda: len(sent) > count + 3, timeout_s=15, what="a's pose again once the spoofer is gone")
    assert all(abs(m.transforms[0].translation.x) < 0.5 for m in sent)


def test_the_benchmarks_transport_floor_has_the_convoy_nodes_subscriptions_and_publishers(ros):
    """The bench's floor (rclpy and DDS alone) stands in for a convoy node with
    the WiFi set-up: the same topics in, of the same types, once its
    neighbours are near; the same out but the markers (the robot's and the
    fleet's, sent only to a subscriber)."""
    from benchmarks.node_floor import floor_node

    node = convoy_node(ros, namespace='/robot1', fleet=['robot1', 'robot2', 'robot3'], **SUMMARY)
    floor = ros.add(floor_node(2, 20.0, 10.0, 2.0, 1.0, context=ros.context))
    Feeder(ros, {'robot1': (0.0, 0.0)})
    StateFeeder(ros, {'robot2': (3.0, 0.0), 'robot3': (0.0, 3.0)}, summary_every=5)
    wait_for(lambda: set(node.full_rate) == {'robot2', 'robot3'}, what='both neighbours at the full rate')

    def interfaces(entities):
        return {(entity.topic_name, entity.msg_type) for entity in entities}
    assert interfaces(floor.subscriptions) == interfaces(node.subscriptions)
    markers = {(topic, kind) for topic, kind in interfaces(node.publishers) if topic.endswith('/convoy/markers')}
    assert {topic for topic, _ in markers} == {'/robot1/convoy/markers', '/convoy/markers'}
    assert interfaces(floor.publishers) == interfaces(node.publishers) - markers
