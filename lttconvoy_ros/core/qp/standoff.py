"""The standoff formulation's radii: the circle or sphere the robots keep
round the target (rho), and the keep-out inside it (rho_min)."""

from __future__ import annotations

import numpy as np

from ..geometry import Arena
from ..params import ConvoyParams

# Derived standoff radius: neighbours on the circle 1.2 r apart (room to spread).
STANDOFF_SPACING = 1.2

# 3D: the largest angle (degrees) by which N points on a sphere can all be
# apart (the Tammes problem's known optima, N = 4..12). Beyond 12 the ring's
# radius is used.
TAMMES_ANGLE_DEG = {4: 109.4712, 5: 90.0, 6: 90.0, 7: 77.8695, 8: 74.8585, 9: 70.5288,
                    10: 66.1468, 11: 63.4349, 12: 63.4349}
_TAMMES_TABLE = np.array([TAMMES_ANGLE_DEG.get(count, 0.0) for count in range(13)])
# 3D: the sphere's radius at most this fraction of R (every chord of it, so
# every hull edge, then shorter than R: hull neighbours sense each other),
# unless the fleet needs more room ...
SPHERE_OF_SENSING = 0.46
# ... which is the Tammes optimum's radius for the spacing, times this (robots
# do not settle at the optimum).
SPHERE_ROOM = 1.1


def _standoff_radius(params: ConvoyParams, count: np.ndarray, spacing: float) -> np.ndarray:
    """The derived rho (m) for ``count`` (>= 3) robots each, controlled points
    ``spacing`` m (r + 2 offsets) apart.

    2D: N robots evenly spread on the circle, STANDOFF_SPACING spacing apart.
    3D: the same circle's radius, but no larger than needed on a sphere: at
    most SPHERE_OF_SENSING R when N points fit there (SPHERE_ROOM times the
    Tammes radius), so that the hull neighbours of Objective 2 stay within
    sensing range; a ring's radius for N robots leaves hull edges longer
    than R from N = 7 on.
    """
    ring = STANDOFF_SPACING * spacing / (2 * np.sin(np.pi / count))
    if params.dimension != 3:
        return ring
    angle = np.radians(np.where(count <= 12, _TAMMES_TABLE[np.clip(count, 0, 12).astype(int)], 0.0))
    with np.errstate(divide='ignore'):
        needed = np.where(angle > 0, SPHERE_ROOM * STANDOFF_SPACING * spacing / (2 * np.sin(angle / 2)), np.inf)
    return np.minimum(ring, np.maximum(SPHERE_OF_SENSING * params.sensing_radius, needed))


def standoff_radii(params: ConvoyParams, fleet_size: int, body_offset: float = 0.0) -> tuple[float, float]:
    """(rho, rho_min) of the standoff formulation, metres.

    Derived when the parameters leave them at 0 (:func:`_standoff_radius`;
    in 2D rho = STANDOFF_SPACING (r + 2 offset) / (2 sin(pi / N)), N >= 3),
    and rho_min = rho / 2, between the target and a robot's body.
    """
    rho, rho_min = working_radii(params, np.array([fleet_size]), body_offset)
    return float(rho[0]), float(rho_min[0])


