import math

import numpy as np
import pytest
import quadprog

from lttconvoy_ros.core.errors import ConvoyInputError
from lttconvoy_ros.core.geometry import Obstacle
from lttconvoy_ros.core.params import PAPER_2D, PAPER_3D
from lttconvoy_ros.core.qp import ConvoyController, barrier_rows
from lttconvoy_ros.core.qp.fallback import FallbackRule
from lttconvoy_ros.core.qp.surroundings import Surroundings


def reference_solve(params, constraints, v_hat):
    """Dense exact (Goldfarb-Idnani) solve of the same QP, with its multipliers."""
    n = params.dimension
    hessian = np.diag([2.0] * n + [2.0 * params.slack_weight])
    linear = np.concatenate([2.0 * v_hat, [0.0]])
    zero = np.zeros((n, 1))
    # quadprog: min 1/2 z'Gz - a'z  s.t.  C'z >= b
    c_rows = np.vstack([-constraints.matrix, np.hstack([-np.eye(n), zero]),
                        np.hstack([np.eye(n), zero]), np.r_[np.zeros(n), 1.0][None]])
    b = np.concatenate([-constraints.upper, -np.full(n, params.input_limit),
                        -np.full(n, params.input_limit), [0.0]])
    z, _, _, _, multipliers, _ = quadprog.solve_qp(hessian, linear, c_rows.T, b)
    return z, hessian, linear, c_rows, b


def random_instance(rng, params, neighbours, obstacles=0):
    n = params.dimension
    x = rng.uniform(-4, 4, n)
    others = []
    while len(others) < neighbours:
        p = x + rng.uniform(-5, 5, n)
        if np.linalg.norm(p - x) >= params.collision_radius:
            others.append(p)
    obs = []
    while len(obs) < obstacles:
        c = x + rng.uniform(-4, 4, n)
        radius = rng.uniform(0.3, 1.0)
        if np.linalg.norm(c - x) > radius:
            obs.append(Obstacle(tuple(c), radius))
    return x, np.array(others), rng.uniform(-4, 4, n), rng.uniform(-0.9, 0.9, n) * params.input_limit, obs


@pytest.mark.parametrize('solver', ['daqp', 'osqp'])
@pytest.mark.parametrize('params,neighbours,obstacles', [
    (PAPER_2D, 2, 0), (PAPER_2D, 5, 2), (PAPER_3D, 5, 0), (PAPER_3D, 30, 2)])
def test_agrees_with_exact_reference_and_satisfies_kkt(params, neighbours, obstacles, solver):
    params = params.replace(qp_solver=solver)
    rng = np.random.default_rng(neighbours * 10 + obstacles)
    shared = ConvoyController(params, neighbour_capacity=2)  # reused: warm start and growth
    closed_form = 0
    for _ in range(300):
        x, others, target, v_hat, obs = random_instance(rng, params, neighbours, obstacles)
        # Obstacles are fixed per controller, so instances with obstacles get their own.
        controller = ConvoyController(params, obs) if obs else shared
        result = controller.step(x, others, target, v_hat)
        assert not result.fallback, result.reason
        constraints = barrier_rows(params, x, others, target, v_hat, obs)
        z_ref, hessian, linear, c_rows, b = reference_solve(params, constraints, v_hat)
        z = np.concatenate([result.u, [result.slack]])
        assert np.max(np.abs(z - z_ref)) <= 1e-6
        # KKT of our answer: primal feasibility, and stationarity with
        # non-negative multipliers on the active rows (least squares on them).
        residual = c_rows @ z - b
        assert residual.min() >= -1e-9
        active = residual <= 1e-7
        gradient = hessian @ z - linear
        lam, *_ = np.linalg.lstsq(c_rows[active].T, gradient, rcond=None)
        assert np.allclose(c_rows[active].T @ lam, gradient, atol=1e-6)
        assert lam.min() >= -1e-6
        assert np.max(np.abs(result.u)) <= params.input_limit + 1e-12
        assert result.max_violation == 0.0
        closed_form += result.iterations == 0
    assert closed_form < 300  # the solver was exercised, not only the closed forms


@pytest.mark.parametrize('v_hat,target,expect_slack', [([0.05, 0.0], [0.0, 0.0], False),
                                                       ([0.05, 0.0], [0.1, 0.0], True)])
