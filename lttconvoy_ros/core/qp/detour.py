"""The detour term of the standoff formulation's nominal velocity.

A robot whose way to its place on the standoff sphere runs into something
that stands (a broken robot, an obstacle) is held by that barrier: the QP
slides it along the barrier only as far as the nominal velocity asks to
move sideways, and behind a wreck, straight in line with the target, or in
the notch between two wrecks it asks for nothing sideways and stays there
for good. The detour makes it follow the boundary instead (a bug
algorithm's wall following): when the way to its place on the sphere (g,
a unit vector that fades to 0 within rho / 2 of the sphere) runs into a
standing thing within ``reach`` (g . e < 0, e the unit vector from the
thing to the robot; in 3D only head-on, -g . e > ``HEAD_ON_3D`` |g|: else
the QP's own answer slides the robot round a ball), its nominal velocity
becomes

    (1 - w) u_nom + w (v_hat + max(detour_gain zeta, |u_nom - v_hat|) t_k),
    w = |g| (1 - h_k / reach),

with k the nearest standing thing whose tangent t_k runs into nothing
else the robot touches, nor into a thing that stands too close to k for
the robot to pass between them (at such a concave corner the boundary
turns onto the next one), h_k its barrier's distance. t_k is, in
2D, always the anticlockwise tangent around k, so that a robot goes round
a cluster of wrecks one way instead of stopping in a notch between two of
them; in 3D the direction of g across e_k (a fixed perpendicular when g
points straight at k). The centring pull that drags a stuck robot into the
wreck (its fleet's centroid is off because it is stuck) is what sets its
speed along the boundary. It only changes the nominal velocity: every
barrier still holds.
"""

from __future__ import annotations

import numpy as np

from ..vocabulary import RowKind
from .rows import RowBatch

_STANDING = (int(RowKind.STATIC), int(RowKind.OBSTACLE))
# Things nearer than this fraction of the reach count as touched: a tangent
# that runs into one of them is blocked.
CONTACT_RATIO = 0.25
# In 3D the detour starts only when the way meets the thing this head-on
# (cosine): a robot beside a ball slides round it on the QP's own answer.
HEAD_ON_3D = 0.95


def detoured_nominal(rows: RowBatch, positions: np.ndarray, target: np.ndarray, nominal: np.ndarray,
                     velocity_estimates: np.ndarray, rho: float | np.ndarray, reach_m: float,
                     speed_mps: float) -> np.ndarray:
    """(B, n) m/s the nominal velocities with the detour (module docstring;
    ``speed_mps`` = detour_gain zeta)."""
    count, n = positions.shape
    # (two comparisons: np.isin costs ten times as much on a few rows)
    standing = np.flatnonzero(((rows.kind == _STANDING[0]) | (rows.kind == _STANDING[1])) & (rows.barrier < reach_m))
    if not len(standing):
        return nominal
    owner = rows.owner[standing]
    offset = positions - target
    distance = np.linalg.norm(offset, axis=1)
    # The way to the sphere: inward from outside, outward from inside; it fades
    # as the robot reaches its place.
    way = -np.sign(distance - rho)[:, None] * offset / np.maximum(distance, 1e-9)[:, None]
    way *= np.minimum(1.0, np.abs(distance - rho) / np.maximum(np.divide(rho, 2), 1e-9))[:, None]
    away = -rows.matrix[standing, :n]                  # unit, from the thing to the robot
    g = way[owner]
    into = -np.einsum('ij,ij->i', g, away)
    strength = np.linalg.norm(way, axis=1)
    # Blocked: the way runs into a thing (a robot at its place has no way).
    # In 3D only head-on: else the QP already slides the robot round it.
    blocked = np.zeros(count, dtype=bool)
    blocked[owner[into > (HEAD_ON_3D if n == 3 else 0.0) * strength[owner]]] = True
    fade = 1.0 - np.clip(rows.barrier[standing] / reach_m, 0.0, 1.0)
    engaged = blocked[owner] & (fade > 0)
    if not engaged.any():
        return nominal
    tangent = _tangents(away, g, into, n)
    touching = rows.barrier[standing] < CONTACT_RATIO * reach_m
    radius = rows.radius[standing] if rows.radius is not None else np.full(len(standing), reach_m)
    centres = positions[owner] + (rows.barrier[standing] + radius)[:, None] * rows.matrix[standing, :n]
    out = nominal.copy()
    for robot in np.unique(owner[engaged]).tolist():
        mine = np.flatnonzero(owner == robot)
        # Two things closer than the robot can pass between are one wall:
        # its boundary goes on along the next one (a concave corner).
        gaps = np.linalg.norm(centres[mine, None] - centres[None, mine], axis=-1)
        closed = (gaps < radius[mine, None] + radius[None, mine]) & (fade[mine] > 0)[None, :]
        k = _free_tangent(mine[np.argsort(-fade[mine], kind='stable')], mine, touching[mine], closed, tangent, away)
        relative = nominal[robot] - velocity_estimates[robot]
        speed = max(speed_mps, float(np.linalg.norm(relative)))
        follow = velocity_estimates[robot] + speed * tangent[k]
        # How near the wall is (the nearest thing of it), not the thing whose
        # tangent is followed: at a concave corner that one may be farther
        # off, and its fade would let go of a robot still at the wall.
        weight = float(np.max(fade[mine])) * strength[robot]
        out[robot] = (1.0 - weight) * nominal[robot] + weight * follow
    return out


def _tangents(away: np.ndarray, way: np.ndarray, into: np.ndarray, n: int) -> np.ndarray:
    """(rows, n) unit tangents: 2D anticlockwise around each thing; 3D the
    way's direction across it (a fixed perpendicular when the way points
    straight at it)."""
    if n == 2:
        return np.stack([-away[:, 1], away[:, 0]], axis=1)
    tangent = way + into[:, None] * away
    norm = np.linalg.norm(tangent, axis=1)
    straight = norm < 0.2 * np.linalg.norm(way, axis=1) + 1e-12
    if np.any(straight):
        axis = np.where(np.abs(away[straight, 2:3]) > 0.9, [[1.0, 0.0, 0.0]], [[0.0, 0.0, 1.0]])
        tangent[straight] = np.cross(away[straight], axis)
        norm[straight] = np.linalg.norm(tangent[straight], axis=1)
    return tangent / np.maximum(norm, 1e-12)[:, None]


def _free_tangent(candidates: np.ndarray, mine: np.ndarray, touching: np.ndarray, closed: np.ndarray,
                  tangent: np.ndarray, away: np.ndarray) -> int:
    """The nearest thing whose tangent runs into nothing else the robot
    touches or that closes the gap to it (``mine``: the robot's rows,
    ``touching`` (M,), ``closed`` (M, M) bool over them): at a concave
    corner between two things wall following turns onto the next one; the
    nearest one if every tangent is blocked."""
    for k in candidates:
        at = int(np.flatnonzero(mine == k)[0])
        walls = mine[(touching | closed[at]) & (mine != k)]
        if not len(walls) or np.all(away[walls] @ tangent[k] >= -1e-6):
            return int(k)
    return int(candidates[0])
