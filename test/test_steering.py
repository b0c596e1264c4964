"""Car-like robots: every command inside what the base executes, the barriers
kept, and the paper's mixed fleet settling (core/qp/steering, core/vehicles)."""

import dataclasses
import math

import numpy as np
import pytest

from lttconvoy_ros.core.geometry import Arena
from lttconvoy_ros.core.nid import unicycle_command
from lttconvoy_ros.core.params import PAPER_2D
from lttconvoy_ros.core.qp import ConvoyController
from lttconvoy_ros.core.qp.steering import Steering, TrackingInput, reference_points, tracking_reference
from lttconvoy_ros.core.scenarios import load_builtin, with_overrides
from lttconvoy_ros.core.simulator import simulate
from lttconvoy_ros.core.vehicles import HUNTER_1, SteeringActuator

STANDOFF = PAPER_2D.replace(formulation='standoff', sensing_radius=4.4)
R_MIN = HUNTER_1.min_turning_radius
L = STANDOFF.lookahead


def executable(u, heading, can_reverse=True, tolerance=1e-7):
    """(v, omega) of the NID for u satisfy |omega| <= |v| / R_min (and v >= 0 without reversing)."""
    v, omega = unicycle_command(np.asarray(u), heading, L)
    return abs(omega) <= abs(v) / R_MIN + tolerance and (can_reverse or v >= -tolerance)


def car(can_reverse=True, arena=None):
    return ConvoyController(STANDOFF, fleet_size=3, own_offset=L, arena=arena, min_turning_radius=R_MIN,
                            can_reverse=can_reverse)


@pytest.mark.parametrize('can_reverse', [True, False])
def test_commands_stay_inside_the_turning_limit_from_any_heading_and_place(can_reverse):
    rng = np.random.default_rng(3)
    controller = car(can_reverse)
    for _ in range(300):
        heading = rng.uniform(-math.pi, math.pi)
        position = rng.uniform(-3, 3, 2)
        neighbours = rng.uniform(-4, 4, (2, 2))
        target = rng.uniform(-1, 1, 2)
        v_hat = rng.uniform(-0.1, 0.1, 2)
        result = controller.step(position, neighbours, target, v_hat, heading=heading,
                                 centroid=np.vstack([position, neighbours]).mean(axis=0))
        assert np.all(np.isfinite(result.u)) and np.abs(result.u).max() <= STANDOFF.input_limit + 1e-12
        assert executable(result.u, heading, can_reverse), (heading, result.u)


def test_a_car_heading_away_from_a_close_neighbour_cannot_be_driven_into_it():
    """The neighbour straight ahead, 0.05 m outside the barrier: whatever the
    tracking law asks, the filtered command does not close the gap faster than
    the barrier allows (the keep-out and arena aside, only the pair row)."""
    controller = car()
    radius = STANDOFF.collision_radius + 2 * L
    for heading in np.linspace(-math.pi, math.pi, 13):
        ahead = np.array([math.cos(heading), math.sin(heading)])
        position = np.array([0.0, 0.0])
        neighbour = position + (radius + 0.05) * ahead
        # The target behind the neighbour: the tracking law wants to go forward.
        result = controller.step(position, np.zeros((0, 2)), neighbour + 2 * ahead, 0.06 * ahead,
                                 static_neighbours=[neighbour], offsets=[L], heading=heading)
        closing = float(result.u @ ahead)
        gamma = 2 * STANDOFF.input_limit / STANDOFF.eta2
        assert closing <= gamma * 0.05 + 1e-9, (heading, result.u)
        assert executable(result.u, heading)


def test_a_car_needs_its_heading():
    with pytest.raises(Exception, match='heading'):
        car().step([0.0, 0.0], [[3.0, 0.0]], [0.0, 2.0], [0.0, 0.0])


