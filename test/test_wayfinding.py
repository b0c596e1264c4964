"""Which way round a wall of standing things leads to the standoff circle (ROS-free)."""

import numpy as np
import pytest

from lttconvoy_ros.core.qp.wayfinding import way_field

RADIUS_M = 1.8   # a wreck's barrier radius for the robot's point (r + 2 l)
EAST, WEST, NORTH, SOUTH = (np.array(v, float) for v in ([1, 0], [-1, 0], [0, 1], [0, -1]))


def _pocket() -> np.ndarray:
    """Seven wrecks in a U open to the east (x > 0), each pair too close to pass between."""
    west = [[-3.0, y] for y in (-3.0, 0.0, 3.0)]
    sides = [[0.0, -3.0], [3.0, -3.0], [0.0, 3.0], [3.0, 3.0]]
    return np.array(west + sides)


def test_from_inside_a_pocket_the_way_leads_out_of_its_open_side():
    # The target lies beyond the closed (west) end: heading for it leads into
    # the dead end; the way out is east first.
    position = np.array([-0.5, 0.0])
    field = way_field(position, _pocket(), np.full(7, RADIUS_M), np.array([-20.0, 0.0]), 2.0)
    assert field.ahead(position, EAST) < field.ahead(position, WEST) < np.inf


def test_with_nothing_in_the_way_the_way_towards_the_circle_is_shorter():
    position, target = np.array([5.0, 2.0]), np.array([-10.0, 2.0])
    field = way_field(position, np.array([[30.0, 30.0]]), np.array([RADIUS_M]), target, 2.0)
    assert field.ahead(position, WEST) < field.ahead(position, NORTH) < field.ahead(position, EAST)
    # 13 m from the circle, to a few per cent (the grid's diagonal steps).
    assert field.ahead(position, WEST) == pytest.approx(13.0 - 2.0 * field.cell, rel=0.08)


@pytest.mark.parametrize('spare_m,through', [(0.02, True), (-0.02, False)])
def test_a_gap_is_passed_exactly_when_it_is_wide_enough(spare_m, through):
    # Two wrecks across the way to the target, 2 R + spare apart: the way
    # leads through the gap if it is passable (the grid cannot tell 2 cm),
    # else round them (far longer).
    half = RADIUS_M + spare_m / 2
    centres = np.array([[0.0, -half], [0.0, half]])
    position = np.array([3.0, 0.0])
    field = way_field(position, centres, np.full(2, RADIUS_M), np.array([-20.0, 0.0]), 2.0)
    straight = field.ahead(position, WEST)
    assert (straight < 22.0) == through, straight


def test_walled_in_there_is_no_way():
    angles = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    ring = 4.0 * np.stack([np.cos(angles), np.sin(angles)], axis=1)   # neighbours 3.06 m apart < 2 R
    field = way_field(np.zeros(2), ring, np.full(8, RADIUS_M), np.array([20.0, 0.0]), 2.0)
    assert all(field.ahead(np.zeros(2), way) == np.inf for way in (EAST, WEST, NORTH, SOUTH))


def test_things_seen_before_are_kept_and_a_field_goes_stale():
    position, target = np.array([0.0, 0.0]), np.array([-20.0, 0.0])
    field = way_field(position, _pocket(), np.full(7, RADIUS_M), target, 2.0)
    # Two of the wrecks out of view now, one seen again a centimetre off: all seven are kept.
    centres, radii = field.with_seen(_pocket()[:5] + 0.01, np.full(5, RADIUS_M))
    assert len(centres) == 7 and not field.stale(position, len(centres), target)
    assert field.stale(position, 8, target)                      # a new thing seen
    assert field.stale(position, 7, target + [2 * field.cell, 0.0])   # the target moved
    assert field.stale(np.array([500.0, 0.0]), 7, target)        # off the grid
