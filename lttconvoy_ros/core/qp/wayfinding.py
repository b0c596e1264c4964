"""Which way round a wall of standing things leads to the standoff circle (2D):
a wavefront navigation function, NF1 (:mod:`.liveness`; the settings,
:class:`.liveness.Wavefront`).

The detour's wall following goes round each thing one way. A fixed way
(always anticlockwise) leads into a dead end where standing things too
close to pass between form a pocket: the robot follows the pocket's inside
to its far corner, and another robot on its way out meets it head-on there.
Here the way is read from the distance to the goal along free space,
computed on a grid over the things a robot knows of: each thing a disc of
its barrier's radius, each pair too close to pass between joined by a
segment (the grid alone cannot tell a gap a centimetre too narrow from one a
centimetre wide enough; the pair test is exact). The goal is the standoff
circle round the target. The robot goes round the way along which that
distance is shorter. The field is kept while the robot knows of the same things
and the target has moved less than a cell.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .liveness import DEFAULT, Wavefront


@dataclass
class WayField:
    """The free-path distance (m) to the standoff circle on a grid, for one
    robot and the standing things it knew of."""

    distance: np.ndarray
    """(rows, columns) m, inf where the circle cannot be reached."""
    origin: np.ndarray
    """(2,) m, the grid's lower left corner."""
    cell: float
    """m."""
    centres: np.ndarray
    """(M, 2) m, the standing things it was computed with ..."""
    radii: np.ndarray
    """(M,) m, ... and their radii."""
    target: np.ndarray
    """(2,) m, where the target was."""
    settings: Wavefront = DEFAULT.wavefront

    def with_seen(self, centres: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The things seen now and those this field was computed with that are
        not among them (what stands does not move: one at the edge of sensing
        range, out of view one step and in view the next, changed the way
        round at every step)."""
        if not len(self.centres):
            return centres, radii
        gaps = np.linalg.norm(self.centres[:, None] - centres[None], axis=-1) if len(centres) else None
        kept = np.ones(len(self.centres), dtype=bool) if gaps is None else gaps.min(axis=1) > self.settings.same_thing_m
        return np.vstack([centres, self.centres[kept]]), np.concatenate([radii, self.radii[kept]])

    def stale(self, position: np.ndarray, things: int, target: np.ndarray) -> bool:
        """True once the robot knows of another number of things (``things``,
        :meth:`with_seen`), the target has moved by a cell, or the robot's
        probes leave the grid."""
        rows, columns = self.distance.shape
        room = (self.settings.probe_cells + 1) * self.cell
        low, high = self.origin + room, self.origin + self.cell * np.array([columns, rows]) - room
        return (things != len(self.centres) or float(np.linalg.norm(target - self.target)) > self.cell
                or bool(np.any(position < low)) or bool(np.any(position >= high)))

    def downhill(self, position: np.ndarray) -> np.ndarray | None:
        """The unit direction from ``position`` to the centre of the lowest of
        the 8 cells round the robot's cell: the way along the free path, not
        round one thing's boundary; None where every one is walled in or off
        the grid."""
        row, column = self._cell(position)
        rows, columns = self.distance.shape
        low, high = max(row - 1, 0), min(row + 2, rows)
        left, right = max(column - 1, 0), min(column + 2, columns)
        around = self.distance[low:high, left:right].copy()
        if 0 <= row < rows and 0 <= column < columns:
            around[row - low, column - left] = np.inf  # not the robot's own cell
        if not around.size or not np.isfinite(around.min()):
            return None
        lowest_row, lowest_column = np.unravel_index(int(np.argmin(around)), around.shape)
        centre = self.origin + (np.array([left + lowest_column, low + lowest_row]) + 0.5) * self.cell
        offset = centre - position
        length = float(np.linalg.norm(offset))
        return offset / length if length > 1e-9 else None

    def ahead(self, position: np.ndarray, direction: np.ndarray) -> float:
        """The distance (m) to the circle from probe_cells cells along the
        unit ``direction`` from ``position`` (inf off the grid or walled in)."""
        row, column = self._cell(position + self.settings.probe_cells * self.cell * direction)
        rows, columns = self.distance.shape
        return float(self.distance[row, column]) if 0 <= row < rows and 0 <= column < columns else np.inf

    def _cell(self, point: np.ndarray) -> tuple[int, int]:
        """(row, column) of the grid cell holding ``point`` (m), which may be off the grid."""
        column, row = np.floor((point - self.origin) / self.cell).astype(int).tolist()
        return row, column


def way_field(position: np.ndarray, centres: np.ndarray, radii: np.ndarray, target: np.ndarray,
              rho: float, settings: Wavefront = DEFAULT.wavefront) -> WayField:
    """The :class:`WayField` round ``position`` (m), with the things
    (``centres`` (M, 2) m, ``radii`` (M,) m: where the robot's point may not
    go) in the way to the circle of radius ``rho`` (m) round ``target``."""
    cell, origin, shape = _grid(position, centres, radii, target, rho, settings)
    free = _free_cells(cell, origin, shape, centres, radii)
    ys, xs = np.mgrid[0:shape[0], 0:shape[1]]
    from_target = np.hypot(origin[0] + (xs + 0.5) * cell - target[0], origin[1] + (ys + 0.5) * cell - target[1])
    goal = free & (np.abs(from_target - rho) <= cell)
    if not goal.any():
        goal = free & (from_target <= rho + cell)
    return WayField(_wavefront(free, goal) * cell, origin, cell, np.array(centres, dtype=float).reshape(-1, 2),
                    np.array(radii, dtype=float), np.array(target, dtype=float), settings)


def _grid(position: np.ndarray, centres: np.ndarray, radii: np.ndarray, target: np.ndarray,
          rho: float, settings: Wavefront) -> tuple[float, np.ndarray, tuple[int, int]]:
    """(cell m, origin (2,) m, (rows, columns)): the area holding the robot,
    its things and the target's circle, with room round them."""
    room = float(np.max(radii, initial=0.0))
    low = np.minimum.reduce([position - room, target - rho - room,
                             np.min(centres - radii[:, None], axis=0, initial=np.inf)]) - room
    high = np.maximum.reduce([position + room, target + rho + room,
                              np.max(centres + radii[:, None], axis=0, initial=-np.inf)]) + room
    extent = high - low
    cell = max(settings.cell_of_radius * float(np.min(radii)),
               float(np.sqrt(extent[0] * extent[1] / settings.max_cells)))
    shape = (int(np.ceil(extent[1] / cell)), int(np.ceil(extent[0] / cell)))
    return cell, low, shape


def _free_cells(cell: float, origin: np.ndarray, shape: tuple[int, int], centres: np.ndarray,
                radii: np.ndarray) -> np.ndarray:
    """(rows, columns) bool: cells whose centre the robot's point may reach.
    Discs are shrunk by a cell so that a gap just wide enough stays open on
    the grid; the segments close every gap that is not."""
    ys, xs = np.mgrid[0:shape[0], 0:shape[1]]
    points = np.stack([origin[0] + (xs + 0.5) * cell, origin[1] + (ys + 0.5) * cell], axis=-1)
    free = np.ones(shape, dtype=bool)
    for centre, radius in zip(centres, radii, strict=True):
        free &= np.hypot(points[..., 0] - centre[0], points[..., 1] - centre[1]) > radius - cell
    for i in range(len(centres)):
        for j in range(i + 1, len(centres)):
            if np.linalg.norm(centres[i] - centres[j]) < radii[i] + radii[j]:
                free &= _segment_distance(points, centres[i], centres[j]) > cell
    return free


def _segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(...,) distance (m) of each point from the segment a-b."""
    ab = b - a
    along = np.clip(((points - a) @ ab) / max(float(ab @ ab), 1e-12), 0.0, 1.0)
    nearest = a + along[..., None] * ab
    return np.linalg.norm(points - nearest, axis=-1)


def _wavefront(free: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """(rows, columns) steps from the goal over free cells (8 neighbours,
    a diagonal step counting sqrt 2), inf where unreachable: a chamfer
    distance, relaxed until nothing changes."""
    distance = np.where(goal, 0.0, np.inf)
    blocked = ~free
    steps = [((dy, dx), np.hypot(dy, dx)) for dy in (-1, 0, 1) for dx in (-1, 0, 1) if dy or dx]
    rows, columns = distance.shape
    for _ in range(4 * (rows + columns)):
        best = distance.copy()
        for (dy, dx), cost in steps:
            shifted = np.full_like(distance, np.inf)
            shifted[max(dy, 0):rows + min(dy, 0), max(dx, 0):columns + min(dx, 0)] = \
                distance[max(-dy, 0):rows + min(-dy, 0), max(-dx, 0):columns + min(-dx, 0)]
            np.minimum(best, shifted + cost, out=best)
        best[blocked] = np.inf
        if np.array_equal(best, distance):
            break
        distance = best
    return distance
