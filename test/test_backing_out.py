"""A car held still by its safety filter backs out of it (core/qp/backing_out)."""

import math

import numpy as np
import pytest

from lttconvoy_ros.core.geometry import Arena, Obstacle
from lttconvoy_ros.core.nid import unicycle_command
from lttconvoy_ros.core.params import PAPER_2D
from lttconvoy_ros.core.qp import ConvoyController
from lttconvoy_ros.core.qp.backing_out import Stalls, backing_out_references, watch
from lttconvoy_ros.core.qp.liveness import DEFAULT, BackingOut, LivenessSettings
from lttconvoy_ros.core.vehicles import HUNTER_1

STANDOFF = PAPER_2D.replace(formulation='standoff', sensing_radius=4.4)
R_MIN = HUNTER_1.min_turning_radius
L = STANDOFF.lookahead
PERIOD_S = STANDOFF.control_period_s
STALL_STEPS = round(DEFAULT.way_round.stall_s / PERIOD_S)
BACK_STEPS = round(DEFAULT.backing_out.back_out_s / PERIOD_S)


def _watch(stalls, point, law, heading=0.0, direction=1.0, can_reverse=True, settings=DEFAULT.backing_out,
           command=(0.0, 0.0)):
    directions = np.array([direction])
    watch(stalls, np.array([point]), np.array([law]), np.array([command]), np.array([heading]), directions,
          np.array([can_reverse]), PERIOD_S, DEFAULT.way_round, settings)
    return directions


@pytest.mark.parametrize('side', [1.0, -1.0])
def test_a_car_held_still_while_its_law_asks_to_move_backs_out_turning_the_laws_way(side):
    stalls = Stalls.fresh(1)
    law = [0.1, side * 0.01]  # forward, turning anticlockwise (+1) or clockwise (-1)
    for _ in range(STALL_STEPS):
        _watch(stalls, [0.0, 0.001], law)
        assert stalls.left[0] == 0
    _watch(stalls, [0.001, 0.0], law)
    assert stalls.left[0] == BACK_STEPS and stalls.turn[0] == side and stalls.resume[0] == 1.0
    # The command backs out: backwards, on full lock, the heading turning the law's way.
    heading = 0.3
    velocity, direction = backing_out_references(stalls, np.array([heading]), np.array([L / R_MIN]), L, 0.2, 0.5)
    v, omega = unicycle_command(velocity[0], heading, L)
    assert direction[0] == -1.0 and v == pytest.approx(-0.1) and omega == pytest.approx(side * 0.1 / R_MIN)
    # After back_out_s it drives in the direction it stalled in again.
    for _ in range(BACK_STEPS - 1):
        assert _watch(stalls, [0.0, 0.0], law, direction=-1.0)[0] == -1.0
    assert _watch(stalls, [0.0, 0.0], law, direction=-1.0)[0] == 1.0 and stalls.left[0] == 0


@pytest.mark.parametrize('case', ['parked', 'moving', 'dithering', 'cannot reverse', 'switched off'])
def test_a_car_does_not_back_out_unless_held_still_against_its_law(case):
    """Parked (its law asks nothing), moving, dithering about a place it
    cannot park on exactly (to and fro as its law says), or not allowed to."""
    stalls = Stalls.fresh(1)
    settings = BackingOut(back_out_s=0.0) if case == 'switched off' else DEFAULT.backing_out
    for step in range(3 * STALL_STEPS):
        point = [0.05 * step * PERIOD_S, 0.0] if case == 'moving' else [0.0, 0.0]
        law = [0.0, 0.0] if case == 'parked' else [0.05 * (-1) ** step if case == 'dithering' else 0.05, 0.0]
        command = law if case in ('moving', 'dithering') else [0.0, 0.0]
        _watch(stalls, point, law, can_reverse=case != 'cannot reverse', settings=settings, command=command)
        assert stalls.left[0] == 0


