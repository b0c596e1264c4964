import math

import numpy as np
import pytest

from lttconvoy_ros.core.metrics import (
    canonical_cycle,
    closest_approach,
    convergence_time,
    convoy_error,
    evaluate,
    hull_margin,
    ordering_neighbour_distances,
    ordering_pairs,
    recovery_time,
    spatial_ordering,
)
from lttconvoy_ros.core.ordering import ordering_graph, steady_pairs
from lttconvoy_ros.core.params import PAPER_2D, PAPER_3D


def hexagon(order_of_angles):
    """Robot i placed at angle order_of_angles[i] * 60 degrees."""
    return np.array([[math.cos(math.radians(60 * k + 10)), math.sin(math.radians(60 * k + 10))]
                     for k in order_of_angles]) * 2.0


def test_2d_ordering_is_anticlockwise_from_the_smallest_angle():
    positions = hexagon([2, 0, 3, 4, 5, 1])  # robot 1 at 10 deg, robot 5 at 70 deg, ...
    assert spatial_ordering(positions) == [1, 5, 0, 2, 3, 4]
    assert canonical_cycle([3, 4, 1, 5, 0, 2]) == (0, 2, 3, 4, 1, 5)


def test_3d_ordering_uses_the_best_fit_plane():
    flat = np.c_[hexagon([0, 1, 2, 3, 4, 5]), np.zeros(6)]
    tilt = np.array([[1, 0, 0], [0, math.cos(0.3), -math.sin(0.3)], [0, math.sin(0.3), math.cos(0.3)]])
    ordering = spatial_ordering(flat @ tilt.T + [1, 2, 3])
    assert canonical_cycle(ordering) in {(0, 1, 2, 3, 4, 5), (0, 5, 4, 3, 2, 1)}


def test_hull_margin_signs():
    triangle = np.array([[0.0, 0.0], [4.0, 0.0], [0.0, 4.0]])
    assert hull_margin(triangle, np.array([1.0, 1.0])) == pytest.approx(1.0)
    assert hull_margin(triangle, np.array([2.0, 0.0])) == pytest.approx(0.0, abs=1e-12)
    assert hull_margin(triangle, np.array([-1.0, 1.0])) == pytest.approx(-1.0)
    collinear = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    assert hull_margin(collinear, np.array([1.0, 0.5])) == pytest.approx(-0.5)


def test_distances_and_error():
    positions = np.array([[0.0, 0.0], [3.0, 0.0], [0.0, 4.0]])
    assert closest_approach(positions[None]) == (3.0, 0, (0, 1))
    assert np.allclose(convoy_error(positions, np.array([1.0, 1.0])), [0.0, 1.0 / 3])
    assert np.allclose(ordering_neighbour_distances(positions, [0, 1, 2]), [3, 5, 4])


def test_convergence_time():
    times = np.arange(6.0)
    assert convergence_time(times, np.array([1, 0.5, 0.01, 0.2, 0.01, 0.0]), 0.05) == 4.0
    assert convergence_time(times, np.array([1, 0.5, 0.01, 0.01, 0.01, 0.2]), 0.05) is None


def test_evaluate_passes_a_converged_triangle_and_fails_a_collision():
    side = 2.0
    triangle = np.array([[side / math.sqrt(3) * math.cos(a), side / math.sqrt(3) * math.sin(a)]
                         for a in (0.3, 0.3 + 2 * math.pi / 3, 0.3 + 4 * math.pi / 3)])
    times = np.linspace(0, 10, 101)
    velocity = np.array([0.06, 0.0])
    target = times[:, None] * velocity
    positions = triangle[None] + target[:, None, :]
    inputs = np.broadcast_to(velocity, positions.shape)
    result = evaluate(times, positions, target, PAPER_2D, inputs=inputs)
    assert result.passed, {k: o for k, o in result.objectives.items() if not o.passed}
    squeezed = positions.copy()
    squeezed[50, 1] = squeezed[50, 0] + [1.4, 0.0]
    bad = evaluate(times, squeezed, target, PAPER_2D, inputs=inputs)
    assert not bad.objectives['objective_3_collision_overlap_avoidance'].passed
    assert bad.min_inter_robot_pair == (0, 1) and bad.min_inter_robot_time_s == pytest.approx(5.0)


