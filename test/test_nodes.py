"""In-process node tests with real rclpy: each test its own Context, an
executor spinning in a daemon thread, waits on conditions with deadlines."""

from __future__ import annotations

import math
import threading
import time
from typing import Any, Callable

import pytest
from conftest import requires_isolation

pytestmark = requires_isolation

rclpy = pytest.importorskip('rclpy', reason='rclpy is installed by scripts/setup')
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import qos_profile_sensor_data  # noqa: E402

from lttconvoy_ros.nodes.convoy_node import ConvoyNode  # noqa: E402
from lttconvoy_ros.nodes.fake_robot import FakeRobot  # noqa: E402


def wait_for(condition: Callable[[], Any], timeout_s: float = 10.0, what: str = 'condition') -> Any:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.02)
    raise AssertionError(f'timed out after {timeout_s} s waiting for {what}')


class Ros:
    def __init__(self) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.nodes: list[Any] = []
        self.probe = rclpy.create_node('probe', context=self.context)
        self.add(self.probe)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def add(self, node: Any) -> Any:
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=5)
        self.thread.join(timeout=5)
        assert not self.thread.is_alive()
        for node in self.nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def ros():
    harness = Ros()
    yield harness
    harness.close()


def odometry(node: Any, x: float, y: float, yaw: float = 0.0, frame: str = 'map') -> Odometry:
    msg = Odometry()
    msg.header.stamp = node.get_clock().now().to_msg()
    msg.header.frame_id = frame
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    return msg


def target_pose(node: Any, x: float, y: float) -> PoseStamped:
    msg = PoseStamped()
    msg.header.stamp = node.get_clock().now().to_msg()
    msg.header.frame_id = 'map'
    msg.pose.position.x, msg.pose.position.y = x, y
    return msg


class Feeder:
    """Publishes the fleet's odometry and the target from the probe node."""

    def __init__(self, ros: Ros, positions: dict[str, tuple[float, float]]) -> None:
        self.ros = ros
        self.positions = dict(positions)
        self.silent: set[str] = set()
        self.pubs = {name: ros.probe.create_publisher(Odometry, f'/{name}/odom', qos_profile_sensor_data)
                     for name in positions}
        self.target = ros.probe.create_publisher(PoseStamped, '/target/pose', qos_profile_sensor_data)
        self.target_silent = False
        self.timer = ros.probe.create_timer(0.05, self.publish)

    def publish(self) -> None:
        for name, (x, y) in self.positions.items():
            if name not in self.silent:
                self.pubs[name].publish(odometry(self.ros.probe, x, y))
        if not self.target_silent:
            self.target.publish(target_pose(self.ros.probe, 1.0, 1.0))


def collect(ros: Ros, msg_type: Any, topic: str) -> list[Any]:
    received: list[Any] = []
    # Best effort matches both reliable and best-effort publishers.
    ros.probe.create_subscription(msg_type, topic, received.append, qos_profile_sensor_data)
    return received


def convoy_node(ros: Ros, **extra: Any) -> ConvoyNode:
    # The Feeder's robots never move: off, the frozen-odometry watchdog would stop the node.
    extra.setdefault('frozen_odom_timeout_s', 0.0)
    overrides = [Parameter('robot_name', value='a'), Parameter('fleet', value=['a', 'b', 'c'])]
    overrides += [Parameter(k, value=v) for k, v in extra.items()]
    return ros.add(ConvoyNode(context=ros.context, parameter_overrides=overrides))


FLEET = {'a': (0.0, 0.0), 'b': (3.0, 0.0), 'c': (0.0, 3.0)}


def status_of(array: DiagnosticArray) -> dict[str, str]:
    return {kv.key: kv.value for kv in array.status[0].values}


