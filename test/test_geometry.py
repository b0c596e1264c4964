"""Geometric helpers and obstacles (no ROS)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from lttconvoy_ros.core.errors import ConvoyInputError
from lttconvoy_ros.core.geometry import (
    Arena,
    Obstacle,
    all_finite,
    arena_from_flat,
    as_point,
    obstacles_from_flat,
    quaternion_problem,
    rotated_by_quaternion,
    unit_vectors,
    yaw_of_quaternion,
)


def test_unit_vectors_of_a_zero_vector_take_the_first_axis():
    norms, units = unit_vectors(np.array([[3.0, 4.0], [0.0, 0.0]]))
    assert norms.tolist() == [5.0, 0.0] and units.tolist() == [[0.6, 0.8], [1.0, 0.0]]


@pytest.mark.parametrize('yaw', [0.0, 0.5, -2.0, math.pi - 1e-9])
def test_yaw_of_a_planar_quaternion(yaw):
    q = SimpleNamespace(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))
    assert yaw_of_quaternion(q) == pytest.approx(yaw)


@pytest.mark.parametrize('q,bad', [((0.0, 0.0, 0.0, 1.0), False), ((0.0, 0.0, 0.6, 0.8 + 1e-6), False),
                                   ((0.0, 0.0, 0.0, 0.0), True), ((0.0, 0.0, 1.0, 1.0), True),
                                   ((0.0, 0.0, math.nan, 1.0), True), ((0.0, 0.0, 0.0, math.inf), True)])
def test_only_unit_quaternions_are_orientations(q, bad):
    problem = quaternion_problem(SimpleNamespace(x=q[0], y=q[1], z=q[2], w=q[3]))
    assert (problem is not None) == bad, problem


def test_a_vector_rotated_by_a_quaternion_is_rotated_by_its_matrix():
    """Against the rotation matrix of the same quaternion (the standard
    formula), for random rotations, and a yaw of 90 degrees turning x into y."""
    rng = np.random.default_rng(5)
    for _ in range(50):
        x, y, z, w = rng.normal(size=4) / 1.0
        norm = math.sqrt(x * x + y * y + z * z + w * w)
        x, y, z, w = x / norm, y / norm, z / norm, w / norm
        matrix = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                           [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                           [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        vector = tuple(rng.normal(size=3))
        rotated = rotated_by_quaternion(SimpleNamespace(x=x, y=y, z=z, w=w), vector)
        np.testing.assert_allclose(rotated, matrix @ np.array(vector), atol=1e-12)
    quarter = SimpleNamespace(x=0.0, y=0.0, z=math.sin(math.pi / 4), w=math.cos(math.pi / 4))
    np.testing.assert_allclose(rotated_by_quaternion(quarter, (0.05, 0.0, 0.0)), (0.0, 0.05, 0.0), atol=1e-15)


def test_obstacles_from_a_flat_parameter_list():
    assert obstacles_from_flat([0.0], 2) == () and obstacles_from_flat([], 3) == ()
    assert obstacles_from_flat([2, 8, 0, 1.2], 3) == (Obstacle((2.0, 8.0, 0.0), 1.2),)
    with pytest.raises(ConvoyInputError, match='3-tuples'):
        obstacles_from_flat([1.0, 2.0], 2)
    with pytest.raises(ConvoyInputError, match='positive'):
        obstacles_from_flat([1.0, 2.0, -1.0], 2)


def test_points_are_checked_and_copied():
    values = np.array([1.0, 2.0])
    point = as_point(values, 2, 'position')
    point[0] = 9.0
    assert values[0] == 1.0
    with pytest.raises(ConvoyInputError, match='NaN'):
        as_point([math.nan, 0.0], 2, 'position')


def test_an_arena_is_a_convex_polygon_stored_counter_clockwise():
    clockwise = Arena(((0, 0), (0, 5), (5, 5), (5, 0)), margin=0.3)
    assert clockwise.vertices[0] == (5.0, 0.0)            # reversed into counter-clockwise order
    points = np.array([[2.5, 2.5], [0.1, 2.5], [5.5, 1.0]])
    assert np.allclose(clockwise.clearance(points), [2.2, -0.2, -0.8])
    assert arena_from_flat([0.0], 0.0) is None and arena_from_flat([], 0.0) is None
    assert arena_from_flat([0, 0, 4, 0, 4, 3], 0.1).clearance(np.array([2.0, 1.0])) == pytest.approx(0.3)
    for bad in ([(0, 0), (1, 0)], [(0, 0), (2, 0), (1, 1), (2, 2), (0, 2)], [(0, 0), (1, 0), (2, 0)],
                [(0, 0), (1, 0), (float('nan'), 1)]):
        with pytest.raises(ConvoyInputError):
            Arena(tuple(bad))
    with pytest.raises(ConvoyInputError, match='flat list'):
        arena_from_flat([0, 0, 1], 0.0)
    with pytest.raises(ConvoyInputError, match='margin'):
        Arena(((0, 0), (1, 0), (0, 1)), margin=-1)


@pytest.mark.parametrize('size', [1, 6, 64, 65, 500])
def test_all_finite_finds_every_nan_and_infinity(size):
    values = np.full(size, 1.7e308)  # their sum overflows: still finite
    assert all_finite(values) and all_finite(values.reshape(1, -1))
    for bad in (math.nan, math.inf, -math.inf):
        for where in {0, size // 2, size - 1}:
            broken = values.copy()
            broken[where] = bad
            assert not all_finite(broken)
    assert all_finite(np.zeros((0, 3)))


def test_the_largest_clearance_is_the_inscribed_circles_radius_less_the_margin():
    from lttconvoy_ros.core.geometry import Arena
    assert Arena(((0, 0), (5, 0), (5, 5), (0, 5)), 0.3).largest_clearance() == pytest.approx(2.2)
    assert Arena(((0, 0), (10, 0), (10, 3), (0, 3)), 0.0).largest_clearance() == pytest.approx(1.5)
    assert Arena(((0, 0), (4, 0), (0, 3)), 0.0).largest_clearance() == pytest.approx(1.0)  # 3-4-5: r = 1
    # Sampled: no point inside has more clearance.
    arena = Arena(((0, 0), (6, 1), (5, 4), (1, 5)), 0.2)
    grid = np.stack(np.meshgrid(np.linspace(0, 6, 121), np.linspace(0, 5, 101)), axis=-1).reshape(-1, 2)
    assert arena.largest_clearance() >= float(arena.clearance(grid).max()) - 1e-9
    assert arena.largest_clearance() <= float(arena.clearance(grid).max()) + 0.05


def test_walls_that_leave_the_ring_no_room_anywhere_are_said_with_the_room_it_needs():
    from lttconvoy_ros.core.geometry import Arena
    from lttconvoy_ros.core.qp.standoff import ring_room, room_problem
    rho, offset = 1.316, 0.2
    assert ring_room(rho, offset) == pytest.approx(1.516)
    assert room_problem(Arena(((0, 0), (5, 0), (5, 5), (0, 5)), 0.3), rho, offset) is None
    said = room_problem(Arena(((0, 0), (3.6, 0), (3.6, 3.6), (0, 3.6)), 0.3), rho, offset)
    assert said is not None and 'at most 1.50 m' in said and 'needs 1.52 m' in said


def test_a_target_moving_towards_a_wall_needs_the_barriers_stopping_room_too():
    """The ring holds its shape while every robot can move at the target's
    velocity: a wall's row n . u <= gamma h lets a robot move towards it at
    v_n only while h >= v_n / gamma, so the room needed there grows by that."""
    from lttconvoy_ros.core.geometry import Arena
    from lttconvoy_ros.core.qp.standoff import path_room_problem, ring_room, wall_room
    rho, offset, gamma = 1.316, 0.2, 0.16
    arena = Arena(((0, 0), (5, 0), (5, 5), (0, 5)), 0.3)
    room, needed = wall_room(arena, np.array([2.5, 2.5]), np.zeros(2), ring_room(rho, offset), gamma)
    assert room == pytest.approx(2.2) and needed == pytest.approx(ring_room(rho, offset))
    room, needed = wall_room(arena, np.array([3.0, 2.5]), np.array([0.06, 0.0]), ring_room(rho, offset), gamma)
    assert room == pytest.approx(1.7) and needed == pytest.approx(1.516 + 0.06 / gamma)
    # Moving away from the nearest wall: the wall behind needs no more than the ring.
    room, needed = wall_room(arena, np.array([3.0, 2.5]), np.array([-0.06, 0.0]), ring_room(rho, offset), gamma)
    assert needed == pytest.approx(1.516)
    # Batched: (T, 2) points and velocities.
    room, needed = wall_room(arena, np.array([[2.5, 2.5], [3.0, 2.5]]), np.array([[0.0, 0.0], [0.06, 0.0]]),
                             ring_room(rho, offset), gamma)
    assert room.shape == needed.shape == (2,)
    # The paper's case 1 path: the room short at its start (the west wall) and towards its end (the east).
    times = np.arange(0.0, 40.05, 0.05)
    path = np.stack([0.8 + 0.06 * times, np.full_like(times, 2.5)], axis=1)
    said = path_room_problem(arena, rho, offset, gamma, times, path)
    assert said is not None and '0.0-16.9 s, 33.5-40.0 s' in said and '0.50 m to a wall' in said
    assert path_room_problem(arena, rho, offset, gamma, times[:100], path[:100] + [1.4, 0.0]) is None  # 2.2-2.5 m


def test_spaced_points_keep_their_spacing_and_clearance_and_widen_a_box_that_jams():
    from lttconvoy_ros.core.geometry import spaced_points
    rng = np.random.default_rng(0)
    points = spaced_points(rng, 12, np.array([5.0, 0.0, 1.0]), 0.5, 1.0, np.zeros(3), 4.6)
    gaps = np.linalg.norm(points[:, None] - points[None], axis=2) + np.eye(12) * 1e9
    assert gaps.min() >= 1.0 and np.linalg.norm(points, axis=1).min() > 4.6   # a 1 m box could not hold 12
    again = spaced_points(np.random.default_rng(0), 12, np.array([5.0, 0.0, 1.0]), 0.5, 1.0, np.zeros(3), 4.6)
    assert np.array_equal(points, again)