def test_the_tracking_law_aligns_with_the_target_and_reverses_only_when_far_behind():
    steering = Steering(np.arange(3), np.array([0.1, math.pi - 0.1, math.pi / 2]), np.full(3, L / R_MIN),
                        np.ones(3, dtype=bool), np.ones(3))
    points = np.array([[0.0, -1.3], [0.0, 1.3], [-1.3, 0.0]])
    given = TrackingInput(points, np.zeros((3, 2)), np.tile([0.06, 0.0], (3, 1)), np.zeros((3, 2)), 1.3)
    reference = tracking_reference(steering, given, L, 0.2)
    # Nearly aligned: forward; nearly opposite: backwards (mirrored); across: forward, turning.
    assert steering.directions.tolist() == [1.0, -1.0, 1.0]
    for u, heading in zip(reference, steering.headings, strict=True):
        assert executable(u, heading)
    v, omega = unicycle_command(reference[2], steering.headings[2], L)
    assert v > 0 and omega < 0   # heading north, the target going east: turns right while moving


def test_at_a_standing_target_a_car_drives_to_the_sphere_from_any_heading_and_parks_on_it():
    """Kanayama's law alone gives omega = 0 at v_r = 0: a car whose heading
    points past the sphere would never turn. It heads for the sphere instead
    (its own bearing shifted by the centroid error), turning as it goes, and
    stands once there with the centroid on the target."""
    rho = 1.3
    for heading in np.linspace(-math.pi, math.pi, 9):
        point, steps = np.array([6.0, 0.0]), 0
        heading_now = float(heading)
        steering = Steering(np.arange(1), np.array([heading_now]), np.full(1, L / R_MIN), np.ones(1, dtype=bool),
                            np.ones(1))
        while abs(np.linalg.norm(point) - rho) > 0.02 and steps < 3000:
            steering.headings[:] = heading_now
            given = TrackingInput(point[None], np.zeros((1, 2)), np.zeros((1, 2)), np.full((1, 2), 0.3), rho)
            u = tracking_reference(steering, given, L, 0.2)[0]
            assert executable(u, heading_now)
            v, omega = unicycle_command(u, heading_now, L)
            base = point - L * np.array([math.cos(heading_now), math.sin(heading_now)])
            base = base + 0.1 * v * np.array([math.cos(heading_now), math.sin(heading_now)])
            heading_now += 0.1 * omega
            point = base + L * np.array([math.cos(heading_now), math.sin(heading_now)])
            steps += 1
        assert steps < 3000, heading  # reached the sphere
    parked = TrackingInput(np.array([[rho, 0.0]]), np.zeros((1, 2)), np.zeros((1, 2)), np.zeros((1, 2)), rho)
    assert np.allclose(tracking_reference(steering, parked, L, 0.2), 0.0)  # on the sphere, centred: stands
    off_centre = TrackingInput(np.array([[rho, 0.0]]), np.zeros((1, 2)), np.zeros((1, 2)),
                               np.array([[0.0, 0.3]]), rho)
    assert np.linalg.norm(tracking_reference(steering, off_centre, L, 0.2)) > 0.01  # the centroid off: moves


@pytest.mark.parametrize('moving', [False, True])
def test_a_car_reference_turns_at_most_60_degrees_round_the_target_so_its_way_clears_the_keepout(moving):
    """A centroid error larger than the ring would put the shifted point on
    the far side of the target; the reference is turned at most 60 degrees
    from the car's own bearing, so the straight way to it from outside the
    ring passes the target no closer than cos 30 degrees times the nearer
    end (the band's inner edge 0.7 rho for a moving target, rho for a
    standing one): outside the keep-out, rho / 2."""
    rho, rng = 1.3, np.random.default_rng(4)
    points = rng.uniform(-6.0, 6.0, (200, 2))
    points = points[np.linalg.norm(points, axis=1) > 0.7 * rho]
    errors = rng.uniform(-8.0, 8.0, points.shape)
    velocities = np.tile([0.05, 0.0] if moving else [0.0, 0.0], (len(points), 1))
    given = TrackingInput(points, np.zeros_like(points), velocities, errors, rho)
    references = reference_points(given, L, np.full(len(points), moving))
    turns = np.abs(np.angle(np.exp(1j * (np.arctan2(references[:, 1], references[:, 0])
                                         - np.arctan2(points[:, 1], points[:, 0])))))
    assert turns.max() <= math.pi / 3 + 1e-9 and turns.max() > math.pi / 3 - 1e-3   # the bound is reached
    step = references - points
    along = np.clip(np.einsum('ij,ij->i', -points, step) / np.einsum('ij,ij->i', step, step), 0.0, 1.0)
    closest = np.linalg.norm(points + along[:, None] * step, axis=1)
    outside = np.linalg.norm(points, axis=1) >= rho    # from inside the band the way starts inside the ring
    inner = (0.7 if moving else 1.0) * rho
    assert closest[outside].min() >= inner * math.cos(math.pi / 6) - 1e-9 > rho / 2