def test_closed_form_relaxations_are_exact(v_hat, target, expect_slack):
    """Far from every neighbour, only the target row matters: in a batch the
    closed-form answer (no solver iterations) equals the dense exact solve."""
    from lttconvoy_ros.core.qp import RELAXATION_MIN_BATCH, FleetController
    from lttconvoy_ros.core.vocabulary import NeighbourKind
    MOVING = NeighbourKind.MOVING
    params = PAPER_2D
    count = RELAXATION_MIN_BATCH
    x, others = np.zeros(2), np.array([[3.9, 0.0], [0.0, -3.0]])
    batch = FleetController(params).step(np.tile(x, (count, 1)), others, np.full((count, 2), MOVING, dtype=np.int8),
                                         np.array(target), np.tile(v_hat, (count, 1)))
    assert np.all(batch.iterations == 0) and not batch.fallback.any()
    constraints = barrier_rows(params, x, others, np.array(target), np.array(v_hat), ())
    z_ref, *_ = reference_solve(params, constraints, np.array(v_hat))
    for k in range(count):
        assert np.max(np.abs(np.r_[batch.u[k], batch.slack[k]] - z_ref)) <= 1e-12
    assert (batch.slack[0] > 0) == expect_slack


def test_a_batch_equals_its_robots_solved_one_by_one():
    from lttconvoy_ros.core.qp import FleetController
    from lttconvoy_ros.core.vocabulary import NeighbourKind
    MOVING = NeighbourKind.MOVING
    rng = np.random.default_rng(7)
    for params in (PAPER_2D, PAPER_3D.replace(formulation='standoff')):
        n = params.dimension
        points = rng.uniform(-4, 4, (6, n)) * 1.5
        target, v_hat = rng.uniform(-1, 1, n), np.full(n, 0.3 * params.input_limit)
        kinds = np.full((6, 6), MOVING, dtype=np.int8)
        np.fill_diagonal(kinds, 0)
        batch = FleetController(params, fleet_size=6).step(points, points, kinds, target,
                                                           np.tile(v_hat, (6, 1)))
        for i in range(6):
            single = ConvoyController(params, fleet_size=6).step(points[i], np.delete(points, i, axis=0),
                                                                 target, v_hat)
            assert np.max(np.abs(batch.u[i] - single.u)) <= 1e-12
            assert batch.fallback[i] == single.fallback


def test_neighbours_beyond_sensing_radius_are_ignored():
    controller = ConvoyController(PAPER_2D)
    far = controller.step([0, 0], [[4.01, 0.0], [0.0, 3.9]], [0, 3], [0, 0])
    assert far.neighbours_in_range == (1,)
    alone = ConvoyController(PAPER_2D).step([0, 0], [[0.0, 3.9]], [0, 3], [0, 0])
    assert np.allclose(far.u, alone.u, atol=1e-12)


def test_workspace_grows_when_more_neighbours_than_capacity():
    controller = ConvoyController(PAPER_3D, neighbour_capacity=1)
    ring = [[2.0 * math.cos(a), 2.0 * math.sin(a), 0.0] for a in np.linspace(0, 2 * math.pi, 7)[:-1]]
    result = controller.step([0, 0, 0], ring, [0, 0, 3], [0, 0, 0])
    assert not result.fallback and len(result.neighbours_in_range) == 6


def test_reports_active_constraints_and_smallest_barrier():
    controller = ConvoyController(PAPER_2D)
    # Neighbour exactly at r between the robot and the target: it blocks the approach.
    result = controller.step([0, 0], [[1.5, 0.0]], [5.0, 0.0], [0, 0])
    assert 'neighbour:0' in result.active and 'target' in result.active
    assert result.min_barrier == pytest.approx(0.0)
    assert result.slack > 0


def test_robot_exactly_on_the_target_is_defined():
    result = ConvoyController(PAPER_2D).step([1, 1], [[4, 4]], [1, 1], [0.05, 0])
    assert not result.fallback and np.all(np.isfinite(result.u))
    assert np.allclose(result.u, [0.05, 0], atol=1e-9)


def test_two_robots_at_the_same_point_fall_back_within_the_box():
    result = ConvoyController(PAPER_2D).step([1, 1], [[1, 1]], [3, 3], [0.0, 0.0])
    assert np.all(np.isfinite(result.u)) and np.max(np.abs(result.u)) <= 0.2 + 1e-12
    assert result.min_barrier == pytest.approx(-1.5)


@pytest.mark.parametrize('bad', [[math.nan, 0.0], [0.0, math.inf], [1.0], 'ab'])
def test_nan_inf_and_wrong_shapes_are_rejected(bad):
    with pytest.raises(ConvoyInputError):
        ConvoyController(PAPER_2D).step(bad, [], [0, 0], [0, 0])
    with pytest.raises(ConvoyInputError):
        ConvoyController(PAPER_2D).step([0, 0], [bad], [0, 0], [0, 0])


