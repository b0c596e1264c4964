"""Which way round a wall of standing things leads to the standoff circle (ROS-free)."""

import numpy as np
import pytest

from lttconvoy_ros.core.qp.wayfinding import descent_direction

RADIUS_M = 1.8   # a wreck's barrier radius for the robot's point (r + 2 l)


def _pocket() -> np.ndarray:
    """Seven wrecks in a U open to the east (x > 0), each pair too close to pass between."""
    west = [[-3.0, y] for y in (-3.0, 0.0, 3.0)]
    sides = [[0.0, -3.0], [3.0, -3.0], [0.0, 3.0], [3.0, 3.0]]
    return np.array(west + sides)


def test_from_inside_a_pocket_the_way_leads_out_of_its_open_side():
    # The target lies beyond the closed (west) end: heading for it leads into
    # the dead end; the way out is east first.
    way = descent_direction(np.array([-0.5, 0.0]), _pocket(), np.full(7, RADIUS_M), np.array([-20.0, 0.0]), 2.0)
    assert way is not None and way[0] > 0.7


def test_with_nothing_in_the_way_it_heads_for_the_circle():
    position, target = np.array([5.0, 2.0]), np.array([-10.0, 6.0])
    way = descent_direction(position, np.array([[30.0, 30.0]]), np.array([RADIUS_M]), target, 2.0)
    straight = (target - position) / np.linalg.norm(target - position)
    assert way is not None and float(way @ straight) > 0.95


@pytest.mark.parametrize('spare_m,through', [(0.02, True), (-0.02, False)])
def test_a_gap_is_passed_exactly_when_it_is_wide_enough(spare_m, through):
    # Two wrecks across the way to the target, 2 R + spare apart: the way
    # leads through the gap if it is passable (the grid cannot tell 2 cm), else round.
    half = RADIUS_M + spare_m / 2
    centres = np.array([[0.0, -half], [0.0, half]])
    way = descent_direction(np.array([3.0, 0.0]), centres, np.full(2, RADIUS_M), np.array([-20.0, 0.0]), 2.0)
    assert way is not None
    assert (way[0] < -0.9) == through, way


def test_walled_in_there_is_no_way():
    angles = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    ring = 4.0 * np.stack([np.cos(angles), np.sin(angles)], axis=1)   # neighbours 3.06 m apart < 2 R
    assert descent_direction(np.zeros(2), ring, np.full(8, RADIUS_M), np.array([20.0, 0.0]), 2.0) is None
