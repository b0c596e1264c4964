"""Symmetry breaking for flat 3D fleets (standoff formulation; :mod:`.liveness`,
the settings :class:`.liveness.Lift`).

A 3D fleet whose robots all lie in one plane through the target (ground
robots lifting off, a formation that starts flat) stays in it: every term
of the nominal velocity (v_hat, the centring pull, the spreading push) lies
in that plane, so the hull never gets an interior and the target is never
strictly inside it. Each robot then adds an out-of-plane push, on the side
its own position picks: the plane's normal, signed by which side of the
target the robot lies along the plane's main axis. Robots on the two
halves leave to opposite sides, so the hull opens around the target. Every
robot computes the plane from what it knows (itself, the moving robots it
hears, the target); both axes are given a sign by a fixed rule, so robots
that see the same fleet agree. The push fades out as the fleet thickens.
"""

from __future__ import annotations

import numpy as np

from .liveness import DEFAULT, Lift


def _signed(axis: np.ndarray) -> np.ndarray:
    """``axis`` with its largest-magnitude component positive (a sign every robot agrees on)."""
    return axis if axis[np.argmax(np.abs(axis))] >= 0 else -axis


def lift(positions: np.ndarray, others: np.ndarray, moving: np.ndarray, target: np.ndarray,
         speed: float, settings: Lift = DEFAULT.lift) -> np.ndarray:
    """(B, 3) out-of-plane pushes (m/s, at most ``speed``) for robots at
    positions (B, 3) seeing others (K, 3) or (B, K, 3), those with ``moving``
    (B, K) counting, around ``target`` (3,) or (B, 3)."""
    push = np.zeros_like(positions)
    for b in range(len(positions)):
        seen = others if others.ndim == 2 else others[b]
        centre = target if target.ndim == 1 else target[b]
        points = np.vstack([positions[b], seen[moving[b]], centre])
        if len(points) < 4:
            continue
        centred = points - points.mean(axis=0)
        _, spread, axes = np.linalg.svd(centred, full_matrices=False)
        thickness = spread[-1] / np.sqrt(len(points))
        if thickness >= settings.flat_m:
            continue
        main, normal = _signed(axes[0]), _signed(axes[-1])
        side = 1.0 if float((positions[b] - centre) @ main) >= 0 else -1.0
        push[b] = side * speed * (1.0 - thickness / settings.flat_m) * normal
    return push
