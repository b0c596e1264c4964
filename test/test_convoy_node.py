"""The convoy node over DDS: defined reactions, limits, diagnostics."""

from __future__ import annotations

import math

import pytest
from conftest import dds_test

pytestmark = dds_test
rclpy = pytest.importorskip('rclpy', reason='rclpy is installed by scripts/setup')

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import Twist, TwistStamped, Vector3Stamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import qos_profile_sensor_data  # noqa: E402
from ros_harness import (  # noqa: E402
    FLEET,
    Feeder,
    collect,
    convoy_node,
    odometry,
    record_steps,
    status_of,
    target_pose,
    wait_for,
    wait_for_more,
)


def test_commands_are_finite_and_within_limits_and_diagnostics_published(ros):
    commands = collect(ros, Twist, '/a/cmd_vel')
    diagnostics = collect(ros, DiagnosticArray, '/a/convoy/state')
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
    diagnostics = collect(ros, DiagnosticArray, '/a/convoy/state')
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
    diagnostics = collect(ros, DiagnosticArray, '/a/convoy/state')
    convoy_node(ros, neighbour_timeout_s=0.3)
    feeder = Feeder(ros, FLEET)
    wait_for(lambda: any(status_of(d).get('qp_status') == 'solved' for d in diagnostics), what='a solve')
    feeder.silent.add('b')
    report = wait_for(lambda: next((d for d in reversed(diagnostics)
                                    if status_of(d).get('stale_neighbours') == 'b'), None), what='b reported stale')
    assert status_of(report)['qp_status'] == 'solved'  # still controlling, b kept as an obstacle

def test_bad_messages_are_dropped_without_crashing(ros):
    commands = collect(ros, Twist, '/a/cmd_vel')
    diagnostics = collect(ros, DiagnosticArray, '/a/convoy/state')
    node = convoy_node(ros)
    Feeder(ros, FLEET)
    wait_for(lambda: any(abs(c.angular.z) > 1e-6 for c in commands), what='a moving command')
    bad = ros.probe.create_publisher(Odometry, '/b/odom', qos_profile_sensor_data)
    bad.publish(odometry(ros.probe, math.nan, 0.0))
    bad.publish(odometry(ros.probe, 3.0, 0.0, frame='odom'))
    bad.publish(odometry(ros.probe, 53.0, 0.0))  # a 50 m jump
    no_orientation = odometry(ros.probe, 3.0, 0.0)
    no_orientation.pose.pose.orientation.w = 0.0  # all four zero: no rotation at all
    bad.publish(no_orientation)
    wait_for(lambda: node.dropped >= 4, what='four drops')
    wait_for(lambda: any(int(status_of(d).get('dropped_messages', '0')) >= 3 for d in diagnostics),
             what='drops reported')
    assert abs(node.tracks['b'].position[0] - 3.0) < 1e-9
    assert all(math.isfinite(c.linear.x) and math.isfinite(c.angular.z) for c in commands)

def test_set_parameters_validates_with_a_reason(ros):
    node = convoy_node(ros)
    refused = node.set_parameters([Parameter('sensing_radius', value=3.0)])[0]
    assert not refused.successful and 'Assumption 3' in refused.reason
    assert node.params.sensing_radius == 4.4  # unchanged
    between_bodies = node.set_parameters([Parameter('sensing_radius', value=4.2)])[0]
    assert not between_bodies.successful and 'between bodies' in between_bodies.reason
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

@pytest.mark.parametrize('child_frame,expected', [('target/base_link', (0.0, 0.05)), ('map', (0.05, 0.0)),
                                                  ('', None)])
