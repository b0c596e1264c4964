"""Obstacles and walls by group: each robot's rows come from its own group's only."""

import numpy as np
import pytest

from lttconvoy_ros.core.errors import ConvoyInputError
from lttconvoy_ros.core.geometry import Arena, Obstacle
from lttconvoy_ros.core.params import ConvoyParams
from lttconvoy_ros.core.qp import FleetController
from lttconvoy_ros.core.qp.rows import build_rows
from lttconvoy_ros.core.qp.steering import inside_walls
from lttconvoy_ros.core.qp.surroundings import Surroundings
from lttconvoy_ros.core.vocabulary import KIND_MOVING, ROW_ARENA, ROW_OBSTACLE

PARAMS = ConvoyParams(sensing_radius=4.4, input_limit=0.2, formulation='standoff')
SQUARE = Arena(((-10.0, -10.0), (10.0, -10.0), (10.0, 10.0), (-10.0, 10.0)), 0.3)
TRIANGLE = Arena(((-6.0, -6.0), (8.0, -6.0), (-6.0, 8.0)), 0.5)
GROUPS = [((Obstacle((1.0, 2.0), 0.4),), SQUARE), ((Obstacle((-3.0, 0.5), 0.3), Obstacle((2.0, -2.0), 0.6)), TRIANGLE)]


def test_each_robot_has_its_own_groups_obstacles_and_walls_in_order():
    surroundings = Surroundings.of(2, GROUPS)
    robots, obstacles = surroundings.obstacle_pairs(np.array([1, 0, 1]))
    assert robots.tolist() == [0, 0, 1, 2, 2] and obstacles.tolist() == [1, 2, 0, 1, 2]
    assert surroundings.walls is not None
    robots, walls = surroundings.walls.pairs(np.array([1, 0]))
    assert robots.tolist() == [0, 0, 0, 1, 1, 1, 1] and walls.tolist() == [4, 5, 6, 0, 1, 2, 3]
    normals, offsets, margins = surroundings.walls.by_slot(np.array([1, 0]))
    assert normals.shape == (2, 4, 2) and np.isinf(offsets[0, 3]) and np.isfinite(offsets[1]).all()
    assert margins[0, :3].tolist() == [0.5] * 3 and margins[1].tolist() == [0.3] * 4


def test_a_batch_of_groups_has_each_robots_rows_as_its_group_alone_would():
    rng = np.random.default_rng(3)
    positions = rng.uniform(-4.0, 4.0, (4, 2))
    others = rng.uniform(-4.0, 4.0, (4, 3, 2))
    kinds = np.full((4, 3), KIND_MOVING, dtype=np.int8)
    target, v_hat = np.zeros((4, 2)), rng.uniform(-0.05, 0.05, (4, 2))
    groups = np.array([0, 1, 1, 0])
    batch = build_rows(PARAMS, positions, others, kinds, target, v_hat, Surroundings.of(2, GROUPS), (3.0, 1.5),
                       groups=groups)
    for robot, group in enumerate(groups.tolist()):
        obstacles, arena = GROUPS[group]
        alone = build_rows(PARAMS, positions[robot:robot + 1], others[robot:robot + 1], kinds[robot:robot + 1],
                           target[robot:robot + 1], v_hat[robot:robot + 1], Surroundings.one(2, obstacles, arena),
                           (3.0, 1.5))
        mine = batch.select(robot)
        assert batch.kind[mine].tolist() == alone.kind.tolist()
        assert np.allclose(batch.matrix[mine], alone.matrix, atol=1e-12)
        assert np.allclose(batch.upper[mine], alone.upper, atol=1e-12)
        # An obstacle's index is into the batch's flat array: the same obstacle as the group's own.
        offset = 0 if group == 0 else len(GROUPS[0][0])
        posts = batch.kind[mine] == ROW_OBSTACLE
        assert posts.sum() == len(obstacles) and (batch.kind[mine] == ROW_ARENA).sum() == len(arena.offsets)
        assert (batch.index[mine][posts] - offset).tolist() == alone.index[alone.kind == ROW_OBSTACLE].tolist()


def test_a_reference_is_kept_inside_its_own_groups_walls():
    walls = Surroundings.of(2, GROUPS).walls
    assert walls is not None
    points = np.array([[9.9, 9.9], [9.9, 9.9], [0.0, 0.0]])
    groups = np.array([0, 1, 1])
    moved = inside_walls(points, walls, groups, lookahead=0.2)
    for point, group in zip(moved, groups.tolist(), strict=True):
        arena = GROUPS[group][1]
        assert float(arena.clearance(point)) >= 0.2 + 0.05 - 1e-9  # the look-ahead and the room beyond the margin
    assert np.array_equal(moved[2], points[2])  # inside already: unmoved
    assert not np.allclose(moved[0], moved[1])  # the square's corner is not the triangle's


def test_obstacles_and_groups_of_them_are_not_both_given():
    with pytest.raises(ConvoyInputError, match='not both'):
        FleetController(PARAMS, [Obstacle((0.0, 0.0), 0.5)], groups=GROUPS)
    with pytest.raises(ConvoyInputError, match='coordinates'):
        Surroundings.of(2, [((Obstacle((0.0, 0.0, 1.0), 0.5),), None)])
