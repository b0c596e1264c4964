"""The fleet runner's parameter file (no ROS: the runner only starts processes)."""

from __future__ import annotations

import pytest

from lttconvoy_ros.core.scenarios import load_builtin
from lttconvoy_ros.core.vehicles import HUNTER_1
from lttconvoy_ros.fleet.runner import node_parameters


def test_every_node_gets_its_parameters_and_the_models_limits(tmp_path):
    scenario = load_builtin('paper_2d_case1')
    params = node_parameters(scenario, tmp_path / 'run', {'virtual_target': {'pause_s': 2.0}})
    names = scenario.robot_names
    assert set(params) == {f'{kind}_{name}' for name in names for kind in ('convoy', 'fake')} | {
        'virtual_target', 'recorder'}
    for robot in scenario.robots:
        convoy = params[f'convoy_{robot.name}']['ros__parameters']
        assert convoy['robot_model'] == robot.model and convoy['fleet'] == names
        assert convoy['collision_radius'] == scenario.params.collision_radius
        if robot.model == 'car_like':
            assert convoy['min_turning_radius'] == pytest.approx(HUNTER_1.min_turning_radius)
    assert params['virtual_target']['ros__parameters']['pause_s'] == 2.0
    assert params['recorder']['ros__parameters']['output'] == str(tmp_path / 'run')


def test_holonomic_robots_move_as_fast_as_the_box_allows(tmp_path):
    scenario = load_builtin('paper_3d_line_a')
    convoy = node_parameters(scenario, tmp_path / 'run')[f'convoy_{scenario.robot_names[0]}']['ros__parameters']
    assert convoy['robot_model'] == 'holonomic'
    assert convoy['max_speed'] == pytest.approx(scenario.params.input_limit * 3 ** 0.5)


def test_the_fault_runs_with_the_wifi_set_up_give_every_convoy_node_its_transport():
    from lttconvoy_ros.core.errors import ConvoyError
    from lttconvoy_ros.fleet.faults import SCENARIOS, build
    from lttconvoy_ros.fleet.runner import WIFI_SET_UP

    dies = next(f for f in SCENARIOS if f.name == 'robot-dies-n6')
    scenario, overrides, _ = build(dies, 5.0, 20.0, wifi=True)
    for name in scenario.robot_names:
        assert WIFI_SET_UP.items() <= overrides[f'convoy_{name}'].items()
    assert overrides[f'fake_{scenario.robot_names[1]}']['breakdown_time_s'] == 5.0  # the fault is kept
    assert not any(key.startswith('convoy_') for key in build(dies, 5.0, 20.0)[1])
    relayed = next(f for f in SCENARIOS if f.relay is not None)
    with pytest.raises(ConvoyError, match='relay'):
        build(relayed, 5.0, 20.0, wifi=True)


def test_the_recorder_kill_counts_the_same_window_and_topics_in_both_recordings(tmp_path):
    """The killed recorder started before the reference and recorded a topic
    it did not: only what both recorded between the later start and the
    kill counts (whole-file counts once reported more kept than recorded)."""
    from lttconvoy_ros.fleet.faults import sigkill_loss
    from lttconvoy_ros.recording import bag, schema

    second = 1_000_000_000

    def record(path, topics, start_s, end_s):
        with bag.BagWriter(path) as writer:
            for k in range(int(start_s * 10), int(end_s * 10)):  # 10 Hz
                stamp = k * second // 10
                for topic in topics:
                    writer.write(topic, schema.POSE_STAMPED, stamp, bag.pose_stamped(stamp, 'map', [0.0, 0.0]))

    record(tmp_path / 'killed', ['/a', '/b'], 0.0, 8.5)   # from 0 s, until its kill took effect
    record(tmp_path / 'reference', ['/a', '/c'], 2.0, 12.0)
    loss = sigkill_loss(tmp_path / 'killed', tmp_path / 'reference', 9 * second)
    assert loss['reference_messages_before_kill'] == 71   # /a at 2.0 .. 9.0 s
    assert loss['kept_messages'] == 65                    # /a at 2.0 .. 8.4 s
    assert loss['lost_messages'] == 6
    assert abs(loss['kept_until_s_before_kill'] - 0.6) < 1e-9


def test_the_fleet_command_counts_a_node_that_ended_itself_in_a_hung_tear_down_as_clean():
    """A node whose ROS tear-down hung inside DDS after its last work ends
    itself with the defined signal (nodes.common): the run was complete, so
    lttconvoy-fleet's exit status stays 0; any other non-zero end is not clean."""
    from lttconvoy_ros.cli.fleet import exit_status
    from lttconvoy_ros.fleet import status
    assert exit_status({'convoy_robot1': 0, 'fake_robot1': -status.TEAR_DOWN_HUNG_SIGNAL}) == 0
    for bad in (1, 2, -9, -15):
        assert exit_status({'convoy_robot1': 0, 'fake_robot1': bad}) == 1, bad