def test_commands_are_finite_and_within_limits_and_diagnostics_published(ros):
    commands = collect(ros, Twist, '/a/cmd_vel')
    diagnostics = collect(ros, DiagnosticArray, '/diagnostics')
    convoy_node(ros)
    Feeder(ros, FLEET)
    wait_for(lambda: any(abs(c.linear.x) > 1e-6 or abs(c.angular.z) > 1e-6 for c in commands), what='a moving command')
    wait_for(lambda: any(status_of(d).get('qp_status') == 'solved' for d in diagnostics), what='diagnostics')
    for c in list(commands):
        assert all(math.isfinite(v) for v in (c.linear.x, c.angular.z))
        assert abs(c.linear.x) <= 1.5 and abs(c.angular.z) <= 2.0
    keys = status_of([d for d in diagnostics if 'qp_status' in status_of(d)][-1])
    assert {'slack', 'min_barrier_m', 'fallback', 'odom_age_s', 'target_age_s'} <= set(keys)


def test_stale_own_odometry_gives_zero_commands(ros):
    commands = collect(ros, Twist, '/a/cmd_vel')
    diagnostics = collect(ros, DiagnosticArray, '/diagnostics')
    convoy_node(ros)
    feeder = Feeder(ros, FLEET)
    wait_for(lambda: any(abs(c.angular.z) > 1e-6 for c in commands), what='a moving command')
    feeder.silent.add('a')
    wait_for(lambda: any('stale own odometry' in d.status[0].message for d in diagnostics), what='a stale report')
    # Once stopped, every further command is zero (the watchdog holds).
    wait_for(lambda: commands[-1].linear.x == 0.0 and commands[-1].angular.z == 0.0, what='a zero command')
    count = len(commands)
    wait_for(lambda: len(commands) > count + 5, what='more commands')
    assert all(c.linear.x == 0.0 and c.angular.z == 0.0 for c in commands[count:])


def test_silent_neighbour_is_kept_and_reported_stale(ros):
    diagnostics = collect(ros, DiagnosticArray, '/diagnostics')
    convoy_node(ros, neighbour_timeout_s=0.3)
    feeder = Feeder(ros, FLEET)
    wait_for(lambda: any(status_of(d).get('qp_status') == 'solved' for d in diagnostics), what='a solve')
    feeder.silent.add('b')
    report = wait_for(lambda: next((d for d in reversed(diagnostics) if status_of(d).get('stale_neighbours') == 'b'), None),
                      what='b reported stale')
    assert status_of(report)['qp_status'] == 'solved'  # still controlling, b kept as an obstacle


def test_bad_messages_are_dropped_without_crashing(ros):
    commands = collect(ros, Twist, '/a/cmd_vel')
    diagnostics = collect(ros, DiagnosticArray, '/diagnostics')
    node = convoy_node(ros)
    Feeder(ros, FLEET)
    wait_for(lambda: any(abs(c.angular.z) > 1e-6 for c in commands), what='a moving command')
    bad = ros.probe.create_publisher(Odometry, '/b/odom', qos_profile_sensor_data)
    bad.publish(odometry(ros.probe, math.nan, 0.0))
    bad.publish(odometry(ros.probe, 3.0, 0.0, frame='odom'))
    bad.publish(odometry(ros.probe, 53.0, 0.0))  # a 50 m jump
    wait_for(lambda: node.dropped >= 3, what='three drops')
    wait_for(lambda: any(int(status_of(d).get('dropped_messages', '0')) >= 3 for d in diagnostics), what='drops reported')
    assert abs(node.tracks['b'].position[0] - 3.0) < 1e-9
    assert all(math.isfinite(c.linear.x) and math.isfinite(c.angular.z) for c in commands)


def test_set_parameters_validates_with_a_reason(ros):
    node = convoy_node(ros)
    refused = node.set_parameters([Parameter('sensing_radius', value=3.0)])[0]
    assert not refused.successful and 'Assumption 3' in refused.reason
    assert node.params.sensing_radius == 4.0
    accepted = node.set_parameters([Parameter('input_limit', value=0.3)])[0]
    assert accepted.successful and node.params.input_limit == 0.3
    read_only = node.set_parameters([Parameter('robot_name', value='b')])[0]
    assert not read_only.successful


def test_twist_stamped_option(ros):
    commands = collect(ros, TwistStamped, '/a/cmd_vel')
    convoy_node(ros, cmd_vel_stamped=True)
    Feeder(ros, FLEET)
    stamped = wait_for(lambda: commands[-1] if commands else None, what='a TwistStamped')
    assert stamped.header.frame_id == 'a/base_link'


