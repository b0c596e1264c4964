"""Body rows: bodies (base_link) stay r apart from any start where they are
r apart, points inside each other's barrier included (depot starts)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lttconvoy_ros.core.nid import integrate_unicycle, limit_command, lookahead_point, unicycle_command
from lttconvoy_ros.core.params import ConvoyParams
from lttconvoy_ros.core.qp import FleetController
from lttconvoy_ros.core.qp.bodies import BodyPoses, closing_allowance_m
from lttconvoy_ros.core.qp.rows import BodyOffsets
from lttconvoy_ros.core.qp.solvers import INFINITY
from lttconvoy_ros.core.qp.steering import Steering, car_like_pair_kinds
from lttconvoy_ros.core.scenarios import RobotSpec, Scenario, TargetMotion
from lttconvoy_ros.core.simulator import simulate
from lttconvoy_ros.core.vehicles import MODEL_LIMITS
from lttconvoy_ros.core.vocabulary import KIND_ABSENT, KIND_MOVING, KIND_STANDING, RobotModel, RowKind

PARAMS = ConvoyParams(formulation='standoff', sensing_radius=4.4)
L = PARAMS.lookahead
R = PARAMS.collision_radius


def _step(centres: np.ndarray, headings: np.ndarray, target: np.ndarray, v_hat: np.ndarray,
          kinds: np.ndarray | None = None, velocities: np.ndarray | None = None):
    """One step of every robot's QP, each seeing the others where they are."""
    count = len(centres)
    points = lookahead_point(centres, headings, L)
    if kinds is None:
        kinds = np.full((count, count), KIND_MOVING, dtype=np.int8)
        kinds[np.arange(count), np.arange(count)] = KIND_ABSENT
    controller = FleetController(PARAMS, fleet_size=count, body_offset=L)
    body = BodyOffsets(np.full(count, L), np.full(count, L))
    return controller.step(points, points, kinds, target, np.tile(v_hat, (count, 1)), body=body,
                           other_velocities=velocities, bodies=BodyPoses(centres, headings, centres))


def test_a_depot_pair_gets_a_body_row_in_place_of_its_violated_point_row():
    # Nose to nose, bodies r + 5 cm apart: the points are 2 l closer.
    centres = np.array([[0.0, 0.0], [R + 0.05, 0.0]])
    headings = np.array([0.0, math.pi])
    result = _step(centres, headings, np.array([0.0, 10.0]), np.zeros(2))
    rows = result.rows
    assert rows.barrier[(rows.kind == RowKind.NEIGHBOUR)].max() < -closing_allowance_m(PARAMS)
    assert np.all(rows.upper[rows.kind == RowKind.NEIGHBOUR] == INFINITY)  # asks nothing of the QP
    body = rows.kind == RowKind.BODY
    assert np.count_nonzero(body) == 2 and np.allclose(rows.barrier[body], 0.05)
    assert np.all(rows.upper[body] >= 0.0)  # standing still keeps them
    assert not result.fallback.any()


def test_pairs_inside_their_point_barrier_keep_the_point_row():
    centres = np.array([[0.0, 0.0], [R + 2 * L + 0.5, 0.0]])
    result = _step(centres, np.array([0.0, math.pi]), np.array([0.0, 10.0]), np.zeros(2))
    assert not np.any(result.rows.kind == RowKind.BODY)
    assert result.rows.bodies is not None and len(result.rows.bodies.pair) == 2  # kept aside for the fallback


def _depot(rng: np.random.Generator, count: int) -> tuple[np.ndarray, np.ndarray]:
    """``count`` bodies, each r + 0..0.3 m from the one before it, none closer than r to any."""
    while True:
        centres = [np.zeros(2)]
        for _ in range(count - 1):
            angle = rng.uniform(0, 2 * math.pi)
            centres.append(centres[-1] + (R + rng.uniform(0.0, 0.3)) * np.array([math.cos(angle), math.sin(angle)]))
        centres = np.array(centres)
        gaps = np.linalg.norm(centres[:, None] - centres[None], axis=-1) + np.eye(count) * 1e9
        if gaps.min() >= R:
            return centres, rng.uniform(-math.pi, math.pi, count)


