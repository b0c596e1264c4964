"""2D: which way round a wall a detouring robot goes (.detour), when it
gives way to another robot, and when it leaves the wall to follow the way
field instead.

The way round is the one whose free path to the standoff circle is shorter
(.wayfinding), kept until the other is shorter by ``FLIP_CELLS``. Two
robots that go round opposite ends of a wall can meet head-on in the one
gap they both need, each held by the other's barrier and its wreck's: each
asks to go on, and both stand for good. The robot without the right of way
then goes round the other way. The right of way needs no names: of two
robots, the one farther along a fixed direction of the shared frame
(``PRIORITY_AXIS``) has it, and each of the two reaches that verdict from
the other's bearing alone. A robot gives way only when it has stood still
for ``STALL_S`` (a robot following another along a wall is not in a
deadlock), only where the other way round is open, and for ``GIVE_WAY_S``;
then it takes the shorter way again, behind the other.

Following one thing's boundary can itself be the dead end: in a pocket of
wrecks whose one way out leads away from the target, the boundary of the
nearest wreck runs into a corner either way round, while the free path
leads out past it. A robot that has stood still for ``STALL_S`` at a wall
of two things or more (one thing's boundary always leads round it) and
does not give way follows the way field downhill (towards the
neighbouring grid cell nearest the circle along free space) for
``ESCAPE_S``, then the wall again. Standing still means staying within
``STILL_MPS * STALL_S`` of one spot: a robot held at a wall often
trembles there, a few millimetres to and fro at every step.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..vocabulary import ROW_NEIGHBOUR
from .wayfinding import WayField, way_field

if TYPE_CHECKING:
    from .detour import _Wall

# A robot keeps the way it goes round a wall until the other way is
# shorter by this many grid cells (where both are alike, the shorter one
# changed with a centimetre of motion, and the robot chattered there).
FLIP_CELLS = 2.0
# The right of way (module docstring): any fixed direction would do; this
# one is at 1 rad, away from the axes that lattices and walls line up with.
PRIORITY_AXIS = np.array([np.cos(1.0), np.sin(1.0)])
# A detouring robot stands still while it stays within STILL_MPS * STALL_S
# of one spot (slower than this on average, m/s) ...
STILL_MPS = 0.02
# ... and gives way after standing still for this long (s),
STALL_S = 2.0
# for this long (s): room for the other to go on into the gap, then the
# shorter way again (held for good, a robot that gave way was led into a
# pocket that closed behind it as more robots broke down).
GIVE_WAY_S = 4.0
# A robot stalled at a wall that does not give way follows the way field
# downhill for this long (s) (module docstring).
ESCAPE_S = 4.0


class DetourMemory:
    """What each robot's detour carries from one step to the next, by slot
    (a stable id per robot): what it follows (:func:`pack`), its way field
    (.wayfinding), the way it holds while giving way (+1 anticlockwise, -1
    clockwise round what it follows; steps left), the steps left of following
    the way field downhill, and how long it has stood still (where it began
    to stand, steps). ``period_s``: the control period, s (the memory counts
    steps)."""

    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        self.stall_steps = round(STALL_S / period_s)
        self.give_way_steps = round(GIVE_WAY_S / period_s)
        self.escape_steps = round(ESCAPE_S / period_s)
        self.followed: dict[int, int] = {}
        self.fields: dict[int, WayField] = {}
        self.giving_way: dict[int, tuple[float, int]] = {}
        self.escaping: dict[int, int] = {}
        self.still: dict[int, tuple[np.ndarray, int]] = {}

    def forget(self) -> None:
        """No robot is at a wall."""
        self.take(DetourMemory(self.period_s))

    def take(self, other: DetourMemory) -> None:
        """Hold what ``other`` holds (this step's memory, for the next)."""
        self.followed, self.fields, self.giving_way, self.escaping, self.still = (
            other.followed, other.fields, other.giving_way, other.escaping, other.still)


def orient(wall: _Wall, mine: np.ndarray, tangent: np.ndarray, followed: int, stands: np.ndarray,
           target: np.ndarray, rho: float | np.ndarray, field: WayField | None,
           held: float | None = None) -> WayField:
    """Turn one robot's tangents (``mine``, anticlockwise) the way round its
    wall that leads to the standoff circle, in place, and return the way
    field it read that from (``field`` re-used unless stale, .wayfinding).
    The way it went round (``followed``) is kept unless the other way is
    shorter by FLIP_CELLS; ``held`` (+1 anticlockwise, -1 clockwise round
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
        field = way_field(position, centres, radii, goal, float(np.broadcast_to(rho, (len(wall.positions),))[robot]))
    thing, clockwise = unpack(followed)
    keys = thing_key(rows.kind[wall.standing][mine], rows.index[wall.standing][mine])
    followed_entry = np.flatnonzero(keys == thing) if followed >= 0 else np.zeros(0, dtype=int)
    # The way round is read along the tangent of the thing followed (else
    # the nearest): in a gap between two things the nearest one changes
    # from step to step, the same sense round each points opposite ways,
    # and the way chosen along one was kept or flipped along the other.
    ccw = tangent[mine[followed_entry[0]] if len(followed_entry) else mine[int(np.argmin(wall.barrier[mine]))]]
    # The free path's length from a step each way round (inf: walled in).
    lengths = {1.0: field.ahead(position, ccw), -1.0: field.ahead(position, -ccw)}
    if held is not None and len(followed_entry) and np.isfinite(lengths[held]):
        sense = held
    elif len(followed_entry):
        sense = -1.0 if clockwise else 1.0
        if lengths[-sense] < lengths[sense] - FLIP_CELLS * field.cell:
            sense = -sense
    else:
        sense = -1.0 if lengths[-1.0] < lengths[1.0] else 1.0
    tangent[mine] *= sense
    return field


def gives_way(wall: _Wall, robot: int, direction: np.ndarray, key: int, steps_still: int,
              stall_steps: int, touch_m: float) -> float | None:
    """The way (+1 anticlockwise, -1 clockwise round the thing it follows,
    ``key``) one robot takes to give way, or None: it has stood still for
    ``stall_steps`` (STALL_S), its way (``direction``, unit) leads towards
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
    blocking = (toward @ direction > 0.0) & (toward @ PRIORITY_AXIS > 0)
    return (1.0 if key & 1 else -1.0) if blocking.any() else None


def still_steps(last: DetourMemory, now: DetourMemory, slot: int, position: np.ndarray) -> int:
    """How many steps in a row robot ``slot`` has stood still at a wall,
    within STILL_MPS * STALL_S of where it began to stand (``last``: the
    memory of the step before, ``now``: this step's, updated)."""
    before = last.still.get(slot)
    if before is not None and float(np.linalg.norm(position - before[0])) < STILL_MPS * STALL_S:
        now.still[slot] = (before[0], before[1] + 1)
        return before[1] + 1
    now.still[slot] = (position.copy(), 0)
    return 0


def pack(thing: np.ndarray, tangent: np.ndarray, away: np.ndarray) -> np.ndarray:
    """What a robot follows, as one number per candidate: the thing
    (:func:`thing_key`), a bit (2) that .detour sets when it loosened the
    robot's target row, and in the last bit whether it goes round
    clockwise (2D)."""
    clockwise = (cross(away, tangent) < 0) if away.shape[1] == 2 else np.zeros(len(thing), dtype=bool)
    return thing * 4 + clockwise.astype(np.int64)


def unpack(followed: int) -> tuple[int, bool]:
    """(thing, clockwise) of :func:`pack`."""
    return followed >> 2, bool(followed & 1)


def thing_key(kind: np.ndarray, index: np.ndarray) -> np.ndarray:
    """A stable number for each standing thing: its row kind and its index
    (the neighbour's or the obstacle's)."""
    return np.asarray(kind, dtype=np.int64) * (1 << 32) + np.asarray(index, dtype=np.int64)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(rows,) the z component of a x b for rows of 2D vectors."""
    return a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
