"""2D: which way round a wall a detouring robot goes (.detour), when it
gives way to another robot, and when it leaves the wall to follow the way
field instead (:mod:`.liveness`; the settings, :class:`.liveness.WayRound`).

The way round is the one whose free path to the standoff circle is shorter
(.wayfinding), kept until the other is shorter by ``flip_cells``. Two
robots that go round opposite ends of a wall can meet head-on in the one
gap they both need, each held by the other's barrier and its wreck's: each
asks to go on, and both stand for good. The robot without the right of way
then goes round the other way. The right of way needs no names: of two
robots, the one farther along a fixed direction of the shared frame
(``priority_axis_rad``) has it, and each of the two reaches that verdict from
the other's bearing alone. A robot gives way only when it has stood still
for ``stall_s`` (a robot following another along a wall is not in a
deadlock), only where the other way round is open, and for ``give_way_s``;
then it takes the shorter way again, behind the other.

Following one thing's boundary can itself be the dead end: in a pocket of
wrecks whose one way out leads away from the target, the boundary of the
nearest wreck runs into a corner either way round, while the free path
leads out past it. A robot that has stood still for ``stall_s`` at a wall
of two things or more (one thing's boundary always leads round it) and
does not give way follows the way field downhill (towards the
neighbouring grid cell nearest the circle along free space) for
``escape_s``, then the wall again. Standing still means staying within
``still_mps * stall_s`` of one spot: a robot held at a wall often
trembles there, a few millimetres to and fro at every step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..vocabulary import ROW_NEIGHBOUR
from .liveness import DEFAULT, Wavefront, WayRound
from .wall import Wall
from .wayfinding import WayField, way_field


@dataclass(frozen=True)
class Followed:
    """What one robot's boundary following follows: a standing thing
    (:func:`thing_key`), which way round it (2D; always anticlockwise in
    3D), and whether the robot's target row was loosened at that step."""

    thing: int
    clockwise: bool
    loosened: bool = False


class DetourMemory:
    """What each robot's detour carries from one step to the next, by slot
    (a stable id per robot): what it follows (:class:`Followed`), its way
    field (.wayfinding), the way it holds while giving way (+1 anticlockwise,
    -1 clockwise round what it follows; steps left), the steps left of
    following the way field downhill, and how long it has stood still (where
    it began to stand, steps). ``period_s``: the control period, s (the
    memory counts steps)."""

    def __init__(self, period_s: float, settings: WayRound = DEFAULT.way_round,
                 wavefront: Wavefront = DEFAULT.wavefront) -> None:
        self.period_s = period_s
        self.settings, self.wavefront = settings, wavefront
        self.stall_steps = round(settings.stall_s / period_s)
        self.give_way_steps = round(settings.give_way_s / period_s)
        self.escape_steps = round(settings.escape_s / period_s)
        self.followed: dict[int, Followed] = {}
        self.fields: dict[int, WayField] = {}
        self.giving_way: dict[int, tuple[float, int]] = {}
        self.escaping: dict[int, int] = {}
        self.still: dict[int, tuple[np.ndarray, int]] = {}

    def empty(self) -> DetourMemory:
        """A memory with the same settings and nothing in it: the next step's, to be filled."""
        return DetourMemory(self.period_s, self.settings, self.wavefront)