def test_actuator_follows_commands_with_limited_rates():
    actuator = SteeringActuator(0.65, 0.444, max_acceleration=1.0, max_steering_rate=1.0)
    v, omega = actuator.step(1.0, 1.0, 0.1)
    assert float(v) == pytest.approx(0.1) and float(actuator.steering) == pytest.approx(0.1)
    for _ in range(50):
        v, omega = actuator.step(1.0, 10.0, 0.1)
    assert float(actuator.steering) == pytest.approx(0.444)     # saturated at the steering limit
    assert float(omega) == pytest.approx(float(v) * math.tan(0.444) / 0.65)


@pytest.mark.parametrize('heading', [0.0, 1.57, 3.14, -1.57, -2.4])
def test_the_papers_mixed_fleet_converges_from_any_hunter_heading_without_walls(heading):
    """Hunter + 2 Scouts, the paper's target speed, 60 s, no arena: the three
    objectives and the input bound, with the Hunter's heading varied."""
    base = with_overrides(load_builtin('paper_2d_case1'), formulation='standoff', duration_s=60.0)
    robots = list(base.robots)
    robots[0] = dataclasses.replace(robots[0], heading=heading)
    result = simulate(dataclasses.replace(base, robots=tuple(robots), arena=None))
    evaluation = result.evaluate()
    assert evaluation.passed, {k: (o.passed, o.value) for k, o in evaluation.objectives.items()}
    # The Hunter's own commands, as its base received them, within its turning limit.
    v, omega = result.commands[:-1, 0, 0], result.commands[:-1, 0, 1]
    assert np.all(np.abs(omega) <= np.abs(v) / R_MIN + 1e-9)


def test_the_papers_fleet_inside_the_walls_reaches_every_objective():
    """paper_2d_case1 as shipped (5 m x 5 m arena, 40 s): Objectives 1-3,
    the input bound and the walls, with every body inside them."""
    arena = Arena(((0.0, 0.0), (5.0, 0.0), (5.0, 5.0), (0.0, 5.0)), margin=0.3)
    result = simulate(with_overrides(load_builtin('paper_2d_case1'), formulation='standoff'))
    assert result.scenario.arena == arena
    assert float(arena.clearance(result.poses[..., :2]).min()) >= -0.015
    evaluation = result.evaluate()
    assert 'arena' in evaluation.objectives
    assert evaluation.passed, {k: (o.passed, o.value) for k, o in evaluation.objectives.items()}


def test_a_car_that_cannot_stay_safe_forwards_backs_away_if_it_may():
    """The target drives straight at the car's nose, at its keep-out: no
    forward (or standing) command keeps the keep-out; backwards does."""
    controller = car(can_reverse=True)
    keepout = controller.keepout_radius + L
    target = np.array([keepout + 0.012, 0.0])
    result = controller.step([0.0, 0.0], np.zeros((0, 2)), target, [-0.1, 0.0], heading=0.0)
    assert not result.fallback and result.u[0] < -0.09 and executable(result.u, 0.0)
    # Without reversing it can only do its least-bad forward command, and says so.
    stuck = car(can_reverse=False).step([0.0, 0.0], np.zeros((0, 2)), target, [-0.1, 0.0], heading=0.0)
    assert stuck.fallback and 'steering QP' in stuck.reason and executable(stuck.u, 0.0, can_reverse=False)