def test_infeasible_after_a_dip_below_r_falls_back_moving_away():
    # Squeezed between two neighbours 1.2 m away on both sides along x and a
    # third on y: the barriers demand more than zeta. The fallback must
    # stay in the box and not move towards the violated neighbours' centre line.
    controller = ConvoyController(PAPER_2D)
    result = controller.step([0, 0], [[1.2, 0], [-1.2, 0], [0, 1.2]], [5, 5], [0.0, 0.0])
    assert result.fallback and 'QP primal infeasible' in result.reason and 'least-violation' in result.reason
    assert result.rule is FallbackRule.LEAST_VIOLATION and not result.rule.keeps_every_barrier
    assert np.max(np.abs(result.u)) <= 0.2 + 1e-12
    assert result.u[1] < 0  # away from the neighbour at +y
    assert abs(result.u[0]) < 1e-6  # the two x-neighbours cancel


def test_fallback_without_the_relaxed_solve_moves_away_from_violated_barriers(monkeypatch):
    import lttconvoy_ros.core.qp.fallback as fallback
    monkeypatch.setattr(fallback, 'least_violation_command', lambda *args: None)
    result = ConvoyController(PAPER_2D).step([0, 0], [[1.2, 0], [-1.2, 0], [0, 1.2]], [5, 5], [0.0, 0.0])
    assert result.fallback and 'moving away from violated barriers' in result.reason
    assert result.rule is FallbackRule.AWAY_FROM_VIOLATED
    assert np.allclose(result.u, [0.0, -0.2])


def test_fallback_prefers_moving_with_the_target_when_that_is_safe():
    from lttconvoy_ros.core.qp import fallback_command
    constraints = barrier_rows(PAPER_2D, np.zeros(2), np.array([[3.0, 0.0]]), np.array([0, 3.0]),
                               np.array([0.05, 0.0]), ())
    u, rule = fallback_command(constraints, PAPER_2D, np.array([0.05, 0.0]))
    assert np.allclose(u, [0.05, 0.0]) and rule is FallbackRule.MOVE_WITH_TARGET and rule.keeps_every_barrier


def test_target_and_box_relaxation_matches_a_dense_exact_solve():
    """The closed form of the relaxation (target row + box) on random instances,
    box corners and on-target robots included, against quadprog."""
    from lttconvoy_ros.core.qp import target_and_box_optimum
    rng = np.random.default_rng(11)
    for n in (2, 3):
        g = rng.normal(size=(400, n))
        g[:20] = 0.0                        # robot on the target: the row is a pure slack bound
        g[20:40, 0] = 0.0                   # an axis the row does not involve
        w = rng.uniform(-0.4, 0.4, (400, n))
        b = rng.uniform(-0.5, 0.3, 400)
        u, slack = target_and_box_optimum(g, b, w, 0.2, 2.0)
        for k in range(400):
            hessian = np.diag([2.0] * n + [4.0])
            c_rows = np.vstack([-np.r_[g[k], -1.0], np.hstack([-np.eye(n), np.zeros((n, 1))]),
                                np.hstack([np.eye(n), np.zeros((n, 1))]), np.r_[np.zeros(n), 1.0]])
            rhs = np.concatenate([[-b[k]], -np.full(2 * n, 0.2), [0.0]])
            z_ref = quadprog.solve_qp(hessian, np.r_[2 * w[k], 0.0], c_rows.T, rhs)[0]
            assert np.max(np.abs(np.r_[u[k], slack[k]] - z_ref)) <= 1e-9, k


def test_a_squeezed_robot_keeps_every_barrier_taking_a_stuck_neighbour_at_its_measured_velocity():
    """Between an obstacle ahead and a neighbour close behind, with the target
    moving ahead at 0.95 zeta: the shared barrier asks this robot to move on
    at nearly v_hat (it trusts the neighbour to move at v_hat too), the
    obstacle lets it move on at 0.048 m/s at most: no u satisfies both. The
    neighbour stands (measured velocity 0): taking its barrier in full against
    that, every barrier holds, and none is softened."""
    params = PAPER_2D.replace(formulation='standoff')
    obstacle = Obstacle((1.3, 0.0), 1.0)
    controller = ConvoyController(params, obstacles=[obstacle], fleet_size=4)
    v_hat = [0.19, 0.0]
    args = ([0.0, 0.0], [[-1.55, 0.0]], [0.0, 10.0], v_hat)
    measured = controller.step(*args, neighbour_velocities=[[0.0, 0.0]])
    assert measured.fallback and 'measured velocities' in measured.reason
    u = measured.u
    gamma = 2 * params.input_limit / params.eta2
    assert u[0] <= gamma * 0.3 + 1e-9                   # the obstacle's barrier, hard
    assert u[0] >= -2 * gamma * 0.05 - 1e-9             # the neighbour's, in full against v_j = 0
    assert np.max(np.abs(u)) <= params.input_limit + 1e-12
    # Without measured velocities the neighbour's barrier yields, the obstacle's does not.
    unknown = controller.step(*args)
    assert unknown.fallback and 'barriers to standing things kept' in unknown.reason
    assert unknown.u[0] <= gamma * 0.3 + 1e-9