def working_radii(params: ConvoyParams, working_counts: np.ndarray,
                  body_offset: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(rho, rho_min) (B,) m, :func:`standoff_radii` for the number of robots
    each robot counts as working (itself and the cooperating neighbours it
    hears): after breakdowns the survivors close up on a smaller sphere, on
    which their hull neighbours stay within sensing range of each other."""
    count = np.maximum(3, np.asarray(working_counts, dtype=float))
    spacing = params.collision_radius + 2.0 * body_offset
    rho = (np.full(count.shape, params.standoff_radius) if params.standoff_radius
           else _standoff_radius(params, count, spacing))
    rho_min = np.full(count.shape, params.keepout_radius) if params.keepout_radius else rho / 2
    return rho, rho_min


def ring_room(rho: float, body_offset: float) -> float:
    """How far (m, beyond the arena margin) the walls must be from the target
    for the standoff ring to fit around it: rho, plus how far a body sits
    from its controlled point on the ring."""
    return float(rho) + float(body_offset)


def room_problem(arena: Arena, rho: float, body_offset: float) -> str | None:
    """Why the walls leave the standoff ring no place at all (a sentence
    with the room it needs and the most they give), or None."""
    needed, most = ring_room(rho, body_offset), arena.largest_clearance()
    if most >= needed:
        return None
    return (f'the walls leave at most {most:.2f} m around any point (beyond arena_margin {arena.margin:g} m), '
            f'the standoff ring needs {needed:.2f} m around the target (rho {rho:.2f} m + {body_offset:g} m from a '
            'controlled point to its body): no target path inside them gives the formation room; enlarge the '
            'arena, or lower collision_radius or standoff_radius')



def wall_room(arena: Arena, points: np.ndarray, velocities: np.ndarray, ring_room_m: float,
              barrier_gain: float) -> tuple[np.ndarray, np.ndarray]:
    """(room, needed) (...,) m at the wall where the ring is shortest of
    room, for targets at ``points`` (..., >= 2) m moving at ``velocities``
    (..., >= 2) m/s: that wall's distance from the target beyond the margin,
    and the room the ring needs there, ``ring_room_m`` (:func:`ring_room`) plus v_n / gamma
    for a target moving towards the wall at v_n. A robot holding its place
    on the ring moves at the target's velocity, and the wall's row
    n . u <= gamma h allows that only while h >= v_n / gamma; nearer, the
    wall holds the robot back while the target comes on."""
    xy = np.asarray(points, dtype=float)[..., :2]
    towards = np.maximum(0.0, np.asarray(velocities, dtype=float)[..., :2] @ arena.normals.T)
    room = arena.offsets - xy @ arena.normals.T - arena.margin
    needed = ring_room_m + towards / barrier_gain
    worst = np.argmin(room - needed, axis=-1)[..., None]
    return np.take_along_axis(room, worst, -1)[..., 0], np.take_along_axis(needed, worst, -1)[..., 0]


def path_room_problem(arena: Arena, rho: float, body_offset: float, barrier_gain: float, times_s: np.ndarray,
                      positions: np.ndarray) -> str | None:
    """Where a known target path (``positions`` (T, >= 2) m at ``times_s``
    (T,) s) leaves the standoff ring less room than it needs
    (:func:`wall_room`, the target's velocity from the path): a sentence
    with the spans of time, the least room left against the room needed,
    or None. There the wall rows bend the ring, and the formation cannot
    hold a steady shape round the target."""
    positions = np.asarray(positions, dtype=float)
    velocities = np.gradient(positions, times_s, axis=0) if len(times_s) > 1 else np.zeros_like(positions)
    room, needed = wall_room(arena, positions, velocities, ring_room(rho, body_offset), barrier_gain)
    short = room < needed
    if not short.any():
        return None
    edges = np.flatnonzero(np.diff(np.concatenate([[0], short.astype(np.int8), [0]])))
    spans = [f'{times_s[start]:.1f}-{times_s[end - 1]:.1f} s' for start, end in zip(edges[::2], edges[1::2],
                                                                                    strict=True)]
    worst = int(np.argmin(room - needed))
    return (f"the target's path leaves the standoff ring too little room at {', '.join(spans)}: at worst "
            f'{room[worst]:.2f} m to a wall (beyond arena_margin {arena.margin:g} m) where the ring needs '
            f'{needed[worst]:.2f} m (rho {rho:.2f} m + {body_offset:g} m from a controlled point to its body, + the '
            "target's speed towards the wall / the barrier gain); there the walls bend the formation and it "
            'cannot hold a steady shape; move the path or the walls, or lower collision_radius or standoff_radius')