def test_target_as_odometry_uses_its_twist_in_the_world_frame_as_known_velocity(ros, child_frame, expected):
    """An Odometry's twist is in its child_frame_id (nav_msgs): a target
    facing +y that drives forward at 0.05 m/s in its own frame moves along
    +y; a twist given in the world frame is taken as it is; with an empty
    child_frame_id the twist's frame is unknown: the node estimates the
    velocity from the positions (the target stands) and says why in the summary."""
    diagnostics = collect(ros, DiagnosticArray, '/diagnostics')
    velocity = collect(ros, Vector3Stamped, '/a/convoy/target_velocity_estimate')
    convoy_node(ros, target_type='odometry', target_topic='/target/odom')
    feeder = Feeder(ros, FLEET)
    feeder.target_silent = True
    target = ros.probe.create_publisher(Odometry, '/target/odom', qos_profile_sensor_data)

    def publish_target() -> None:
        msg = odometry(ros.probe, 1.0, 1.0, yaw=math.pi / 2)
        msg.child_frame_id = child_frame
        msg.twist.twist.linear.x = 0.05
        target.publish(msg)
    ros.probe.create_timer(0.05, publish_target)
    estimate = wait_for(lambda: velocity[-1] if len(velocity) >= 5 else None, what='five estimates')
    if expected is None:
        assert abs(estimate.vector.x) < 0.02 and abs(estimate.vector.y) < 0.02  # estimated: it stands
        wait_for(lambda: any('target twist not used' in status_of(d).get('last_fault', '') for d in diagnostics),
                 what='the unused twist named in the summary')
    else:
        assert (estimate.vector.x, estimate.vector.y) == pytest.approx(expected, abs=1e-12)


def test_standoff_formulation_in_the_node_treats_silent_robots_as_static(ros):
    diagnostics = collect(ros, DiagnosticArray, '/a/convoy/state')
    node = convoy_node(ros, formulation='standoff', neighbour_timeout_s=0.3)
    calls = record_steps(node)
    feeder = Feeder(ros, FLEET)
    wait_for(lambda: calls and calls[-1] == {'moving': 2, 'static': 0}, what='two moving neighbours')
    feeder.silent.add('b')
    wait_for(lambda: calls[-1] == {'moving': 1, 'static': 1}, what='b passed as static')
    report = wait_for(lambda: next((d for d in reversed(diagnostics)
                                    if status_of(d).get('stale_neighbours') == 'b'), None), what='b reported')
    assert status_of(report)['fallback'] == 'false'

def test_steps_follow_own_odometry_at_the_control_rate(ros):
    """Odometry at 50 Hz, control at 20 Hz: the node steps on its own odometry,
    never faster than the control rate by the stamps of what it publishes (the
    schedule itself is unit-tested in test_fleet_view)."""
    diagnostics = collect(ros, DiagnosticArray, '/a/convoy/state')
    own = collect(ros, Odometry, '/a/odom')
    convoy_node(ros)
    feeder = Feeder(ros, FLEET)
    ros.probe.destroy_timer(feeder.timer)
    feeder.timer = ros.probe.create_timer(0.02, feeder.publish)
    wait_for(lambda: len([d for d in diagnostics if 'odom_to_cmd_ms' in status_of(d)]) >= 5, what='steps')
    start, heard = len(diagnostics), len(own)
    wait_for_more(diagnostics, 40, timeout_s=30)
    steps = [d for d in diagnostics[start:] if 'odom_to_cmd_ms' in status_of(d)]
    stamps = [d.header.stamp.sec + 1e-9 * d.header.stamp.nanosec for d in steps]
    span_s = stamps[-1] - stamps[0]
    assert len(steps) <= span_s / 0.05 * 1.25 + 3, (len(steps), span_s)
    assert len(steps) < len(own) - heard  # not a step per odometry message


def test_frozen_own_odometry_stops_the_robot_with_an_error(ros):
    """The Feeder's odometry never moves while the node commands motion: after
    frozen_odom_timeout_s the node sends zeros and reports an ERROR."""
    commands = collect(ros, Twist, '/a/cmd_vel')
    diagnostics = collect(ros, DiagnosticArray, '/a/convoy/state')
    convoy_node(ros, frozen_odom_timeout_s=0.5)
    Feeder(ros, FLEET)
    wait_for(lambda: any('own odometry frozen' in d.status[0].message for d in diagnostics), what='a frozen report')
    frozen = [d for d in diagnostics if 'own odometry frozen' in d.status[0].message][0]
    assert frozen.status[0].level == DiagnosticStatus.ERROR
    count = len(commands)
    wait_for(lambda: len(commands) > count + 5, what='more commands')
    assert all(c.linear.x == 0.0 and c.angular.z == 0.0 for c in commands[count:])


def test_parameter_descriptions_say_what_each_parameter_does(ros):
    node = convoy_node(ros)
    described = node.describe_parameters(['collision_radius', 'sensing_radius', 'odom_timeout_s'])
    assert described[0].description.startswith('r: the distance the collision barrier keeps') and '[m]' in \
        described[0].description
    assert 'Assumption 3' in described[1].description
    assert described[2].floating_point_range[0].from_value == 0.0