def _bodies_min(centres: np.ndarray) -> float:
    gaps = np.linalg.norm(centres[:, None] - centres[None], axis=-1) + np.eye(len(centres)) * 1e9
    return float(gaps.min())


@pytest.mark.parametrize('count', [2, 3])
def test_after_one_step_from_a_depot_start_the_bodies_are_still_r_apart(count):
    """Random pairs and triples of unicycles, bodies r + 0..0.3 m apart at
    random headings, random targets and target velocities: each robot's QP
    (the others cooperating), then one control period of exact unicycle
    motion. The bodies lose at most what the discretization allows."""
    rng = np.random.default_rng(count)
    worst = math.inf
    for _ in range(300):
        centres, headings = _depot(rng, count)
        target = rng.uniform(-12, 12, 2)
        v_hat = rng.uniform(-0.9, 0.9, 2) * PARAMS.input_limit
        result = _step(centres, headings, target, v_hat)
        v, omega = unicycle_command(result.u, headings, L)
        moved, _ = integrate_unicycle(centres, headings, v, omega, PARAMS.control_period_s)
        worst = min(worst, _bodies_min(moved) - R)
    assert worst >= -1e-3, worst


def test_a_standing_neighbour_is_never_approached_from_a_depot_start():
    rng = np.random.default_rng(7)
    for _ in range(300):
        centres, headings = _depot(rng, 2)
        kinds = np.array([[KIND_ABSENT, KIND_STANDING], [KIND_STANDING, KIND_ABSENT]], dtype=np.int8)
        result = _step(centres, headings, rng.uniform(-12, 12, 2), rng.uniform(-0.18, 0.18, 2), kinds,
                       np.zeros((2, 2)))
        v, omega = unicycle_command(result.u[:1], headings[:1], L)
        moved, _ = integrate_unicycle(centres[:1], headings[:1], v, omega, PARAMS.control_period_s)
        # Robot 0 moves, robot 1 stands (broken): their bodies never get closer than r.
        assert np.linalg.norm(moved[0] - centres[1]) >= R - 1e-3


