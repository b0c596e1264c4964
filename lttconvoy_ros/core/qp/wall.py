"""The standing things near each robot of a batch, as boundary following
(:mod:`.detour`) and the way round (:mod:`.way_round`) read them: for each
row of a standing robot or an obstacle within reach, the robot it belongs
to, the unit vector from the thing to the robot, the barrier, how near it
is (fading to 0 at the reach), the thing's centre and radius, and each
robot's way to its place on the standoff sphere."""

from __future__ import annotations

import numpy as np

from .liveness import DEFAULT, BoundaryFollowing
from .rows import RowBatch


class Wall:
    """The standing things near each robot of a batch, one entry per row of
    ``standing`` (indices into the batch's rows)."""

    def __init__(self, rows: RowBatch, standing: np.ndarray, positions: np.ndarray, target: np.ndarray,
                 rho: float | np.ndarray, reach_m: float, n: int,
                 settings: BoundaryFollowing = DEFAULT.boundary_following) -> None:
        self.settings = settings
        self.rows, self.standing = rows, standing
        self.owner = rows.owner[standing]
        self.offset = positions - target
        distance = np.linalg.norm(self.offset, axis=1)
        # The way to the sphere: inward from outside, outward from inside; it
        # fades as the robot reaches its place.
        way = -np.sign(distance - rho)[:, None] * self.offset / np.maximum(distance, 1e-9)[:, None]
        way *= np.minimum(1.0, np.abs(distance - rho) / np.maximum(np.divide(rho, 2), 1e-9))[:, None]
        self.way = way
        self.away = -rows.matrix[standing, :n]                  # unit, from the thing to the robot
        self.into = -np.einsum('ij,ij->i', way[self.owner], self.away)
        self.barrier = rows.barrier[standing]
        self.fade = 1.0 - np.clip(self.barrier / reach_m, 0.0, 1.0)
        self.touching = self.barrier < settings.contact_ratio * reach_m
        self.reach_m = reach_m
        self.radius = self.radius_of(standing)
        self.centres = positions[self.owner] + (self.barrier + self.radius)[:, None] * rows.matrix[standing, :n]
        self.positions = positions
        self.half_rho = np.broadcast_to(np.divide(rho, 2), (len(positions),))

    def radius_of(self, entries: np.ndarray) -> np.ndarray:
        """(E,) m, the barrier radius of rows ``entries`` (indices into the batch's rows)."""
        return self.rows.radius[entries] if self.rows.radius is not None else np.full(len(entries), self.reach_m)
