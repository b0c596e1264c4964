"""``ros2 param set`` on a running convoy node, over DDS (the node's
set_parameters service, as the CLI calls it): every parameter is either
applied from the next tick on or declared read-only and refused with a
reason; a refused set changes nothing."""

from __future__ import annotations

import pytest
from conftest import dds_test

pytestmark = dds_test
rclpy = pytest.importorskip('rclpy', reason='rclpy is installed by scripts/setup')

from geometry_msgs.msg import Twist  # noqa: E402
from rcl_interfaces.srv import DescribeParameters, ListParameters, SetParameters  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from ros_harness import FLEET, Feeder, collect, convoy_node, wait_for, wait_for_more  # noqa: E402

from lttconvoy_ros.core.params import NUMERIC_FIELDS  # noqa: E402
from lttconvoy_ros.nodes.convoy_parameters import APPLIED_WHEN_SET, NODE_LIMITS, VEHICLE_LIMITS  # noqa: E402

NODE = '/a/convoy_node'
# A valid new value for every parameter applied when set (the harness's node: 3 unicycles, R = 4.4 m).
NEW_VALUES = {'collision_radius': 1.4, 'sensing_radius': 5.0, 'eta1': 1.5, 'eta2': 2.0, 'input_limit': 0.3,
              'slack_weight': 3.0, 'chi1': 3.0, 'chi2': 2.0, 'chi3': 0.5, 'lookahead': 0.15,
              'estimate_limit_ratio': 0.9, 'standoff_radius': 2.5, 'keepout_radius': 1.0, 'centring_gain': 2.0,
              'spreading_gain': 0.2, 'detour_gain': 0.4, 'obstacles': [10.0, 10.0, 0.5], 'max_speed': 1.0,
              'max_yaw_rate': 1.0, 'min_turning_radius': 0.5, 'odom_timeout_s': 0.8, 'target_timeout_s': 0.8,
              'neighbour_timeout_s': 1.5, 'max_plausible_speed': 3.0, 'future_tolerance_s': 0.3,
              'target_max_speed': 0.15, 'target_max_acceleration': 0.02, 'target_position_noise': 0.02}


def _call(ros, service_type, name, request):
    client = ros.probe.create_client(service_type, f'{NODE}/{name}')
    assert client.wait_for_service(timeout_sec=10.0), f'{NODE}/{name} not offered'
    future = client.call_async(request)
    wait_for(future.done, what=f'the answer of {name}')
    return future.result()


def _set(ros, name, value):
    """``ros2 param set /a/convoy_node NAME VALUE``: its one result."""
    request = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
    return _call(ros, SetParameters, 'set_parameters', request).results[0]


def _effective(node, name):
    """What the running node uses for parameter ``name``."""
    if name in NUMERIC_FIELDS:
        return getattr(node.controller.params, name)
    if name == 'obstacles':
        return [value for o in node.controller.obstacles for value in (*o.center, o.radius)]
    if name in VEHICLE_LIMITS:
        return getattr(node.limits, name)
    return getattr(node.view.limits, name)


def test_every_parameter_is_applied_when_set_or_read_only(ros):
    node = convoy_node(ros)
    names = _call(ros, ListParameters, 'list_parameters', ListParameters.Request()).result.names
    described = _call(ros, DescribeParameters, 'describe_parameters', DescribeParameters.Request(names=names))
    writable = {d.name for d in described.descriptors if not d.read_only} - {'use_sim_time'}
    assert writable == set(APPLIED_WHEN_SET)
    assert set(NEW_VALUES) == set(APPLIED_WHEN_SET)
    for name, value in NEW_VALUES.items():
        before = _effective(node, name)
        assert before != pytest.approx(value), name  # the test must change something
        result = _set(ros, name, value)
        assert result.successful, f'{name}: {result.reason}'
        assert _effective(node, name) == pytest.approx(value), name


def test_read_only_parameters_are_refused_with_a_reason(ros):
    node = convoy_node(ros)
    for name, value in [('control_rate_hz', 10.0), ('robot_name', 'b'), ('arena', [0.0, 0.0, 5.0, 0.0, 0.0, 5.0]),
                        ('neighbour_transport', 'fleet_state')]:
        result = _set(ros, name, value)
        assert not result.successful and 'read-only' in result.reason, name
    assert node.params.control_rate_hz == 20.0 and node.arena is None


def test_a_refused_change_says_why_and_changes_nothing(ros):
    node = convoy_node(ros)
    controller = node.controller
    result = _set(ros, 'sensing_radius', 3.0)
    assert not result.successful and 'Assumption 3' in result.reason
    result = _set(ros, 'odom_timeout_s', 0.05)  # one control period: every tick would be stale
    assert not result.successful and 'two control periods' in result.reason
    assert node.controller is controller and node.params.sensing_radius == 4.4
    assert node.view.limits.odom_timeout_s == 0.5


def test_a_lower_max_speed_limits_the_next_commands(ros):
    commands = collect(ros, Twist, '/a/cmd_vel')
    convoy_node(ros)
    Feeder(ros, FLEET)
    wait_for(lambda: any(abs(c.linear.x) > 0.06 for c in commands), what='a command above 0.06 m/s')
    assert _set(ros, 'max_speed', 0.05).successful
    wait_for_more(commands, 2)  # one already on its way may predate the change
    start = len(commands)
    wait_for_more(commands, 20)
    later = commands[start:]
    assert all(abs(c.linear.x) <= 0.05 + 1e-12 for c in later)
    assert any(abs(c.linear.x) > 0.01 or abs(c.angular.z) > 0.01 for c in later)  # still convoying


def test_timeouts_set_at_run_time_reach_the_message_gate(ros):
    node = convoy_node(ros)
    bound = node.view.limits.speed_bound('b')
    assert _set(ros, 'neighbour_timeout_s', 2.0).successful
    assert node.view.fresh_window_s('b') == 2.0
    assert node.view.limits.speed_bound('b') == bound  # the other limits kept
    for name, *_ in NODE_LIMITS:
        assert getattr(node.view.limits, name) == node.settings.timeouts[name]