def fake_robot(ros: Ros, **extra: Any) -> FakeRobot:
    overrides = [Parameter('robot_name', value='r1')] + [Parameter(k, value=v) for k, v in extra.items()]
    return ros.add(FakeRobot(context=ros.context, parameter_overrides=overrides))


def test_fake_robot_follows_commands_and_stops_when_they_stop(ros):
    odom = collect(ros, Odometry, '/r1/odom')
    robot = fake_robot(ros, cmd_timeout_s=0.3)
    cmd = ros.probe.create_publisher(Twist, '/r1/cmd_vel', 10)
    twist = Twist()
    twist.linear.x = 0.5
    timer = ros.probe.create_timer(0.05, lambda: cmd.publish(twist))
    wait_for(lambda: odom and odom[-1].pose.pose.position.x > 0.2, what='the robot to move')
    assert odom[-1].header.frame_id == 'map' and odom[-1].twist.twist.linear.x == pytest.approx(0.5)
    ros.probe.destroy_timer(timer)
    wait_for(lambda: odom[-1].twist.twist.linear.x == 0.0, what='the robot to stop')
    x = robot.position[0]
    time.sleep(0.3)  # observe that it stays stopped (not a synchronisation wait)
    assert robot.position[0] == x


def test_fake_car_like_robot_cannot_turn_on_the_spot(ros):
    robot = fake_robot(ros, model='car_like')
    cmd = ros.probe.create_publisher(Twist, '/r1/cmd_vel', 10)
    twist = Twist()
    twist.angular.z = 1.0
    ros.probe.create_timer(0.05, lambda: cmd.publish(twist))
    wait_for(lambda: robot.command[3] == 1.0, what='the command')
    time.sleep(0.3)  # observe
    assert robot.yaw == 0.0 and robot.position[0] == 0.0


def test_fake_robot_breaks_down_and_goes_silent(ros):
    odom = collect(ros, Odometry, '/r1/odom')
    robot = fake_robot(ros, breakdown_time_s=0.5, breakdown_silent=True)
    wait_for(lambda: robot.broken, what='the breakdown')
    count = len(odom)
    time.sleep(0.3)  # observe silence
    assert len(odom) <= count + 1


def test_fake_robot_drops_messages(ros):
    odom = collect(ros, Odometry, '/r1/odom')
    fake_robot(ros, drop_fraction=0.5, rate_hz=100.0, seed=3)
    wait_for(lambda: len(odom) >= 50, what='50 messages')
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in odom[:50]]
    span = stamps[-1] - stamps[0]
    # 49 intervals at 100 Hz with half dropped: about 1 s, not 0.5 s.
    assert span > 0.7


def test_fake_robot_delays_messages(ros):
    received: list[tuple[float, Any]] = []
    ros.probe.create_subscription(Odometry, '/r1/odom', lambda m: received.append((ros.probe.get_clock().now().nanoseconds, m)),
                                  qos_profile_sensor_data)
    fake_robot(ros, publish_delay_s=0.3)
    wait_for(lambda: len(received) >= 10, what='10 messages')
    ages = [(t - (m.header.stamp.sec * 10**9 + m.header.stamp.nanosec)) * 1e-9 for t, m in received]
    assert min(ages) >= 0.29 and max(ages) < 0.5


def test_virtual_target_follows_the_circle(ros):
    from lttconvoy_ros.nodes.virtual_target import VirtualTarget
    poses = collect(ros, PoseStamped, '/target/pose')
    ros.add(VirtualTarget(context=ros.context, parameter_overrides=[
        Parameter('motion', value='circle'), Parameter('center', value=[6.0, 10.0, 0.0]),
        Parameter('radius', value=2.0), Parameter('angular_rate', value=1.0)]))
    wait_for(lambda: len(poses) >= 20, what='20 poses')
    radii = [math.hypot(p.pose.position.x - 6.0, p.pose.position.y - 10.0) for p in poses]
    assert all(abs(r - 2.0) < 1e-9 for r in radii) and poses[0].header.frame_id == 'map'
    assert abs(poses[-1].pose.position.y - poses[0].pose.position.y) > 0.1  # it moves


