"""What each simulated robot hears over a lossy, range-limited network (core.network), and the
simulator with it (no ROS)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from lttconvoy_ros.core.errors import ScenarioError
from lttconvoy_ros.core.network import FleetViews, NetworkModel, network_from_dict
from lttconvoy_ros.core.scenarios import load_builtin, scenario_from_dict, scenario_to_dict
from lttconvoy_ros.core.simulator import simulate

DT = 0.05


def _views(model: NetworkModel, points: np.ndarray) -> FleetViews:
    return FleetViews([model], len(points), DT, points)


def test_the_fast_rate_reaches_the_robots_in_range_and_the_summary_everyone():
    model = NetworkModel(range_m=2.0, send_margin_m=0.5, fast_rate_hz=10.0, summary_rate_hz=1.0)
    start = np.array([[0.0, 0.0], [2.4, 0.0], [10.0, 0.0]])
    views = _views(model, start)
    moved = start + [[0.0, 0.0], [0.1, 0.0], [0.1, 0.0]]
    alive = np.ones(3, dtype=bool)
    views.update(2, moved, np.zeros_like(moved), alive)        # a fast step, not a summary step
    assert views.points[0, 1].tolist() == [2.5, 0.0]            # in range + margin: heard
    assert views.points[0, 2].tolist() == [10.0, 0.0]           # out of range: not yet
    views.update(20, moved + [0.0, 1.0], np.zeros_like(moved), alive)  # the summary step (1 Hz)
    assert views.points[0, 2].tolist() == [10.1, 1.0] and views.heard_step[0, 2] == 20


def test_losses_follow_the_seed_delays_hold_messages_and_the_dead_send_nothing():
    points = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    lossy = NetworkModel(range_m=5.0, loss=0.5, seed=3)
    heard = []
    for _ in range(2):
        views = _views(lossy, points)
        for k in range(0, 40, 2):
            views.update(k, points + 0.01 * k, np.zeros_like(points), np.ones(4, dtype=bool))
        heard.append(views.heard_step.copy())
    assert (heard[0] == heard[1]).all() and (heard[0] > 0).any() and (heard[0] < 38).any()
    late = _views(NetworkModel(range_m=5.0, delay_s=0.1), points)
    late.update(2, points + 1.0, np.zeros_like(points), np.array([True, False, True, True]))
    assert late.heard_step[0, 2] == 0                            # two steps late: not yet
    late.update(4, points + 2.0, np.zeros_like(points), np.ones(4, dtype=bool))
    assert late.heard_step[0, 2] == 2 and late.points[0, 2].tolist() == [1.0, 2.0]
    assert late.heard_step[0, 1] == 0                            # robot 2 was dead when it would have sent


def test_a_robot_not_heard_for_the_heartbeat_of_its_channel_is_silent_and_a_pose_counts_from_where_it_may_be():
    model = NetworkModel(range_m=3.0, fast_rate_hz=10.0, summary_rate_hz=1.0)
    points = np.array([[0.0, 0.0], [2.0, 0.0], [20.0, 0.0]])
    views = _views(model, points)
    velocities = np.array([[0.0, 0.0], [0.1, 0.0], [0.0, 0.1]])
    views.update(0, points, velocities, np.ones(3, dtype=bool))
    working = np.array([0])
    others, silent, travel, carried = views.observed(6, working, points, 0.283, np.array([0.0, 0.05, 0.0]))
    assert silent.tolist() == [[False, False, False]]           # 0.3 s: within both heartbeats
    assert travel[0].tolist() == pytest.approx([0.0, 0.283 * 0.3, 0.283 * 0.3])
    assert carried[0, 1].tolist() == pytest.approx([2.03, 0.0])  # carried on by the velocity it was sent with
    _, silent, travel, _ = views.observed(26, working, points, 0.283, np.array([0.0, 0.05, 0.0]))
    # 1.3 s: the in-range robot's 0.4 s heartbeat has passed, the far one's 4 s has not.
    assert silent.tolist() == [[False, True, False]]
    assert travel[0, 1] == pytest.approx(0.05 * 1.0)            # silent: its measured speed, for at most 1 s


def test_a_scenario_names_its_network_and_bad_values_are_refused():
    data = scenario_to_dict(load_builtin('demo_2d'))
    data['network'] = {'range_m': 4.4, 'loss': 0.1, 'delay_s': 0.05, 'summary_rate_hz': 2}
    scenario = scenario_from_dict(data)
    assert scenario.network == NetworkModel(range_m=4.4, loss=0.1, delay_s=0.05, summary_rate_hz=2.0)
    assert scenario_from_dict(scenario_to_dict(scenario)).network == scenario.network
    for bad in ({'loss': 0.1}, {'range_m': -1.0}, {'range_m': 4.0, 'loss': 1.0}, {'range_m': 4.0, 'hops': 2},
                {'range_m': 'far'}, [4.0]):
        with pytest.raises(ScenarioError):
            network_from_dict(bad)


def test_a_network_that_delivers_everything_at_once_changes_nothing():
    base = replace(load_builtin('demo_2d'), duration_s=8.0)
    instant = replace(base, network=NetworkModel(range_m=1e3, fast_rate_hz=20.0, summary_rate_hz=20.0))
    plain, heard = simulate(base), simulate(instant)
    assert np.allclose(plain.points, heard.points, atol=1e-9) and np.allclose(plain.u, heard.u, atol=1e-9)


def test_thirty_robots_hearing_only_their_neighbours_at_full_rate_convoy_safely():
    from lttconvoy_ros.experiments.batch import run_many
    from lttconvoy_ros.experiments.wide_fleets import WideCase

    record, = run_many(WideCase(30, network=True), [11], 'standoff')
    assert record['checks']['collision'] and record['checks']['input'], record
    assert record['success'], record