def test_a_car_in_its_place_on_a_turning_target_turns_with_it():
    """Kanayama's feed-forward omega_r: a car on its reference, aligned with
    the target's travel, turns at the target's rate (no heading error needed
    to turn); the rate given as none, it would not turn at all."""
    rho, speed, rate = 1.3, 0.05, 0.015
    for turn_rates, expected in ((np.array([rate]), rate), (None, 0.0)):
        steering = Steering(np.arange(1), np.zeros(1), np.full(1, L / R_MIN), np.ones(1, dtype=bool), np.ones(1),
                            turn_rates)
        given = TrackingInput(np.array([[0.0, -rho]]), np.zeros((1, 2)), np.array([[speed, 0.0]]), np.zeros((1, 2)),
                              rho)
        v, omega = unicycle_command(tracking_reference(steering, given, L, 0.2)[0], 0.0, L)
        assert v == pytest.approx(speed) and omega == pytest.approx(expected, abs=1e-12)


def test_a_nodes_controller_counts_a_car_neighbour_as_working_as_the_simulator_does():
    """A pair with a car is kept in full (STEERED), yet the car works: a node
    hears it among its standing neighbours (the fleet view's ``steered``
    flags), and its controller must take the simulator's step: the car
    counted in the fleet's standoff radius (N = 4, not the 3 without it) and
    in the spreading. Given as merely standing, the step would differ."""
    from lttconvoy_ros.core.fleet_view import FleetView, ViewLimits, neighbour_kinds
    from lttconvoy_ros.core.qp import FleetController
    from lttconvoy_ros.core.qp.steering import car_like_pair_kinds
    rng, differs = np.random.default_rng(11), 0
    for _ in range(20):
        position, target = rng.uniform(-1.0, 1.0, 2), np.zeros(2)
        others = rng.uniform(-3.5, 3.5, (3, 2))                 # two unicycles, then the car
        velocities = rng.uniform(-0.05, 0.05, (3, 2))
        v_hat = rng.uniform(-0.05, 0.05, 2)
        kinds = car_like_pair_kinds(neighbour_kinds(STANDOFF, np.zeros(3, dtype=bool))[None, :], False,
                                    np.array([False, False, True]))
        simulated = FleetController(STANDOFF, fleet_size=4).step(position[None], others, kinds, target, v_hat[None],
                                                                  other_velocities=velocities)
        node = ConvoyController(STANDOFF, neighbour_capacity=3, fleet_size=4)
        given = dict(static_neighbours=others[2:], static_velocities=velocities[2:],
                     neighbour_velocities=velocities[:2])
        stepped = node.step(position, others[:2], target, v_hat, steered=[True], **given)
        assert np.allclose(stepped.u, simulated.u[0], atol=1e-12), (stepped.u, simulated.u[0])
        as_standing = ConvoyController(STANDOFF, neighbour_capacity=3, fleet_size=4).step(
            position, others[:2], target, v_hat, **given)
        differs += not np.allclose(as_standing.u, simulated.u[0], atol=1e-6)
    assert differs >= 10, differs
    # The fleet view says which of its standing neighbours are a car's pairs.
    view = FleetView('robot1', ['robot1', 'robot2', 'robot3'], ViewLimits(), input_limit=STANDOFF.input_limit)
    for name, x in (('robot1', 0.0), ('robot2', 2.0), ('robot3', -2.0)):
        for k in range(3):  # heard, and heard moving: a cooperating robot's track
            view.accept_odometry(name, 1_000_000_000 + k * 50_000_000, np.array([x, 0.0, 0.0]), 0.0,
                                 1.0 + k * 0.05, 1_000_000_000 + k * 50_000_000)
        view.heard_controller(name, np.zeros(2), 1.1, np.array([x, 0.0]))
    seen = view.neighbours(STANDOFF, 1.1, {'robot2': np.array([2.0, 0.0]), 'robot3': np.array([-2.0, 0.0])},
                           {'robot2': 0.0, 'robot3': 0.0}, car_like=frozenset({'robot3'}))
    assert len(seen.moving) == 1 and len(seen.static) == 1 and seen.steered.tolist() == [True]


