"""The batch's suites are data files, checked when read."""

from __future__ import annotations

import numpy as np
import pytest

from lttconvoy_ros.core.errors import ScenarioError
from lttconvoy_ros.experiments import suites
from lttconvoy_ros.experiments.batch import all_cases
from lttconvoy_ros.experiments.generalization import general_cases
from lttconvoy_ros.experiments.wide_fleets import wide_cases


def test_each_suite_file_gives_its_cases():
    benchmark = suites.load_suite('benchmark')
    assert {case.variant for case in all_cases(blocked=True)} == {*benchmark['variants'], benchmark['opt_in_variant']}
    general = suites.load_suite('generalization')
    assert len(general_cases()) == len(general['variants']) * sum(len(v) for v in general['layouts'].values())
    assert [case.robots for case in wide_cases()][::2] == suites.load_suite('wide')['counts']


def test_a_suite_file_with_a_wrong_key_is_refused(monkeypatch):
    suites.load_suite.cache_clear()
    monkeypatch.setitem(suites.SUITE_KEYS, 'wide', suites.SUITE_KEYS['wide'] | {'seeds'})
    try:
        with pytest.raises(ScenarioError, match=r"missing \['seeds'\]"):
            suites.load_suite('wide')
    finally:
        suites.load_suite.cache_clear()
    with pytest.raises(ScenarioError, match='unknown suite'):
        suites.load_suite('everything')


def test_a_depot_start_parks_the_bodies_just_over_r_apart_with_their_points_inside_the_barrier():
    import numpy as np

    from lttconvoy_ros.core.nid import lookahead_point
    from lttconvoy_ros.experiments.depot import build_depot, depot_cases

    cases = depot_cases()
    assert len(cases) == 48 and len({case.name for case in cases}) == 48
    inside = 0
    for case in cases:
        scenario = build_depot(case, seed=3)
        assert scenario == build_depot(case, seed=3)  # deterministic in the seed
        r, lookahead = scenario.params.collision_radius, scenario.params.lookahead
        bodies = np.array([robot.position for robot in scenario.robots])
        headings = np.array([robot.heading for robot in scenario.robots])
        gaps = np.linalg.norm(bodies[:, None] - bodies[None], axis=-1) + np.eye(len(bodies)) * 1e9
        assert r + 0.02 - 1e-9 <= gaps.min() <= r + 0.3
        points = lookahead_point(bodies, headings, lookahead)
        point_gaps = np.linalg.norm(points[:, None] - points[None], axis=-1) + np.eye(len(bodies)) * 1e9
        inside += point_gaps.min() < r + 2 * lookahead
        assert sum(robot.model == 'car_like' for robot in scenario.robots) == case.cars
    assert inside >= len(cases) // 2  # most depots start inside the points' barrier: the class the body rows are for


def test_the_paper_fleet_suite_draws_every_fleet_target_and_variant_the_way_it_says():
    """Hunters (the first robots) and Scouts, all-car fleets; line, standing
    and circle targets; breakdowns, posts and walls: every case builds,
    deterministic in its seed, on the node's defaults, with its starts
    outside the points' barrier, a circle a car can follow, walls with the
    ring's room around the whole path."""
    from lttconvoy_ros.core.geometry import Arena
    from lttconvoy_ros.core.qp.standoff import ring_room, standoff_radii
    from lttconvoy_ros.core.scenarios import scenario_warnings
    from lttconvoy_ros.core.vehicles import HUNTER_1
    from lttconvoy_ros.experiments.paper_fleet import build_paper_fleet, paper_fleet_cases, paper_fleet_params

    cases = paper_fleet_cases()
    assert len(cases) == 61 and len({case.name for case in cases}) == 61
    assert all(case.robots >= 4 for case in cases if case.variant == 'breakdown')
    assert {case.cars for case in cases if case.cars == case.robots} == {3, 4}
    params = paper_fleet_params()
    assert params.sensing_radius == pytest.approx(4.4) and params.standoff
    for case in cases:
        scenario = build_paper_fleet(case, seed=2)
        assert scenario == build_paper_fleet(case, seed=2)
        models = [robot.model for robot in scenario.robots]
        assert models == ['car_like'] * case.cars + ['unicycle'] * (case.robots - case.cars)
        bodies = np.array([robot.position for robot in scenario.robots])
        headings = np.array([robot.heading for robot in scenario.robots])
        points = bodies + params.lookahead * np.stack([np.cos(headings), np.sin(headings)], axis=1)
        gaps = np.linalg.norm(points[:, None] - points[None], axis=-1)[np.triu_indices(case.robots, 1)]
        assert gaps.min() >= params.collision_radius + 2 * params.lookahead
        rho, _ = standoff_radii(params, case.robots, params.lookahead)
        target = scenario.target
        if case.target == 'circle':
            assert target.radius >= HUNTER_1.min_turning_radius + rho
        assert (len(scenario.breakdowns) == 1) == (case.variant == 'breakdown')
        assert (len(scenario.obstacles) == 1) == (case.variant == 'post')
        if case.variant == 'walls':
            assert isinstance(scenario.arena, Arena)
            path = np.array([target.position(t)[:2] for t in np.linspace(0, scenario.duration_s, 50)])
            assert scenario.arena.clearance(path).min() >= ring_room(rho, params.lookahead)
            # ... with the room the barrier needs to let the ring move at the target's speed.
            assert not [w for w in scenario_warnings(scenario) if 'too little room' in w]