def _drive(controller, heading, position, target, seconds, post=None, arena=None):
    """The car on the controller's commands (exact NID kinematics at the
    control period) at a standing target: its controlled points, the least
    clearance of its body (m) from the post's surface or inside the arena's
    margin, and whether it ever backed out (as the node's diagnostics say)."""
    clearance, backed_out = math.inf, False
    points = []
    for _ in range(round(seconds / PERIOD_S)):
        result = controller.step(position, np.zeros((0, 2)), target, np.zeros(2), heading=heading, centroid=target)
        v, omega = unicycle_command(result.u, heading, L)
        assert abs(omega) <= abs(v) / R_MIN + 1e-7  # executable
        base = position - L * np.array([math.cos(heading), math.sin(heading)])
        if post is not None:
            clearance = min(clearance, float(np.linalg.norm(base - post.center)) - post.radius)
        if arena is not None:
            clearance = min(clearance, float(arena.clearance(base)))
        base = base + PERIOD_S * v * np.array([math.cos(heading), math.sin(heading)])
        heading += PERIOD_S * omega
        position = base + L * np.array([math.cos(heading), math.sin(heading)])
        points.append(position)
        backed_out = backed_out or controller.backing_out
    return np.array(points), clearance, backed_out


NO_BACKING_OUT = LivenessSettings(backing_out=BackingOut(back_out_s=0.0))
RHO = ConvoyController(STANDOFF, fleet_size=3, own_offset=L).standoff_radius


def test_a_car_nose_on_to_a_wall_with_its_place_beside_it_backs_out_and_gets_there():
    """Its place 90 degrees to its left, the wall 0.5 m ahead (beyond the
    margin and the look-ahead), less than the turning radius: turning while
    it drives on, it reaches the wall first, and the filter alone holds it
    there for good. Backing out on full lock turns it; it gets to its place,
    its body inside the walls throughout."""
    wall_x = 0.3 + L + 0.5
    arena = Arena(((-8.0, -8.0), (wall_x + 0.3, -8.0), (wall_x + 0.3, 8.0), (-8.0, 8.0)), 0.3)
    target = np.array([0.0, 3.0])
    runs = {}
    for name, liveness in (('alone', NO_BACKING_OUT), ('backing', DEFAULT)):
        controller = ConvoyController(STANDOFF, fleet_size=3, own_offset=L, min_turning_radius=R_MIN,
                                      liveness=liveness, arena=arena)
        runs[name] = _drive(controller, 0.0, np.array([0.0, 0.0]), target, 120.0, arena=arena)
    held, _, backed_out = runs['alone']
    assert not backed_out
    assert np.ptp(held[-round(60 / PERIOD_S):], axis=0).max() < 0.01  # stands for the last minute
    assert np.linalg.norm(held[-1] - target) > RHO + 1.0                # far from its place
    points, clearance, backed_out = runs['backing']
    assert abs(np.linalg.norm(points[-1] - target) - RHO) < 0.05
    assert clearance >= -1e-6 and backed_out


def test_a_car_goes_round_a_post_between_it_and_its_place():
    """The post straight ahead, the target beyond it: the boundary
    following's velocity (.detour) is what a car's tracking law follows
    while it goes round; without it the filter holds the car at the post."""
    post = Obstacle((1.6, 0.0), 0.4)
    target = np.array([5.0, 0.0])
    runs = {}
    for name, params in (('no detour', STANDOFF.replace(detour_gain=0.0)), ('detour', STANDOFF)):
        controller = ConvoyController(params, obstacles=[post], fleet_size=3, own_offset=L,
                                      min_turning_radius=R_MIN, liveness=NO_BACKING_OUT)
        runs[name] = _drive(controller, 0.0, np.array([0.0, 0.0]), target, 240.0, post=post)
    held, _, _ = runs['no detour']
    assert np.ptp(held[-round(60 / PERIOD_S):], axis=0).max() < 0.01 and held[-1, 0] < post.center[0]
    points, clearance, _ = runs['detour']
    assert abs(np.linalg.norm(points[-1] - target) - RHO) < 0.3 * RHO
    assert clearance >= -1e-6