def test_the_cars_of_a_fleet_of_cars_alone_take_evenly_spaced_places_in_their_order():
    """Each car works the arrangement out from what it sees (itself and the
    others): the places are 2 pi / N apart in the cars' cyclic order, turned
    to be nearest their bearings, so their centroid is on the target."""
    from lttconvoy_ros.core.qp.steering import ring_slot_bearings
    rng = np.random.default_rng(5)
    for count in (3, 4, 5):
        for _ in range(20):
            bearings = np.sort(rng.uniform(-math.pi, math.pi, count))
            points = 2.0 * np.stack([np.cos(bearings), np.sin(bearings)], axis=1)
            slots = np.empty(count)
            for i in range(count):
                others = np.delete(points, i, axis=0)
                slots[i] = ring_slot_bearings(points[i:i + 1], np.zeros((1, 2)), others[None],
                                              np.ones((1, count - 1), dtype=bool))[0]
            gaps = np.mod(np.diff(np.append(slots, slots[0])), 2 * math.pi)
            assert np.allclose(gaps, 2 * math.pi / count, atol=1e-9), (bearings, slots)
            assert np.allclose(np.exp(1j * slots).sum(), 0.0, atol=1e-9)   # balanced round the target
            # The nearest such spacing: the circular mean of the cars' offsets from their places is 0.
            assert np.angle(np.exp(1j * (bearings - slots)).sum()) == pytest.approx(0.0, abs=1e-9)
    # Robots not seen working are left out of the arrangement.
    at = np.radians([60.0, 120.0, 200.0])
    others = 2.0 * np.stack([np.cos(at), np.sin(at)], axis=1)[None]
    points, targets = np.array([[2.0, 0.0]]), np.zeros((1, 2))
    without = ring_slot_bearings(points, targets, others, np.array([[True, False, True]]))
    assert without == pytest.approx(ring_slot_bearings(points, targets, others[:, [0, 2]], np.ones((1, 2), bool)))
    assert abs(without[0] - ring_slot_bearings(points, targets, others, np.ones((1, 3), bool))[0]) > 0.1


def test_a_car_takes_its_place_in_the_order_only_in_a_fleet_of_cars_alone():
    """With a unicycle in the fleet the car's reference keeps its own bearing
    (the unicycles balance round it); among cars alone it turns towards its
    place in the order: in the fleet's controller (the simulator's) and in
    a node's, each command inside what the car executes."""
    from lttconvoy_ros.core.qp import FleetController
    from lttconvoy_ros.core.vocabulary import KIND_STEERED
    target, v_hat = np.zeros(2), np.array([0.05, 0.0])
    at = np.radians([10.0, 75.0, 200.0])           # two cars near each other: the ring is unbalanced
    position, others = 2.2 * np.array([math.cos(at[0]), math.sin(at[0])]), 2.2 * np.stack([np.cos(at[1:]),
                                                                                          np.sin(at[1:])], axis=1)
    kinds = np.full((1, 2), KIND_STEERED, dtype=np.int8)
    simulated, stepped = {}, {}
    for cars_only in (False, True):
        steering = Steering(np.arange(1), np.array([0.0]), np.full(1, L / R_MIN), np.ones(1, dtype=bool), np.ones(1),
                            cars_only=np.array([cars_only]))
        fleet = FleetController(STANDOFF, fleet_size=3, body_offset=L)
        simulated[cars_only] = fleet.step(position[None], others, kinds, target, v_hat[None], steering=steering).u[0]
        node = ConvoyController(STANDOFF, neighbour_capacity=2, fleet_size=3, own_offset=L,
                                min_turning_radius=R_MIN, cars_only=cars_only)
        stepped[cars_only] = node.step(position, np.zeros((0, 2)), target, v_hat, static_neighbours=others,
                                       steered=[True, True], heading=0.0).u
        assert executable(simulated[cars_only], 0.0) and executable(stepped[cars_only], 0.0)
    assert not np.allclose(simulated[False], simulated[True], atol=1e-6)
    assert not np.allclose(stepped[False], stepped[True], atol=1e-6)
