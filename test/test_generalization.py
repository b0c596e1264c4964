"""The generalization suite's draws, and one run of each failure class it was built for."""

import dataclasses

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from lttconvoy_ros.core.geometry import random_positions
from lttconvoy_ros.core.nid import lookahead_point
from lttconvoy_ros.core.params import ConvoyParams
from lttconvoy_ros.core.qp import standoff_radii
from lttconvoy_ros.core.scenarios import (
    Breakdown,
    RobotSpec,
    Scenario,
    TargetMotion,
    load_builtin,
)
from lttconvoy_ros.core.simulator import simulate
from lttconvoy_ros.experiments.batch import breaches_not_squeezed, judge
from lttconvoy_ros.experiments.generalization import (
    PASS_CAP_S,
    SETTLE_S,
    GeneralCase,
    build_general_scenario,
    general_cases,
    simulate_general,
)


def _points(scenario):
    bodies = np.array([robot.position for robot in scenario.robots])
    if scenario.params.dimension == 3:
        return bodies
    headings = np.array([robot.heading for robot in scenario.robots])
    return lookahead_point(bodies, headings, scenario.params.lookahead)


@pytest.mark.parametrize('case', general_cases(), ids=lambda case: case.name)
def test_every_draw_starts_inside_the_safe_set_and_is_reproducible(case):
    for seed in range(6):
        scenario = build_general_scenario(case, seed, 'standoff')
        assert scenario == build_general_scenario(case, seed, 'standoff')
        params, n = scenario.params, scenario.params.dimension
        offset = params.lookahead if n == 2 else 0.0
        assert 1.0 <= params.collision_radius <= 2.0
        assert params.sensing_radius >= params.collision_radius + 2 * offset + params.eta2 - 1e-9
        points = _points(scenario)
        gaps = np.linalg.norm(points[:, None] - points[None], axis=2) + np.eye(len(points)) * 1e9
        # The tightest start: the barrier's radius plus a few millimetres.
        assert params.collision_radius + 2 * offset + 0.002 - 1e-9 <= gaps.min()
        _, keepout = standoff_radii(params, len(points), offset)
        assert np.linalg.norm(points, axis=1).min() > keepout + 2 * offset
        for obstacle in scenario.obstacles:
            assert np.linalg.norm(points - np.array(obstacle.center), axis=1).min() > obstacle.radius + offset
        if case.variant == 'breakdown':
            assert 1 <= len(scenario.breakdowns) <= len(points) - n - 1
            assert all(0.5 <= b.time_s < scenario.duration_s for b in scenario.breakdowns)
            # Long enough after the last breakdown for the target to carry the
            # formation past a wreck left inside it (or the cap).
            rho, _ = standoff_radii(params, len(points), offset)
            passing = min(PASS_CAP_S, 2 * (rho + params.sensing_radius) / np.linalg.norm(scenario.target.velocity))
            last = max(b.time_s for b in scenario.breakdowns)
            assert scenario.duration_s >= last + SETTLE_S[n] + passing - 0.1
        if case.variant == 'post':
            (post,) = scenario.obstacles
            times = np.linspace(0, scenario.duration_s, 20001)
            path = np.array([scenario.target.position(t) for t in times])
            reached = np.linalg.norm(path - np.array(post.center), axis=1)
            assert reached.min() < 0.05
            # Long enough after the target reaches the post for the formation to
            # have passed it (or the cap).
            rho, _ = standoff_radii(params, len(points), offset)
            passing = min(PASS_CAP_S, (rho + params.sensing_radius) / np.linalg.norm(scenario.target.velocity))
            assert scenario.duration_s >= times[np.argmin(reached)] + SETTLE_S[n] + passing - 0.1
        if case.layout == 'lattice':
            hull = ConvexHull(points)
            assert np.all(hull.equations[:, n] < 0)     # the target (origin) inside the fleet
        if case.layout == 'coplanar':
            assert np.linalg.matrix_rank(points, tol=1e-6) == 2   # a plane through the target