def test_a_paper_fleet_case_with_a_post_of_each_seeds_own_runs_and_is_judged():
    """Posts and walls are drawn per seed, so those seeds run one by one (the
    others side by side): two seeds of the smallest such case, judged."""
    from lttconvoy_ros.experiments.batch import run_many
    from lttconvoy_ros.experiments.paper_fleet import paper_fleet_cases

    case = next(c for c in paper_fleet_cases() if c.variant == 'walls' and c.robots == 3 and c.target == 'line')
    records = run_many(case, [0, 1], 'standoff')
    assert [r['seed'] for r in records] == [0, 1]
    assert all({'ordering', 'collision', 'arena', 'steering'} <= set(r['checks']) for r in records)
    assert all(r['checks']['collision'] and r['checks']['arena'] for r in records)


def test_the_target_paths_suite_draws_each_path_with_its_stops_turns_and_standing_phases():
    """Every path starts and ends standing, stop-and-go stands at two stops
    on the way, turns turn by the angle their name says, and a run of a 3D
    figure-eight is judged with the standing-phase check."""
    from lttconvoy_ros.experiments.batch import run_many
    from lttconvoy_ros.experiments.target_paths import (
        build_target_path,
        settled_in_standing_phases,
        standing_phases,
        target_path_cases,
    )
    cases = target_path_cases()
    assert {case.path for case in cases} == set(suites.load_suite('target_paths')['paths'])
    for case in cases:
        scenario = build_target_path(case, seed=3)
        assert scenario == build_target_path(case, seed=3)
        phases = standing_phases(scenario.target, scenario.duration_s)
        assert len(phases) == (4 if case.path == 'stop_and_go' else 2), case.name
        assert phases[0][0] == 0.0 and phases[-1][1] == scenario.duration_s
        track = scenario.target.track
        assert scenario.target.speed_bound_inf() < 0.9 * scenario.params.input_limit + 1e-9
        if case.path in ('turn_90', 'u_turn'):
            first = track.velocity(phases[0][1] + 1.0)
            last = track.velocity(phases[-1][0] - 1.0)
            cosine = first @ last / np.linalg.norm(first) / np.linalg.norm(last)
            assert cosine == pytest.approx(0.0 if case.path == 'turn_90' else -1.0, abs=1e-6), case.name
    scenario = build_target_path(cases[0], seed=0)
    times = np.linspace(0.0, scenario.duration_s, 5001)
    stop = standing_phases(scenario.target, scenario.duration_s)[1]
    calm = np.where((times > stop[0]) & (times < stop[1] - 6.0), 1.0, 0.0)   # off early in a stop: fine
    upset = np.where((times > stop[1] - 2.0) & (times < stop[1]), 1.0, 0.0)   # off in its last 5 s
    assert settled_in_standing_phases(times, calm, scenario.target, scenario.duration_s, 0.075)
    assert not settled_in_standing_phases(times, upset, scenario.target, scenario.duration_s, 0.075)
    case = next(c for c in cases if c.dimension == 3 and c.path == 'figure_eight')
    record = run_many(case, [0], 'standoff')[0]
    assert 'standing' in record['checks'] and record['checks']['collision']
