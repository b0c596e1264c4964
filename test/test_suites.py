"""The batch's suites are data files, checked when read."""

from __future__ import annotations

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