@pytest.mark.parametrize('params', [PAPER_2D.replace(formulation='standoff'),
                                    PAPER_3D.replace(formulation='standoff')], ids=['2D', '3D'])
def test_a_neighbour_that_stops_dead_is_not_reached_before_it_is_heard_of(params):
    """A robot closing behind a moving neighbour trusts it to move with the
    target. The neighbour stops dead (a breakdown); for one control period the
    robot still moves as its QP said. From anywhere outside the neighbour's
    reaction margin, the two must still be r apart when the robot hears of it."""
    rng = np.random.default_rng(5)
    controller = ConvoyController(params, fleet_size=4)
    r, period, n = params.collision_radius, params.control_period_s, params.dimension
    gaps = []
    for _ in range(300):
        v_hat = rng.uniform(-1.0, 1.0, n) * params.input_limit
        ahead = v_hat / np.linalg.norm(v_hat) + rng.normal(0.0, 0.3, n)
        ahead /= np.linalg.norm(ahead)
        margin = period * np.linalg.norm(v_hat)
        neighbour = (r + margin + rng.uniform(0.0, 0.2)) * ahead
        result = controller.step(np.zeros(n), [neighbour], 30.0 * ahead, v_hat)
        assert not result.fallback, result.reason
        gaps.append(np.linalg.norm(period * result.u - neighbour) - r)
    assert min(gaps) >= -1e-9
    # The robots did close in: without the margin they would have met.
    assert min(gaps) < 0.5 * period * params.input_limit


def test_a_neighbour_measured_not_to_do_its_share_is_taken_in_full():
    """The shared row trusts a moving neighbour to move with the target. One
    that is held (behind a wreck, in a squeeze) stands instead: measured at
    rest, its pair is kept in full against that, -e . u <= 2 gamma (h - T |v_hat|).
    Seen: trusting a neighbour held in its fallback for minutes, a robot
    pushed into it at 0.06 m/s until their bodies were 22 % inside r."""
    params = PAPER_2D.replace(formulation='standoff')
    controller = ConvoyController(params, fleet_size=4)
    gamma = 2 * params.input_limit / params.eta2
    v_hat, gap = np.array([0.15, 0.0]), 0.3
    args = ([0.0, 0.0], [[params.collision_radius + gap, 0.0]], [20.0, 0.0], v_hat)
    trusting = controller.step(*args)
    held = controller.step(*args, neighbour_velocities=[[0.0, 0.0]])
    in_full = 2 * gamma * (gap - params.control_period_s * np.linalg.norm(v_hat))
    assert not held.fallback and held.u[0] <= in_full + 1e-9
    assert trusting.u[0] > held.u[0] + 0.05
    # A neighbour measured moving with the target does its share: nothing changes.
    along = controller.step(*args, neighbour_velocities=[v_hat])
    assert np.allclose(along.u, trusting.u, atol=1e-12)


@pytest.mark.parametrize('row', [0, 1, 2])
def test_the_lone_robots_answer_check_refuses_a_nan_row_wherever_it_is(row):
    """The check of a node's QP answer: a row that came out NaN (an overflow
    upstream) fails it, whichever row it is, and a clean set of rows passes."""
    from lttconvoy_ros.core.qp.one_robot import one_robot_rows

    params = PAPER_2D.replace(formulation='faithful')
    controller = ConvoyController(params)
    rows = one_robot_rows(params, np.array([0.0, 0.0]), np.array([[2.0, 0.0], [0.0, 2.5]]),
                          np.ones(2, dtype=np.int8), np.array([0.0, 5.0]), np.zeros(2), Surroundings.one(2),
                          None)
    assert rows.upper.shape == (3,)
    z = np.zeros(3)
    z[2] = max(0.0, -rows.upper[0])  # the slack makes the target row hold at u = 0
    assert controller.fleet._rows_hold(rows, z)
    rows.upper[row] = math.nan
    assert not controller.fleet._rows_hold(rows, z)