def test_recorder_loses_nothing_received_on_sigterm(ros, tmp_path):
    import os
    import signal
    import subprocess
    import sys
    from pathlib import Path

    from rosbags.rosbag2 import Reader
    out = tmp_path / 'bag'
    log = tmp_path / 'log.txt'
    from geometry_msgs.msg import Vector3Stamped
    # A topic the convoy nodes publish reliably (odometry is recorded best effort).
    publisher = ros.probe.create_publisher(Vector3Stamped, '/a/convoy/desired_velocity', 100)
    with open(log, 'wb') as handle:
        process = subprocess.Popen([str(Path(sys.executable).parent / 'recorder'), '--ros-args', '-p', f'output:={out}',
                                    '-p', 'fleet:=[a]'], stdout=handle, stderr=subprocess.STDOUT,
                                   env=dict(os.environ, PYTHONUNBUFFERED='1'))
        wait_for(lambda: 'subscribed to /a/convoy/desired_velocity (reliable)' in log.read_text(), timeout_s=30, what='the recorder to subscribe')
        wait_for(lambda: publisher.get_subscription_count() > 0, timeout_s=30, what='the subscription to match')
        for k in range(200):
            message = Vector3Stamped()
            message.header.stamp = ros.probe.get_clock().now().to_msg()
            message.vector.x = 0.001 * k
            publisher.publish(message)
            time.sleep(0.002)  # pace the burst like a 500 Hz source
        process.send_signal(signal.SIGTERM)  # straight after the last publish
        assert process.wait(timeout=15) == 0, log.read_text()
    with Reader(out) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts.get('/a/convoy/desired_velocity') == 200, (counts, log.read_text())


def test_target_as_odometry_uses_its_twist_as_known_velocity(ros):
    diagnostics = collect(ros, DiagnosticArray, '/diagnostics')
    velocity = collect(ros, __import__('geometry_msgs.msg', fromlist=['Vector3Stamped']).Vector3Stamped,
                       '/a/convoy/target_velocity_estimate')
    convoy_node(ros, target_type='odometry', target_topic='/target/odom')
    feeder = Feeder(ros, FLEET)
    feeder.target_silent = True
    target = ros.probe.create_publisher(Odometry, '/target/odom', qos_profile_sensor_data)

    def publish_target() -> None:
        msg = odometry(ros.probe, 1.0, 1.0)
        msg.twist.twist.linear.x = 0.05
        target.publish(msg)
    ros.probe.create_timer(0.05, publish_target)
    wait_for(lambda: any(status_of(d).get('qp_status') == 'solved' for d in diagnostics), what='a solve')
    estimate = wait_for(lambda: velocity[-1] if velocity else None, what='an estimate')
    assert estimate.vector.x == pytest.approx(0.05) and estimate.vector.y == 0.0