def test_a_neighbour_whose_controller_hangs_is_no_longer_trusted_to_share_a_pair(ros):
    """Its base keeps publishing odometry, but its convoy node falls silent
    (SIGSTOP, crash): the standoff formulation then treats it as standing,
    with its measured velocity, until its u* comes back."""
    diagnostics = collect(ros, DiagnosticArray, '/a/convoy/state')
    node = convoy_node(ros, formulation='standoff')
    calls = record_steps(node)
    feeder = Feeder(ros, FLEET)
    wait_for(lambda: calls and calls[-1] == {'moving': 2, 'static': 0}, what='two cooperating neighbours')
    feeder.hung.add('c')
    wait_for(lambda: calls[-1] == {'moving': 1, 'static': 1}, what='c no longer cooperating')
    wait_for(lambda: any(status_of(d).get('not_cooperating') == 'c' for d in diagnostics), what='c reported')
    feeder.hung.discard('c')
    wait_for(lambda: calls[-1] == {'moving': 2, 'static': 0}, what='c cooperating again')


def test_a_second_publisher_on_a_fleet_topic_stops_the_robot_with_an_error_until_it_leaves(ros):
    commands = collect(ros, Twist, '/a/cmd_vel')
    diagnostics = collect(ros, DiagnosticArray, '/a/convoy/state')
    convoy_node(ros)
    Feeder(ros, FLEET)
    wait_for(lambda: any(abs(c.angular.z) > 1e-6 for c in commands), what='a moving command')
    with ros.outside_publisher(Odometry, '/b/odom', qos_profile_sensor_data):
        report = wait_for(lambda: next((d for d in reversed(diagnostics) if 'more than one publisher' in
                                        d.status[0].message), None), what='the duplicate publisher reported')
        assert report.status[0].level == DiagnosticStatus.ERROR and status_of(report)['state'] == 'untrusted input'
        count = len(commands)
        wait_for_more(commands, 5)
        assert all(c.linear.x == 0.0 and c.angular.z == 0.0 for c in commands[count:])
    wait_for(lambda: status_of(diagnostics[-1]).get('state') == 'running', timeout_s=15, what='running again')


def test_one_absurd_target_pose_is_dropped_and_the_node_keeps_convoying(ros):
    diagnostics = collect(ros, DiagnosticArray, '/a/convoy/state')
    node = convoy_node(ros)
    Feeder(ros, FLEET)
    wait_for(lambda: any(status_of(d).get('qp_status') == 'solved' for d in diagnostics), what='a solve')
    dropped = node.dropped
    with ros.outside_publisher(type(target_pose(ros.probe, 0.0, 0.0)), '/target/pose', qos_profile_sensor_data) as bad:
        bad.publish(target_pose(ros.probe, 1e308, 1.0))
        wait_for(lambda: node.dropped > dropped, what='the absurd pose dropped')
    start = len(diagnostics)
    wait_for(lambda: any(status_of(d).get('qp_status') == 'solved' for d in diagnostics[start:]),
             what='solving again')
    assert all(math.isfinite(x) for x in node.estimator.velocity())


def test_a_flood_of_bad_messages_is_logged_once_a_period_and_every_one_counted(ros, monkeypatch):
    """Dropping a message costs no logger call within the log period: rclpy's
    own throttle looks its caller up on the disk every call (about a
    millisecond), which a flood of bad messages would turn into a core."""
    import lttconvoy_ros.nodes.convoy_intake as intake

    node = convoy_node(ros)
    logged = []
    logger = node.get_logger()
    monkeypatch.setattr(node, 'get_logger', lambda: logger)
    monkeypatch.setattr(logger, 'warning', lambda message, **options: logged.append(message))
    clock = {'s': 1000.0}
    monkeypatch.setattr(intake, 'monotonic', lambda: clock['s'])  # this module's clock only
    for k in range(500):
        node.intake.refuse(f'bad message {k}')
    assert logged == ['dropped a message: bad message 0']
    assert node.dropped == 500 and 'bad message 499' in node.summary.last_fault
    clock['s'] += intake.DROP_LOG_PERIOD_S
    node.intake.refuse('a later one')
    assert logged[-1] == 'dropped a message: a later one' and len(logged) == 2