def orient(wall: Wall, mine: np.ndarray, tangent: np.ndarray, followed: Followed | None, stands: np.ndarray,
           target: np.ndarray, rho: float | np.ndarray, field: WayField | None,
           held: float | None = None, settings: WayRound = DEFAULT.way_round,
           wavefront: Wavefront = DEFAULT.wavefront) -> WayField:
    """Turn one robot's tangents (``mine``, anticlockwise) the way round its
    wall that leads to the standoff circle, in place, and return the way
    field it read that from (``field`` re-used unless stale, .wayfinding).
    The way it went round (``followed``) is kept unless the other way is
    shorter by ``settings.flip_cells``; ``held`` (+1 anticlockwise, -1 clockwise round
    the thing followed) while it gives way, as long as that way is open."""
    robot, rows = int(wall.owner[mine[0]]), wall.rows
    position = wall.positions[robot]
    known = np.flatnonzero(stands & (rows.owner == robot))
    targets = target.reshape(-1, 2)  # one for the batch, or one per robot
    goal = targets[robot] if len(targets) > 1 else targets[0]
    radii = wall.radius_of(known)
    centres = position + (rows.barrier[known] + radii)[:, None] * rows.matrix[known, :2]
    if field is not None:
        centres, radii = field.with_seen(centres, radii)
    if field is None or field.stale(position, len(centres), goal):
        field = way_field(position, centres, radii, goal, float(np.broadcast_to(rho, (len(wall.positions),))[robot]),
                          wavefront)
    keys = thing_key(rows.kind[wall.standing][mine], rows.index[wall.standing][mine])
    followed_entry = np.flatnonzero(keys == followed.thing) if followed is not None else np.zeros(0, dtype=int)
    # The way round is read along the tangent of the thing followed (else
    # the nearest): in a gap between two things the nearest one changes
    # from step to step, the same sense round each points opposite ways,
    # and the way chosen along one was kept or flipped along the other.
    ccw = tangent[mine[followed_entry[0]] if len(followed_entry) else mine[int(np.argmin(wall.barrier[mine]))]]
    # The free path's length from a step each way round (inf: walled in).
    lengths = {1.0: field.ahead(position, ccw), -1.0: field.ahead(position, -ccw)}
    if held is not None and len(followed_entry) and np.isfinite(lengths[held]):
        sense = held
    elif followed is not None and len(followed_entry):
        sense = -1.0 if followed.clockwise else 1.0
        if lengths[-sense] < lengths[sense] - settings.flip_cells * field.cell:
            sense = -sense
    else:
        sense = -1.0 if lengths[-1.0] < lengths[1.0] else 1.0
    tangent[mine] *= sense
    return field


def gives_way(wall: Wall, robot: int, direction: np.ndarray, followed: Followed, steps_still: int,
              stall_steps: int, touch_m: float, settings: WayRound = DEFAULT.way_round) -> float | None:
    """The way (+1 anticlockwise, -1 clockwise round the thing it follows,
    ``followed``) one robot takes to give way, or None: it has stood still for
    ``stall_steps`` (``settings.stall_s``), its way (``direction``, unit) leads towards
    a moving robot it touches (barrier below ``touch_m``), and that one has
    the right of way (module docstring). Towards at all, not head-on: two
    robots wedged side by side between two wrecks, each between its wreck
    and the other, can each move only back, while the way of each, along its
    wreck into the gap, leads only a little towards the other."""
    if steps_still < stall_steps:
        return None
    rows = wall.rows
    touched = np.flatnonzero((rows.owner == robot) & (rows.kind == ROW_NEIGHBOUR)
                             & (rows.barrier < touch_m))
    toward = rows.matrix[touched, :2]  # unit, from the robot to the neighbour
    axis = np.array([np.cos(settings.priority_axis_rad), np.sin(settings.priority_axis_rad)])
    blocking = (toward @ direction > 0.0) & (toward @ axis > 0)
    return (1.0 if followed.clockwise else -1.0) if blocking.any() else None


def still_steps(last: DetourMemory, now: DetourMemory, slot: int, position: np.ndarray) -> int:
    """How many steps in a row robot ``slot`` has stood still at a wall,
    within still_mps * stall_s of where it began to stand (``last``: the
    memory of the step before, ``now``: this step's, updated)."""
    before = last.still.get(slot)
    settings = last.settings
    if before is not None and float(np.linalg.norm(position - before[0])) < settings.still_mps * settings.stall_s:
        now.still[slot] = (before[0], before[1] + 1)
        return before[1] + 1
    now.still[slot] = (position.copy(), 0)
    return 0


def clockwise_round(away: np.ndarray, tangent: np.ndarray) -> np.ndarray:
    """(rows,) bool: whether each tangent goes round its thing clockwise
    (``away``: unit, from the thing to the robot); 2D only, False in 3D."""
    if away.shape[1] != 2:
        return np.zeros(len(away), dtype=bool)
    return cross(away, tangent) < 0


def thing_key(kind: np.ndarray, index: np.ndarray) -> np.ndarray:
    """A stable number for each standing thing: its row kind and its index
    (the neighbour's or the obstacle's)."""
    return np.asarray(kind, dtype=np.int64) * (1 << 32) + np.asarray(index, dtype=np.int64)


def thing_of(key: int) -> tuple[int, int]:
    """(row kind, index) of a :func:`thing_key`."""
    return int(key) >> 32, int(key) & 0xFFFFFFFF


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(rows,) the z component of a x b for rows of 2D vectors."""
    return a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