def test_recorder_refuses_to_overwrite(tmp_path):
    import subprocess
    import sys
    from pathlib import Path
    out = tmp_path / 'existing'
    out.mkdir()
    done = subprocess.run([str(Path(sys.executable).parent / 'recorder'), '--ros-args', '-p', f'output:={out}'],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and 'overwrite:=true' in done.stderr and 'Traceback' not in done.stderr


def test_standoff_formulation_in_the_node_treats_silent_robots_as_static(ros):
    diagnostics = collect(ros, DiagnosticArray, '/diagnostics')
    node = convoy_node(ros, formulation='standoff', neighbour_timeout_s=0.3)
    calls: list[dict[str, Any]] = []
    step = node.controller.step

    def recording_step(*args: Any, **kwargs: Any) -> Any:
        calls.append({'moving': len(args[1]), 'static': len(kwargs.get('static_neighbours', ()))})
        return step(*args, **kwargs)
    node.controller.step = recording_step
    feeder = Feeder(ros, FLEET)
    wait_for(lambda: calls and calls[-1] == {'moving': 2, 'static': 0}, what='two moving neighbours')
    feeder.silent.add('b')
    wait_for(lambda: calls[-1] == {'moving': 1, 'static': 1}, what='b passed as static')
    report = wait_for(lambda: next((d for d in reversed(diagnostics)
                                    if status_of(d).get('stale_neighbours') == 'b'), None), what='b reported')
    assert status_of(report)['fallback'] == 'false'


def test_steps_follow_own_odometry_at_the_control_rate(ros):
    """Odometry at 50 Hz, control at 20 Hz: a step per period on average, each
    computed from odometry received moments before (diagnostics odom_to_cmd_ms)."""
    diagnostics = collect(ros, DiagnosticArray, '/diagnostics')
    convoy_node(ros)
    feeder = Feeder(ros, FLEET)
    ros.probe.destroy_timer(feeder.timer)
    feeder.timer = ros.probe.create_timer(0.02, feeder.publish)
    wait_for(lambda: len([d for d in diagnostics if 'odom_to_cmd_ms' in status_of(d)]) >= 5, what='steps')
    start = len(diagnostics)
    time.sleep(2.0)
    steps = [status_of(d) for d in diagnostics[start:] if 'odom_to_cmd_ms' in status_of(d)]
    assert 30 <= len(steps) <= 50, len(steps)   # 2 s at 20 Hz, scheduling noise allowed
    # Event-driven: the median step used odometry far younger than a 20 ms odometry period.
    ages = sorted(float(s['odom_to_cmd_ms']) for s in steps)
    assert ages[len(ages) // 2] < 5.0, ages


def test_frozen_own_odometry_stops_the_robot_with_an_error(ros):
    """The Feeder's odometry never moves while the node commands motion: after
    frozen_odom_timeout_s the node sends zeros and reports an ERROR."""
    commands = collect(ros, Twist, '/a/cmd_vel')
    diagnostics = collect(ros, DiagnosticArray, '/diagnostics')
    convoy_node(ros, frozen_odom_timeout_s=0.5)
    Feeder(ros, FLEET)
    wait_for(lambda: any('own odometry frozen' in d.status[0].message for d in diagnostics), what='a frozen report')
    frozen = [d for d in diagnostics if 'own odometry frozen' in d.status[0].message][0]
    assert frozen.status[0].level == DiagnosticStatus.ERROR
    count = len(commands)
    wait_for(lambda: len(commands) > count + 5, what='more commands')
    assert all(c.linear.x == 0.0 and c.angular.z == 0.0 for c in commands[count:])


def link_relay(ros: Ros, **values: Any) -> Any:
    from lttconvoy_ros.nodes.link_relay import LinkRelay
    overrides = [Parameter('topics', value=['/a/odom']), Parameter('types', value=['nav_msgs/msg/Odometry'])]
    overrides += [Parameter(k, value=v) for k, v in values.items()]
    return ros.add(LinkRelay(context=ros.context, parameter_overrides=overrides))


def test_link_relay_delays_and_drops_as_configured(ros):
    relayed = collect(ros, Odometry, '/a/odom_link')
    arrival: list[float] = []
    ros.probe.create_subscription(Odometry, '/a/odom_link', lambda m: arrival.append(time.monotonic()),
                                  qos_profile_sensor_data)
    relay = link_relay(ros, delay_s=0.2, jitter_s=0.0, loss=0.5, seed=3)
    publisher = ros.probe.create_publisher(Odometry, '/a/odom', qos_profile_sensor_data)
    wait_for(lambda: publisher.get_subscription_count() > 0, what='the relay subscribing')
    sent = []
    for k in range(40):
        sent.append(time.monotonic())
        publisher.publish(odometry(ros.probe, float(k), 0.0))
        time.sleep(0.01)
    wait_for(lambda: relay.forwarded + relay.lost == 40 and not relay.queue, what='every message handled')
    time.sleep(0.1)
    # About half lost (seeded), the rest 0.2 s late and intact.
    assert 10 <= relay.lost <= 30 and len(relayed) == 40 - relay.lost
    assert min(arrival) - sent[0] >= 0.19
    assert all(m.pose.pose.position.x == int(m.pose.pose.position.x) for m in relayed)


def test_link_relay_refuses_bad_parameters(ros):
    from lttconvoy_ros.nodes.common import NodeStartError
    with pytest.raises(NodeStartError, match='jitter_s'):
        link_relay(ros, delay_s=0.05, jitter_s=0.1)
    with pytest.raises(NodeStartError, match='unknown message type'):
        link_relay(ros, types=['nav_msgs/msg/NoSuchThing'])
