"""The one-robot row builder (a node's) against the batched builder (the simulator's)."""

import math

import numpy as np
import pytest

from lttconvoy_ros.core.geometry import Arena, Obstacle
from lttconvoy_ros.core.params import PAPER_2D, PAPER_3D
from lttconvoy_ros.core.qp.one_robot import SCREEN_WITH_NUMPY_FROM, one_robot_rows
from lttconvoy_ros.core.qp.rows import BodyOffsets, build_rows
from lttconvoy_ros.core.qp.surroundings import Surroundings
from lttconvoy_ros.core.vocabulary import NeighbourKind, RowKind

KINDS = [NeighbourKind.ABSENT, NeighbourKind.MOVING, NeighbourKind.STANDING, NeighbourKind.STEERED]


def _draw(rng, params, others, obstacles, coincident, spread=6.0):
    n = params.dimension
    x = rng.uniform(-3, 3, n)
    points = x + rng.uniform(-spread, spread, (others, n))
    if coincident and others:
        points[0] = x  # two robots at one point: the direction is the first axis
    kinds = rng.choice(KINDS, others).astype(np.int8)
    centers = x + rng.uniform(-5, 5, (obstacles, n))
    return x, points, kinds, rng.uniform(-3, 3, n), rng.uniform(-0.2, 0.2, n), centers


def _same(one, batch):
    assert one.count == batch.count == 1
    for name in ('owner', 'kind', 'index'):
        np.testing.assert_array_equal(getattr(one, name), getattr(batch, name), err_msg=name)
    for name in ('matrix', 'upper', 'barrier', 'radius', 'measured_upper'):
        a, b = getattr(one, name), getattr(batch, name)
        assert (a is None) == (b is None), name
        if a is not None:
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12, err_msg=name)  # NaN where NaN


@pytest.mark.parametrize('params', [PAPER_2D, PAPER_3D], ids=['2D', '3D'])
@pytest.mark.parametrize('formulation', ['faithful', 'standoff'])
@pytest.mark.parametrize('others,spread', [(0, 6.0), (3, 6.0), (SCREEN_WITH_NUMPY_FROM + 5, 6.0),
                                           (SCREEN_WITH_NUMPY_FROM + 5, 2.5)],
                         ids=['alone', 'few', 'many screened', 'many within R'])
def test_the_one_robot_rows_are_the_batched_builders_rows(params, formulation, others, spread):
    rng = np.random.default_rng(others + 7 * params.dimension + int(spread))
    params = params.replace(formulation=formulation)
    most_within_r = 0
    for draw in range(60):
        x, points, kinds, target, v_hat, centers = _draw(rng, params, others, draw % 3, draw % 7 == 0, spread)
        obstacles = [Obstacle(tuple(c), float(rng.uniform(0.2, 1.0))) for c in centers]
        standoff = (float(rng.uniform(1, 4)), float(rng.uniform(0.3, 0.9))) if params.standoff else None
        body = None if draw % 2 else BodyOffsets(np.array([0.1]), rng.uniform(0, 0.3, others))
        velocities = None if draw % 4 < 2 else rng.uniform(-0.3, 0.3, (others, params.dimension))
        arena = None if draw % 5 else Arena(((-20, -20), (20, -20), (20, 20), (-20, 20)), 0.2)
        surroundings = Surroundings.one(params.dimension, obstacles, arena)
        one = one_robot_rows(params, x, points, kinds, target, v_hat, surroundings, standoff, body, velocities)
        batch = build_rows(params, x[None], points, kinds[None], target, v_hat[None], surroundings, standoff, body,
                           velocities)
        _same(one, batch)
        most_within_r = max(most_within_r, int(np.isin(one.kind, (RowKind.NEIGHBOUR, RowKind.STATIC)).sum()))
    if spread < 3.0:  # many within R after the screen
        assert most_within_r >= SCREEN_WITH_NUMPY_FROM


def test_only_robots_within_the_sensing_radius_get_rows_in_both_screens():
    params = PAPER_2D
    for count in (2, SCREEN_WITH_NUMPY_FROM + 1):
        far = np.array([[params.sensing_radius + 0.01 + k, 0.0] for k in range(count)])
        far[0] = [params.sensing_radius - 0.01, 0.0]
        rows = one_robot_rows(params, np.zeros(2), far, np.full(count, NeighbourKind.MOVING, dtype=np.int8),
                              np.array([0.0, 5.0]), np.zeros(2), Surroundings.one(2), None)
        assert rows.index.tolist() == [-1, 0]
        assert math.isclose(rows.barrier[1], params.sensing_radius - 0.01 - params.collision_radius)


@pytest.mark.parametrize('dimension', [2, 3])
def test_the_grid_finds_the_pairs_every_pair_test_finds_with_the_same_offsets(dimension):
    """A large fleet's pairs within R through a grid of cells: the same pairs,
    in the same order, with bit for bit the same offsets, as looking at every
    pair; also for pairs exactly R apart and robots far from the rest."""
    from lttconvoy_ros.core.qp import rows as rows_module

    rng = np.random.default_rng(dimension)
    radius = 4.0
    count = rows_module.GRID_FROM + 50
    others = rng.uniform(-12, 12, (count, dimension)) if dimension == 2 else rng.uniform(-8, 8, (count, dimension))
    others[1] = others[0] + np.eye(dimension)[0] * radius          # exactly R apart
    others[2] = others[0] - np.eye(dimension)[-1] * radius
    others[3] += 1e4                                               # far from everyone
    positions = others[:count - 10] + rng.normal(0, 1e-3, (count - 10, dimension))
    kinds = rng.choice([NeighbourKind.ABSENT, NeighbourKind.MOVING, NeighbourKind.STANDING],
                       (len(positions), count), p=[0.1, 0.6, 0.3]).astype(np.int8)
    positions[0], kinds[0, 1:3] = others[0], NeighbourKind.MOVING  # robot 0 sees 1 and 2, R away
    grid = rows_module._grid_pairs(radius, positions, others, kinds)
    every = rows_module._pairs_within(radius, positions, others[None].repeat(len(positions), axis=0), kinds)
    assert len(every[0]) > 5 * count  # many pairs, so the comparison means something
    for found, expected in zip(grid, every, strict=True):
        np.testing.assert_array_equal(found, expected)