def _depot_scenario(seed: int, count: int, cars: int) -> Scenario:
    """``count`` robots parked on a square lattice, bodies r + 1..6 cm apart,
    headings random, the first ``cars`` car-like; the target 8-14 m away on
    a line at up to 0.06 m/s."""
    rng = np.random.default_rng(seed)
    columns, gap = math.ceil(math.sqrt(count)), R + rng.uniform(0.01, 0.06)
    centres = np.array([[k % columns, k // columns] for k in range(count)], dtype=float) * gap
    headings = rng.uniform(-math.pi, math.pi, count)
    bearing = rng.uniform(0, 2 * math.pi)
    start = centres.mean(axis=0) + rng.uniform(8, 14) * np.array([math.cos(bearing), math.sin(bearing)])
    robots = tuple(RobotSpec(f'r{k}', tuple(centres[k]), float(headings[k]), 'car_like' if k < cars else 'unicycle')
                   for k in range(count))
    return Scenario('depot', PARAMS, robots,
                    TargetMotion(motion='line', start=tuple(start), velocity=tuple(rng.uniform(-0.06, 0.06, 2))), 60.0)


# Seeds whose bodies come closer than r without the body rows (through the least-violation fallback).
@pytest.mark.parametrize('seed,count,cars', [(3, 5, 0), (2, 8, 0), (4, 8, 0), (1, 5, 1)])
def test_a_fleet_leaving_its_depot_keeps_its_bodies_r_apart(seed, count, cars):
    """Judged on base_link over the whole run."""
    result = simulate(_depot_scenario(seed, count, cars))
    bodies = result.poses[..., :2]
    gaps = np.linalg.norm(bodies[:, :, None] - bodies[:, None], axis=-1) + np.eye(count) * 1e9
    assert gaps[0].min() >= R
    assert gaps.min() >= R * (1 - 0.005), gaps.min()


def test_a_nodes_controller_takes_body_rows_grown_by_how_far_the_neighbour_may_have_moved():
    from lttconvoy_ros.core.qp import ConvoyController
    controller = ConvoyController(PARAMS, neighbour_capacity=2, fleet_size=3, own_offset=L, body_offset=L)
    neighbour_body = np.array([[R + 0.05, 0.0]])
    neighbour_point = neighbour_body - [[L, 0.0]]  # facing this robot
    for reach, expected in ((0.0, 0.05), (0.02, 0.03)):
        result = controller.step([L, 0.0], neighbour_point, [0.0, 10.0], [0.0, 0.0], heading=0.0,
                                 offsets=[L + reach], own_body=[0.0, 0.0], neighbour_bodies=neighbour_body,
                                 neighbour_reach=[reach])
        rows = result._rows
        assert rows is not None and np.allclose(rows.barrier[rows.kind == RowKind.BODY], expected)
        assert not result.fallback and result.u[0] <= 1e-9  # it does not drive its nose into the other


def _mixed_step(rng: np.random.Generator, centres: np.ndarray, headings: np.ndarray, cars: np.ndarray):
    """One control step of a mixed fleet of unicycles and cars (``cars``
    (N,) bool), every robot running its own QP (the cars their steering
    filter), the neighbours' measured point velocities random within the
    box: the bodies after one period of each base executing its command
    exactly, and the commands (v m/s, omega rad/s)."""
    count = len(centres)
    zeta = PARAMS.input_limit
    points = lookahead_point(centres, headings, L)
    kinds = np.full((count, count), KIND_MOVING, dtype=np.int8)
    kinds[np.arange(count), np.arange(count)] = KIND_ABSENT
    kinds = car_like_pair_kinds(kinds, cars, np.tile(cars, (count, 1)))
    measured = rng.uniform(-zeta, zeta, (count, 2))
    car_limits = MODEL_LIMITS[RobotModel.CAR_LIKE]
    car_count = int(cars.sum())
    steering = Steering(np.flatnonzero(cars), headings[cars], np.full(car_count, L / car_limits.min_turning_radius),
                        np.full(car_count, car_limits.can_reverse), rng.choice([-1.0, 1.0], car_count))
    controller = FleetController(PARAMS, fleet_size=count, body_offset=L)
    target = rng.uniform(-12, 12, 2)
    v_hat = np.tile(rng.uniform(-0.9, 0.9, 2) * zeta, (count, 1))
    offsets = BodyOffsets(np.full(count, L), np.full(count, L))
    result = controller.step(points, points, kinds, target, v_hat, body=offsets, other_velocities=measured,
                             steering=steering if cars.any() else None,
                             bodies=BodyPoses(centres, headings, centres, other_headings=headings))
    v, omega = unicycle_command(result.u, headings, L)
    for model, group in ((RobotModel.CAR_LIKE, cars), (RobotModel.UNICYCLE, ~cars)):
        v[group], omega[group] = limit_command(v[group], omega[group], MODEL_LIMITS[model])
    moved, _ = integrate_unicycle(centres, headings, v, omega, PARAMS.control_period_s)
    return moved, v, omega, result


@pytest.mark.parametrize('count', [2, 3])
def test_cars_and_unicycles_keep_their_bodies_r_apart_after_one_step_from_a_depot_start(count):
    """Random pairs and triples, each robot a unicycle or a car-like robot
    (Hunter 1.0), bodies r + 0..0.3 m apart at random headings, random
    targets, measured neighbour velocities anywhere in the box: after one
    control period the bodies lose at most what the discretization allows
    (1 mm at these speeds), and a car is only given what it can execute."""
    rng = np.random.default_rng(100 + count)
    worst, cars_seen = math.inf, 0
    radius = MODEL_LIMITS[RobotModel.CAR_LIKE].min_turning_radius
    for _ in range(300):
        centres, headings = _depot(rng, count)
        cars = rng.uniform(size=count) < 0.5
        cars_seen += int(cars.sum())
        moved, v, omega, result = _mixed_step(rng, centres, headings, cars)
        assert np.all(np.isfinite(result.u)) and np.all(np.abs(result.u) <= PARAMS.input_limit + 1e-9)
        assert np.all(np.abs(omega[cars]) <= np.abs(v[cars]) / radius + 1e-9)
        worst = min(worst, _bodies_min(moved) - R)
    assert cars_seen > 200  # the draw exercised the cars
    assert worst >= -1e-3, worst


def test_a_car_driving_at_a_unicycle_never_squeezes_it_against_its_other_neighbour():
    """A unicycle parked between a car and another unicycle, bodies r + 1 cm
    apart, its heading along the row: the car's body row is shared like any
    cooperating pair's, so standing still keeps every body row and the QP
    is feasible (no fallback lets a body closer)."""
    rng = np.random.default_rng(5)
    centres = np.array([[0.0, 0.0], [R + 0.01, 0.0], [2 * (R + 0.01), 0.0]])
    headings = np.array([0.0, 0.3, math.pi])
    cars = np.array([True, False, False])
    for _ in range(50):
        moved, _, _, result = _mixed_step(rng, centres, headings, cars)
        assert not any('body rows let closer' in reason for reason in result.reasons), result.reasons
        assert _bodies_min(moved) >= R - 1e-3


@pytest.mark.parametrize('car', [False, True])
def test_a_robot_parked_facing_a_post_or_a_wall_keeps_its_body_off_it(car):
    """A unicycle or a car parked nose in towards a post or a wall, its body
    0..0.3 m outside the post's radius or the wall's margin and its
    look-ahead point inside (the point row violated: it asks to back off),
    a neighbour parked r + 0..0.1 m behind it (backing off would bring the
    bodies closer: no command keeps every point row), the target beyond the post
    or the wall: after one control period its body is still outside, to
    the discretization (1 mm), and its QP was feasible."""
    from lttconvoy_ros.core.geometry import Arena, Obstacle
    rng = np.random.default_rng(11 + car)
    arena = Arena(((-20.0, -20.0), (0.0, -20.0), (0.0, 20.0), (-20.0, 20.0)), margin=0.3)
    post = Obstacle((-10.0, 0.0), 0.8)
    worst = {'post': math.inf, 'wall': math.inf}
    for _ in range(100):
        for thing in worst:
            if thing == 'post':
                bearing = rng.uniform(-math.pi, math.pi)
                outward = np.array([math.cos(bearing), math.sin(bearing)])
                centre = np.array(post.center) + (post.radius + rng.uniform(0.0, 0.3)) * outward
                controller = FleetController(PARAMS, [post], fleet_size=2, body_offset=L)
            else:
                outward = np.array([-1.0, 0.0])
                centre = np.array([-arena.margin - rng.uniform(0.0, 0.3), rng.uniform(-5, 5)])
                controller = FleetController(PARAMS, fleet_size=2, body_offset=L, arena=arena)
            heading = math.atan2(-outward[1], -outward[0]) + rng.uniform(-0.5, 0.5)  # nose in
            other = centre + (R + rng.uniform(0.0, 0.1)) * outward
            centres, headings = np.array([centre, other]), np.array([heading, heading])
            points = lookahead_point(centres, headings, L)
            kinds = np.array([[KIND_ABSENT, KIND_MOVING], [KIND_MOVING, KIND_ABSENT]], dtype=np.int8)
            steering = None
            if car:
                kinds = car_like_pair_kinds(kinds, np.array([True, False]), np.tile([True, False], (2, 1)))
                slope = L / MODEL_LIMITS[RobotModel.CAR_LIKE].min_turning_radius
                steering = Steering(np.array([0]), headings[:1], np.full(1, slope), np.ones(1, dtype=bool), np.ones(1))
            target = centre - 6.0 * outward
            result = controller.step(points, points, kinds, target, np.zeros((2, 2)),
                                     body=BodyOffsets(np.full(2, L), np.full(2, L)), other_velocities=np.zeros((2, 2)),
                                     steering=steering, bodies=BodyPoses(centres, headings, centres,
                                                                         other_headings=headings))
            # The violated point row gives way to the body row, which u = 0 keeps: no squeeze, no fallback.
            assert not result.fallback[0], result.reasons[0]
            v, omega = unicycle_command(result.u, headings, L)
            v[:1], omega[:1] = limit_command(v[:1], omega[:1],
                                             MODEL_LIMITS[RobotModel.CAR_LIKE if car else RobotModel.UNICYCLE])
            moved, _ = integrate_unicycle(centres, headings, v, omega, PARAMS.control_period_s)
            clearance = (float(np.linalg.norm(moved[0] - post.center)) - post.radius if thing == 'post'
                         else float(-arena.margin - moved[0, 0]))
            worst[thing] = min(worst[thing], clearance, _bodies_min(moved) - R + 0.0)
    assert min(worst.values()) >= -1e-3, worst


def _leave(centres: np.ndarray, headings: np.ndarray, cars: np.ndarray, target: np.ndarray,
           seconds: float) -> np.ndarray:
    """Every robot's QP (the cars' steering filter) and exact motion of its
    base for ``seconds``, the bodies checked r apart throughout: the bodies at the end."""
    count = len(centres)
    controller = FleetController(PARAMS, fleet_size=count, body_offset=L)
    kinds = np.full((count, count), KIND_MOVING, dtype=np.int8)
    kinds[np.arange(count), np.arange(count)] = KIND_ABSENT
    kinds = car_like_pair_kinds(kinds, cars, np.tile(cars, (count, 1)))
    body = BodyOffsets(np.full(count, L), np.full(count, L))
    car_limits = MODEL_LIMITS[RobotModel.CAR_LIKE]
    directions = np.ones(int(cars.sum()))
    slope = np.full(len(directions), L / car_limits.min_turning_radius)
    for _ in range(int(seconds / PARAMS.control_period_s)):
        points = lookahead_point(centres, headings, L)
        steering = Steering(np.flatnonzero(cars), headings[cars], slope, np.ones(len(directions), dtype=bool),
                            directions)
        result = controller.step(points, points, kinds, target, np.zeros((count, 2)), body=body,
                                 other_velocities=np.zeros((count, 2)), steering=steering,
                                 bodies=BodyPoses(centres, headings, centres, other_headings=headings))
        v, omega = unicycle_command(result.u, headings, L)
        v[cars], omega[cars] = limit_command(v[cars], omega[cars], car_limits)
        centres, headings = integrate_unicycle(centres, headings, v, omega, PARAMS.control_period_s)
        assert _bodies_min(centres) >= R - 1e-3
    return centres


def test_two_bodies_in_contact_slide_along_it_instead_of_locking(monkeypatch):
    """A unicycle and a car parked r apart, the target beyond the car: a
    body row bounds only the speed along the heading, so a unicycle whose
    nominal points into the other body turns until it heads there and then
    stands at h = 0, and the car it blocks stands too. Sliding its nominal
    along the contact, it leaves."""
    import lttconvoy_ros.core.qp.controller as controller_module
    centres = np.array([[3.129, -0.016], [1.632, -0.12]])
    headings = np.array([-1.83, 1.98])
    cars = np.array([False, True])
    target = np.array([0.377, -7.87])
    moved = np.linalg.norm(_leave(centres, headings, cars, target, 40.0) - centres, axis=1)
    monkeypatch.setattr(controller_module, 'slid_along_contacts', lambda params, rows, nominal: nominal)
    locked = np.linalg.norm(_leave(centres, headings, cars, target, 40.0) - centres, axis=1)
    assert moved.min() > 3.0 and locked.max() < 0.5, (moved, locked)