def test_the_draws_cover_what_the_suite_says():
    seen = {'line': 0, 'circle': 0}
    speeds, accelerations, sizes = [], [], set()
    for case in (GeneralCase(2, 'lattice', 'plain'), GeneralCase(3, 'lattice', 'plain')):
        for seed in range(60):
            scenario = build_general_scenario(case, seed, 'standoff')
            target = scenario.target
            seen[target.motion] += 1
            sizes.add(len(scenario.robots))
            if target.motion == 'line':
                speeds.append(target.speed_bound_inf() / scenario.params.input_limit)
            elif case.dimension == 3:
                accelerations.append(target.radius * target.angular_rate ** 2)
    assert seen['line'] > 20 and seen['circle'] > 20
    assert max(speeds) > 0.8 and max(speeds) <= 0.9 + 1e-9
    assert max(accelerations) > 0.4 and max(accelerations) <= 0.5 + 1e-9
    assert sizes == set(range(3, 9))


def _unicycles(params):
    return params.replace(sensing_radius=params.collision_radius + 2 * params.lookahead + params.eta2)


def test_robots_behind_broken_ones_go_around_them():
    """The deadlock class: six unicycles round a static target, the two
    innermost break down early. The others must not park behind the wrecks
    while the rest balance the centroid from the far side."""
    params = _unicycles(ConvoyParams(formulation='standoff'))
    for seed in (2, 3):
        positions = random_positions(6, np.zeros(2), 6.0, 2.0, seed=seed, keepout=2.5)
        headings = np.random.default_rng(seed).uniform(-np.pi, np.pi, 6)
        inner = np.argsort(np.linalg.norm(positions, axis=1))[:2]
        robots = tuple(RobotSpec(f'robot{i + 1}', tuple(positions[i]), float(headings[i]), 'unicycle')
                       for i in range(6))
        scenario = Scenario('behind the wrecks', params, robots, TargetMotion(motion='static', start=(0.0, 0.0)),
                            150.0, breakdowns=(Breakdown(f'robot{inner[0] + 1}', 0.9),
                                               Breakdown(f'robot{inner[1] + 1}', 1.4)))
        record = judge('behind the wrecks', seed, 'standoff', simulate(scenario))
        assert record['success'], record


@pytest.mark.parametrize('case,seed', [(GeneralCase(2, 'lattice', 'breakdown'), 1),
                                       (GeneralCase(2, 'lattice', 'breakdown'), 49),
                                       (GeneralCase(2, 'cluster', 'breakdown'), 7),
                                       (GeneralCase(2, 'line', 'post'), 2),
                                       (GeneralCase(2, 'lattice', 'post'), 40),
                                       (GeneralCase(2, 'lattice', 'post'), 25),
                                       (GeneralCase(3, 'coplanar', 'plain'), 0),
                                       (GeneralCase(3, 'line', 'plain'), 22),
                                       (GeneralCase(3, 'line', 'breakdown'), 19)],
                         ids=['2D wrecks in a lattice', '2D two robots in a pocket of four wrecks',
                              '2D robot in the notch between two wrecks',
                              '2D post on the path', '2D squeezed between post and neighbours',
                              '2D post carried head-on at a robot',
                              '3D coplanar start', '3D eight robots, hull neighbours within R',
                              '3D robot stopping dead at 6 m/s in a strung-out line'])
def test_one_run_of_each_class_meets_every_objective(case, seed):
    scenario = build_general_scenario(case, seed, 'standoff')
    record = judge(case.name, seed, 'standoff', simulate_general(case, seed, 'standoff'))
    assert record['success'], record
    assert record['min_inter_robot_m'] >= 0.99 * scenario.params.collision_radius


