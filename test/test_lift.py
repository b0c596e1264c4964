"""Flat 3D fleets: the standoff formulation lifts them out of their plane."""

from __future__ import annotations

import numpy as np
import pytest

from lttconvoy_ros.core.qp.lift import lift
from lttconvoy_ros.core.qp.liveness import DEFAULT
from lttconvoy_ros.core.scenarios import scenario_from_dict
from lttconvoy_ros.core.simulator import simulate

FLAT_M = DEFAULT.lift.flat_m


def ring(count: int, radius: float, normal: np.ndarray, centre: np.ndarray, stretch: float = 1.0) -> np.ndarray:
    """count points on a circle around centre, in the plane with this normal
    (``stretch``: an ellipse, its first axis that many times longer)."""
    normal = normal / np.linalg.norm(normal)
    first = np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0])
    first /= np.linalg.norm(first)
    second = np.cross(normal, first)
    angles = 2 * np.pi * np.arange(count) / count + 0.2
    return centre + radius * (stretch * np.cos(angles)[:, None] * first + np.sin(angles)[:, None] * second)


def test_a_flat_fleet_is_pushed_to_both_sides_of_its_plane_and_a_thick_one_is_not():
    target = np.array([1.0, 2.0, 3.0])
    normal = np.array([0.3, -0.2, 1.0])
    # An ellipse: a circle's main axis is any direction in its plane, and which
    # robots count as on which half would be up to the SVD's rounding.
    points = ring(6, 3.0, normal, target, stretch=1.3)
    everyone = np.ones((6, 6), dtype=bool) & ~np.eye(6, dtype=bool)
    push = lift(points, points, everyone, target, speed=1.0)
    unit = normal / np.linalg.norm(normal)
    along = push @ unit
    assert np.allclose(np.linalg.norm(push, axis=1), np.abs(along))      # along the normal only
    assert (along > 0.5).sum() == 3 and (along < -0.5).sum() == 3        # half up, half down
    thick = points + np.outer(np.array([1, -1, 1, -1, 1, -1]), unit) * 2 * FLAT_M * 3
    assert np.all(lift(thick, thick, everyone, target, speed=1.0) == 0.0)


@pytest.mark.parametrize('normal', [(0.0, 0.0, 1.0), (1.0, 1.0, 1.0), (0.0, 1.0, 0.2)])
def test_a_fleet_that_starts_in_one_plane_through_the_target_convoys_it(normal):
    """Six robots on a ring around the target, in one plane (ground robots
    lifting off, a tilted formation): the hull opens, Objective 1 and 3 hold."""
    target = np.array([0.0, 10.0, 0.0])
    starts = ring(6, 4.0, np.array(normal, dtype=float), target)
    scenario = scenario_from_dict({
        'name': 'flat', 'duration_s': 20.0,
        'params': {'dimension': 3, 'collision_radius': 1.5, 'sensing_radius': 4.0, 'input_limit': 6.0,
                   'control_rate_hz': 50.0, 'formulation': 'standoff'},
        'robots': [{'name': f'robot{k + 1}', 'position': p.tolist()} for k, p in enumerate(starts)],
        'target': {'motion': 'line', 'start': target.tolist(), 'velocity': [1.0, 0.0, 0.0]}})
    evaluation = simulate(scenario).evaluate()
    objectives = evaluation.objectives
    assert objectives['objective_1_convex_hull_convoying'].passed, objectives['objective_1_convex_hull_convoying']
    assert evaluation.final_hull_margin > 0.5
    assert objectives['objective_3_collision_overlap_avoidance'].passed