def test_steady_relative_speed_ignores_noise_but_sees_drift():
    rng = np.random.default_rng(0)
    times = np.linspace(0, 20, 401)
    triangle = np.array([[1.0, 0.0], [-0.5, 0.9], [-0.5, -0.9]]) * 1.2
    velocity = np.array([0.06, 0.0])
    target = times[:, None] * velocity
    noisy = triangle[None] + target[:, None, :] + rng.normal(0, 0.002, (len(times), 3, 2))
    steady = evaluate(times, noisy, target, PAPER_2D)
    assert steady.max_relative_speed_mps < 0.002  # per-sample differences would read ~0.08 m/s
    drifting = noisy.copy()
    drifting[:, 0, 0] += 0.02 * times  # robot 0 slides away at 2 cm/s
    assert evaluate(times, drifting, target, PAPER_2D).max_relative_speed_mps == pytest.approx(0.02, abs=0.003)


def test_recovery_time_counts_from_the_onset_until_the_error_stays_small():
    times = np.arange(0.0, 10.0, 0.5)
    error = np.where((times >= 4.0) & (times < 6.0), 0.5, 0.01)
    assert recovery_time(times, error, 3.0, 0.075) == pytest.approx(3.0)   # back at 6.0 s
    assert recovery_time(times, np.full_like(times, 0.01), 3.0, 0.075) == 0.0
    assert recovery_time(times, np.where(times > 8.0, 0.5, 0.01), 3.0, 0.075) is None


def _octahedron() -> np.ndarray:
    """Six robots at the vertices of an octahedron, 2 m from its centre."""
    return np.array([[2, 0, 0], [-2, 0, 0], [0, 2, 0], [0, -2, 0], [0, 0, 2], [0, 0, -2]], dtype=float)


def test_3d_ordering_pairs_are_the_hull_edges_of_a_spread_formation():
    pairs = ordering_pairs(_octahedron())
    # Each vertex of an octahedron touches the four that are not its opposite.
    assert len(pairs) == 12
    assert (0, 1) not in pairs and (2, 3) not in pairs and (4, 5) not in pairs
    # A cube's square faces split into triangles by qhull: their diagonals are no ordering pairs.
    cube = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
    assert len(ordering_pairs(cube)) == 12
    assert all(np.isclose(np.linalg.norm(cube[i] - cube[j]), 2.0) for i, j in ordering_pairs(cube))


def test_3d_ordering_is_steady_while_a_spread_formation_keeps_its_shape():
    """The best-fit-plane order flips for a formation with no preferred plane
    (1 cm of position noise turns the plane); the hull's adjacency does not."""
    rng = np.random.default_rng(3)
    samples = []
    plane_orders = set()
    for _ in range(40):
        jittered = _octahedron() + rng.normal(scale=0.01, size=(6, 3))
        samples.append(ordering_graph(jittered))
        plane_orders.add(canonical_cycle(spatial_ordering(jittered)))
    assert len(plane_orders) > 1            # what the earlier definition saw: a changing order
    assert steady_pairs(samples, samples[-1])


def test_3d_ordering_change_is_seen_when_two_robots_swap_sides():
    formation = _octahedron()
    swapped = formation.copy()
    # Robot 4 moves off the top towards robot 0's side, past the 0-2 edge: new hull neighbours.
    swapped[4] = [2.2, 2.2, 0.4]
    assert not steady_pairs([ordering_graph(formation)], ordering_graph(swapped))


def test_objective_2_in_3d_uses_the_hull_pairs():
    times = np.linspace(0.0, 10.0, 101)
    formation = _octahedron()
    positions = np.repeat(formation[None], len(times), axis=0)
    evaluation = evaluate(times, positions, np.zeros((len(times), 3)), PAPER_3D.replace(collision_radius=1.5))
    objective = evaluation.objectives['objective_2_flexible_ordering']
    assert objective.passed and evaluation.ordering_steady
    assert len(evaluation.final_ordering_pairs) == 12
    assert np.allclose(evaluation.final_ordering_distances, 2 * math.sqrt(2))