def test_a_cluster_is_packed_and_far_from_the_target():
    for dimension in (2, 3):
        for seed in range(10):
            scenario = build_general_scenario(GeneralCase(dimension, 'cluster', 'plain'), seed, 'standoff')
            points = _points(scenario)
            centre = points.mean(axis=0)
            spread = np.linalg.norm(points - centre, axis=1).max()
            assert spread < 2.5 * scenario.params.collision_radius * len(points) ** (1 / dimension)
            assert np.linalg.norm(centre) > (7.0 if dimension == 2 else 9.0)


# Fast observer gains with an acceleration state: they follow a target on a
# circle up to about 0.5 m/s^2 in 3D.
TURNING_GAINS = {'chi1': 8.0, 'chi2': 4.0, 'chi3': 2.0}


def test_a_turning_target_is_followed_by_the_default_estimator_and_by_fast_observer_gains():
    """The paper's 3D start with its circle driven at omega = 0.45 rad/s
    (a = 0.41 m/s^2): the paper's constant-velocity estimator lags by about
    0.1 m, beyond 0.05 r; the standoff formulation's default estimator (the
    IMM filter) follows with no gain chosen, and so does the observer's
    acceleration state with fast gains."""
    base = load_builtin('paper_3d_circle_a')
    fast = dataclasses.replace(base.target, angular_rate=0.45)
    records = {}
    for label, gains in (('paper', {'target_estimator': 'observer'}), ('default', {}),
                         ('turning', {'target_estimator': 'observer', **TURNING_GAINS})):
        scenario = dataclasses.replace(base, target=fast, params=base.params.replace(formulation='standoff', **gains))
        records[label] = judge('turning', 0, 'standoff', simulate(scenario))
    assert not records['paper']['checks']['error']
    assert records['default']['success'], records['default']
    assert records['turning']['success'], records['turning']


def test_a_target_near_the_speed_bound_is_surrounded_with_room():
    """Three robots, the target at 0.88 zeta: they close in at zeta - |v|
    and must still end with the target well inside (hull margin >= 0.25 r)."""
    params = ConvoyParams(formulation='standoff')
    for seed in (0, 1):
        positions = random_positions(3, np.zeros(2), 5.0, 2.0, seed=seed, keepout=2.0)
        robots = tuple(RobotSpec(f'robot{i + 1}', tuple(positions[i])) for i in range(3))
        target = TargetMotion(motion='line', start=(0.0, 0.0), velocity=(0.88 * params.input_limit, 0.0))
        record = judge('fast target', seed, 'standoff', simulate(Scenario('fast', params, robots, target, 240.0)))
        assert record['success'], record
        assert record['hull_margin_m'] >= 0.25 * params.collision_radius


def test_a_keepout_breach_that_began_in_a_squeeze_is_the_squeezes_until_it_ends():
    # Steps: a breach begun while squeezed (forgiven while the robot leaves),
    # one begun with the QP able to keep the keep-out (counted), one begun in
    # a second squeeze.
    breached = np.array([0, 1, 1, 1, 0, 1, 1, 0, 1], bool)[:, None]
    squeezed = np.array([0, 1, 0, 0, 0, 0, 0, 0, 1], bool)[:, None]
    counted = breaches_not_squeezed(breached, squeezed)
    assert counted.ravel().tolist() == [False] * 5 + [True, True] + [False] * 2


def test_a_breakdown_run_lasts_until_the_target_has_left_every_wreck_behind():
    from lttconvoy_ros.experiments.generalization import _leaves_s
    target = TargetMotion(motion='line', start=(0.0, 0.0), velocity=(1.0, 0.0))
    # |(t - 10, -3)| = 5 the second time at t = 14 s.
    assert abs(_leaves_s(target, np.array([10.0, 3.0]), 5.0) - 14.0) < 1e-9
    assert _leaves_s(target, np.array([10.0, 6.0]), 5.0) == 0.0       # never that near
    assert _leaves_s(target, np.array([-10.0, 0.0]), 5.0) == 0.0      # behind it from the start