def test_a_target_too_near_the_walls_for_the_ring_is_reported_with_the_room_it_needs(ros):
    """Walls 4 m apart, 0.3 m margin, the target 1.5 m from two of them: the
    ring (rho 1.32 m for three unicycles, plus the 0.2 m look-ahead) needs
    1.52 m beyond the margin, the target leaves 1.2 m. The node says so."""
    diagnostics = collect(ros, DiagnosticArray, '/a/convoy/state')
    convoy_node(ros, formulation='standoff', arena=[-0.5, -0.5, 3.5, -0.5, 3.5, 3.5, -0.5, 3.5], arena_margin=0.3)
    Feeder(ros, FLEET)
    report = wait_for(lambda: next((d for d in reversed(diagnostics)
                                    if 'too little room' in d.status[0].message), None), what='a report')
    assert report.status[0].level == DiagnosticStatus.WARN
    assert 'the target is 1.20 m from a wall' in report.status[0].message
    assert 'the formation needs 1.52 m' in report.status[0].message
    assert float(status_of(report)['target_room_m']) == pytest.approx(1.2, abs=1e-3)


def test_a_neighbour_parked_closer_than_r_is_reported_and_the_commands_stay_safe(ros):
    """A start the scenario checks would refuse, on a real fleet: b's body
    1.3 m from a's (r = 1.5 m). The node says so, with the distance, and its
    commands stay finite and never drive a's base towards b."""
    commands = collect(ros, Twist, '/a/cmd_vel')
    diagnostics = collect(ros, DiagnosticArray, '/a/convoy/state')
    convoy_node(ros)
    Feeder(ros, {'a': (0.0, 0.0), 'b': (1.3, 0.0), 'c': (0.0, 3.0)})
    report = wait_for(lambda: next((d for d in reversed(diagnostics)
                                    if 'bodies closer than r' in d.status[0].message), None), what='a report')
    assert report.status[0].level == DiagnosticStatus.WARN
    assert float(status_of(report)['closest_body_m']) <= 1.3 + 1e-6
    wait_for_more(commands, 10)
    for c in list(commands):
        assert math.isfinite(c.linear.x) and math.isfinite(c.angular.z)
        assert c.linear.x <= 1e-9  # a faces +x (yaw 0), b is ahead: its base never moves towards b


def test_the_imm_estimator_takes_the_targets_covariance_from_its_message(ros):
    """target_estimator imm with a PoseWithCovarianceStamped target: each
    measurement's variance is the mean of the covariance's x and y diagonal
    entries (its z entry, a 2D localizer's 'unknown', is not used), and the
    estimate follows the target."""
    from geometry_msgs.msg import PoseWithCovarianceStamped

    from lttconvoy_ros.core.kalman import ImmTargetEstimator
    node = convoy_node(ros, target_estimator='imm', target_type='pose_with_covariance', target_topic='/tag/pose')
    feeder = Feeder(ros, FLEET)
    feeder.target_silent = True
    assert isinstance(node.estimator, ImmTargetEstimator)
    variances: list = []
    update = node.estimator.update
    node.estimator.update = lambda *a, **k: (variances.append(k.get('position_variance')), update(*a, **k))[1]
    target = ros.probe.create_publisher(PoseWithCovarianceStamped, '/tag/pose', qos_profile_sensor_data)
    started = ros.probe.get_clock().now()

    def publish():
        msg = PoseWithCovarianceStamped()
        now = ros.probe.get_clock().now()
        msg.header.stamp, msg.header.frame_id = now.to_msg(), 'map'
        msg.pose.pose.position.x = 1.0 + 0.05 * (now - started).nanoseconds * 1e-9
        msg.pose.pose.position.y, msg.pose.pose.orientation.w = 1.0, 1.0
        covariance = [0.0] * 36
        covariance[0], covariance[7], covariance[14] = 4e-4, 2e-4, 1e6
        msg.pose.covariance = covariance
        target.publish(msg)

    ros.probe.create_timer(0.05, publish)
    wait_for(lambda: len(variances) >= 80, what='80 target measurements', timeout_s=30.0)
    assert all(v == pytest.approx(3e-4) for v in variances)
    assert abs(node.estimator.velocity()[0] - 0.05) < 0.02 and abs(node.estimator.velocity()[1]) < 0.02
