"""The detour term of the standoff formulation's nominal velocity: boundary
following (:mod:`.liveness`; its settings :class:`.liveness.BoundaryFollowing`).

A robot whose way to its place on the standoff sphere runs into something
that stands (a broken robot, an obstacle) is held by that barrier: the QP
slides it along the barrier only as far as the nominal velocity asks to
move sideways, and behind a wreck, straight in line with the target, or in
the notch between two wrecks it asks for nothing sideways and stays there
for good. The detour makes it follow the boundary instead (a bug
algorithm's wall following): when the way to its place on the sphere (g,
a unit vector that fades to 0 within rho / 2 of the sphere) runs into a
standing thing within ``reach`` (g . e < 0, e the unit vector from the
thing to the robot; in 3D only head-on, -g . e > ``head_on_3d_cos`` |g|: else
the QP's own answer slides the robot round a ball), its nominal velocity
becomes

    (1 - w) u_nom + w (v_hat + max(detour_gain zeta, |u_nom - v_hat|) t_k),
    w = |g| (1 - h_k / reach),

with k the nearest standing thing whose tangent t_k runs into nothing
that stands too close to k for the robot to pass between them (at such a
concave corner the boundary turns onto the next one), nor well into
(``gap_heading_cos``) something else it touches; h_k the barrier's
distance of the nearest thing. t_k is, in 2D, a tangent around k, the
same way round every thing of the wall (so that a robot goes round a
cluster of wrecks instead of stopping in a notch between two of them), the
way along which the free path to the standoff circle is shorter
(.wayfinding: a fixed way round can lead into a dead-end pocket of
wrecks), or the other way for a robot that gives way to
another in a gap both need, or, for a robot that has stood still at the
wall for a while, the way field's downhill direction (.way_round: in a
pocket the nearest thing's boundary leads into a corner either way round
while the free path leads out); in 3D the direction of g across
e_k (a fixed perpendicular when g points straight at k). In 2D a
robot near its place whose way is not blocked is also detoured when the
target's motion carries it head-on into a thing (:func:`_head_on`, which
then stands for |g|), round the side away from the target's path. The centring pull that drags a stuck robot into the
wreck (its fleet's centroid is off because it is stuck) is what sets its
speed along the boundary. A robot that touches two things or more (in a
notch, in a gap) has its target row (which asks it to approach the sphere
straight on, or pay slack) loosened by w times the approach it demands plus
the detour's speed: the way out may lead away from the target for a while,
and the slack would otherwise hold it there as firmly as the way into the
wreck did. So is a robot whose way round leads away from the circle, by as
much as it does. (Loosened for every detouring robot, it let robots passing posts
near their place drift, and a formation on a circle with posts kept
re-spacing.) Every barrier still holds.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Sequence

import numpy as np

from ..params import ConvoyParams
from ..vocabulary import KIND_STANDING, ROW_OBSTACLE, ROW_STATIC
from .liveness import DEFAULT, LivenessSettings
from .rows import RowBatch
from .wall import Wall
from .way_round import DetourMemory, Followed, clockwise_round, cross, gives_way, orient, still_steps, thing_key

_STANDING = (ROW_STATIC, ROW_OBSTACLE)


def detoured_nominal(rows: RowBatch, positions: np.ndarray, target: np.ndarray, nominal: np.ndarray,
                     velocity_estimates: np.ndarray, rho: float | np.ndarray, reach_m: float,
                     speed_mps: float, stands: np.ndarray | None = None, memory: DetourMemory | None = None,
                     slots: Sequence[int] | None = None,
                     settings: LivenessSettings = DEFAULT) -> tuple[np.ndarray, np.ndarray, DetourMemory]:
    """(nominal (B, n) m/s with the detour (module docstring; ``speed_mps`` =
    detour_gain zeta), w (B,) the weight by which each robot's target row is
    to be loosened (:func:`_loosening`), the memory for the next step).
    ``memory``: what each robot (``slots``, default 0..B-1) followed at the
    last step (not changed); it keeps following that while its tangent is
    free, so that things coming into and out of sensing range do not turn
    it back and forth. ``stands`` (rows,) bool: the rows of things that
    really stand (default every static-robot and obstacle row; a car-like
    neighbour's pair is a static-kind row too, but the car moves)."""
    count, n = positions.shape
    weights = np.zeros(count)
    # Without a memory, one step alone: nothing carried over from the last.
    if memory is None:
        memory = DetourMemory(ConvoyParams().control_period_s, settings.way_round, settings.wavefront)
    boundary = settings.boundary_following
    ids = list(range(count)) if slots is None else [int(slot) for slot in slots]
    # Things within wall_reach reaches: the shape of the wall (which ones close
    # a gap); only those within reach engage the detour or weigh in.
    if stands is None:  # (two comparisons: np.isin costs ten times as much on a few rows)
        stands = (rows.kind == _STANDING[0]) | (rows.kind == _STANDING[1])
    standing = np.flatnonzero(stands & (rows.barrier < boundary.wall_reach * reach_m))
    if not len(standing):
        return nominal, weights, memory.empty()
    wall = Wall(rows, standing, positions, target, rho, reach_m, n, boundary)
    blocked, strength, carried = _engagement(wall, velocity_estimates, speed_mps, count, n)
    engaged = blocked[wall.owner] & (wall.fade > 0)
    if not engaged.any():
        return nominal, weights, memory.empty()
    tangent = _tangents(wall.away, wall.way[wall.owner], wall.into, n)
    if carried.any():
        _away_from_path(wall, tangent, carried, velocity_estimates)
    out = nominal.copy()
    kept = memory.empty()
    for robot in np.unique(wall.owner[engaged]).tolist():
        mine = np.flatnonzero(wall.owner == robot)
        slot = ids[robot]
        last = memory.followed.get(slot)
        planned = n == 2 and not carried[robot]
        k, followed = (_planned_way(wall, mine, tangent, last, stands, target, rho, memory, kept, slot) if planned
                  else _followed_thing(wall, mine, tangent, last))
        relative = nominal[robot] - velocity_estimates[robot]
        speed = max(speed_mps, float(np.linalg.norm(relative)))
        follow = velocity_estimates[robot] + speed * tangent[k]
        # How near the wall is (the nearest thing of it), not the thing whose
        # tangent is followed: at a concave corner that one may be farther
        # off, and its fade would let go of a robot still at the wall.
        weight = float(np.max(wall.fade[mine])) * strength[robot]
        out[robot] = (1.0 - weight) * nominal[robot] + weight * follow
        loosen = _loosening(wall, mine, tangent[k], last, reach_m, planned)
        if loosen > 0:
            weights[robot] = weight * loosen
            followed = replace(followed, loosened=True)
        kept.followed[slot] = followed
    return out, weights, kept


def _planned_way(wall: Wall, mine: np.ndarray, tangent: np.ndarray, followed: Followed | None, stands: np.ndarray,
                 target: np.ndarray, rho: float | np.ndarray, memory: DetourMemory, kept: DetourMemory,
                 slot: int) -> tuple[int, Followed]:
    """2D: :func:`_followed_thing` with the way round from the way field
    (.way_round.orient), held while the robot gives way, and whether it now
    starts to; a robot stalled at the wall that does not give way follows
    the field downhill for a while instead of the thing's tangent
    (``memory``: the last step's, ``kept``: this step's)."""
    held, steps_left = memory.giving_way.get(slot, (None, 0))
    field = kept.fields[slot] = orient(wall, mine, tangent, followed, stands, target, rho, memory.fields.get(slot),
                                       held, memory.settings, memory.wavefront)
    k, now_followed = _followed_thing(wall, mine, tangent, followed)
    robot = int(wall.owner[mine[0]])
    steps = still_steps(memory, kept, slot, wall.positions[robot])
    if held is not None and steps_left > 1:
        kept.giving_way[slot] = (held, steps_left - 1)
    elif held is None:
        way = gives_way(wall, robot, tangent[k], now_followed, steps, memory.stall_steps,
                        wall.settings.contact_ratio * wall.reach_m, memory.settings)
        if way is not None:
            kept.giving_way[slot] = (way, memory.give_way_steps)
    escape = memory.escaping.get(slot, 0)
    # Only among two things or more: one thing's boundary always leads round
    # it (stalled at a lone post, the robot is held by robots, not the post).
    if escape == 0 and steps >= memory.stall_steps and slot not in kept.giving_way and len(mine) >= 2:
        escape = memory.escape_steps
    if escape > 0:
        downhill = field.downhill(wall.positions[robot])
        if downhill is not None:
            tangent[k] = downhill
        kept.escaping[slot] = escape - 1
    return k, now_followed


def _engagement(wall: Wall, velocity_estimates: np.ndarray, speed_mps: float, count: int,
                n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(blocked (B,), strength (B,), carried (B,)): whose way runs into a thing
    within reach, how strongly each robot detours (|g|, or how head-on it is
    carried), and who is carried into a thing."""
    strength = np.linalg.norm(wall.way, axis=1)
    # Blocked: the way runs into a thing (a robot at its place has no way).
    # In 3D only head-on: else the QP already slides the robot round it.
    blocked = np.zeros(count, dtype=bool)
    head_on_cos = wall.settings.head_on_3d_cos if n == 3 else 0.0
    blocked[wall.owner[(wall.into > head_on_cos * strength[wall.owner]) & (wall.fade > 0)]] = True
    carried = np.zeros(count, dtype=bool)
    if n == 2:
        # Carried into a thing: a robot near its place (its way faded) whose
        # way is not blocked; the weight ramps up with how head-on it is, so
        # that neither the start nor the side flips on a millimetre of motion.
        head_on = (_head_on(velocity_estimates[wall.owner], wall.away, speed_mps, wall.settings.carried_cos)
                   * (1.0 - strength[wall.owner]))
        head_on[blocked[wall.owner] | (wall.fade <= 0) | ~_on_path(wall, velocity_estimates)] = 0.0
        carried_strength = np.zeros(count)
        np.maximum.at(carried_strength, wall.owner, head_on)
        carried = carried_strength > 0
        blocked |= carried
        strength = np.where(carried, carried_strength, strength)
    return blocked, strength, carried


def _on_path(wall: Wall, velocity_estimates: np.ndarray) -> np.ndarray:
    """(entries,) bool: the thing lies ahead of the target on its line of
    motion, within half the standoff radius of it: the target carries it
    through the formation. Things beside a turning target's way are left to
    the QP, which slides a robot round them."""
    from_target = wall.centres - wall.positions[wall.owner] + wall.offset[wall.owner]
    v_hat = velocity_estimates[wall.owner]
    speed = np.maximum(np.linalg.norm(v_hat, axis=1), 1e-12)
    ahead = np.einsum('ij,ij->i', from_target, v_hat) > 0
    return ahead & (np.abs(cross(v_hat, from_target)) / speed < wall.half_rho[wall.owner])


def _away_from_path(wall: Wall, tangent: np.ndarray, carried: np.ndarray, velocity_estimates: np.ndarray) -> None:
    """Turn the tangents of the robots ``carried`` (B,) into a thing round the
    side away from the target's path, in place (the thing is carried through
    the formation along it): across the path, not anticlockwise."""
    mine = np.flatnonzero(carried[wall.owner])
    v_hat = velocity_estimates[wall.owner[mine]]
    side = np.sign(cross(v_hat, wall.offset[wall.owner[mine]]))
    tangent[mine[side * np.sign(cross(v_hat, tangent[mine])) < 0]] *= -1.0


def _loosening(wall: Wall, mine: np.ndarray, tangent: np.ndarray, followed: Followed | None, reach_m: float,
               planned: bool) -> float:
    """In [0, 1], how far one robot's target row is loosened (times its
    detour weight): in full when it is held between two things (a notch, a
    gap; once loosened, a thing counts as touched out to twice as far: at the
    edge of touching the robot was let go and pulled back in at every other
    step); else, with its way round ``planned``, as far as ``tangent`` leads
    away from the circle (there the row holds it as the way into the wreck did)."""
    robot = int(wall.owner[mine[0]])
    loosened = followed is not None and followed.loosened
    near = wall.barrier[mine] < wall.settings.contact_ratio * reach_m * (2.0 if loosened else 1.0)
    if np.count_nonzero(near) >= 2:
        return 1.0
    way = wall.way[robot] / max(float(np.linalg.norm(wall.way[robot])), 1e-12)
    return float(np.clip(-float(tangent @ way) / wall.settings.recede_cos, 0.0, 1.0)) if planned else 0.0


def _followed_thing(wall: Wall, mine: np.ndarray, tangent: np.ndarray,
                    followed: Followed | None) -> tuple[int, Followed]:
    """(entry, what it follows now) of the thing one robot follows (``mine``:
    its entries): the one it followed last step while that tangent is free,
    else the nearest free one (:func:`_free_tangent`)."""
    # Two things closer than the robot can pass between are one wall: its
    # boundary goes on along the next one (a concave corner).
    gaps = np.linalg.norm(wall.centres[mine, None] - wall.centres[None, mine], axis=-1)
    closed = gaps < wall.radius[mine, None] + wall.radius[None, mine]
    things = thing_key(wall.rows.kind[wall.standing][mine], wall.rows.index[wall.standing][mine])
    clockwise = clockwise_round(wall.away[mine], tangent[mine])
    gap_cos = wall.settings.gap_heading_cos
    if followed is not None:
        last = np.flatnonzero((things == followed.thing) & (clockwise == followed.clockwise))
        if len(last) and _is_free(mine[last[0]], mine, wall.touching[mine], closed, tangent, wall.away, gap_cos):
            return int(mine[last[0]]), Followed(int(things[last[0]]), bool(clockwise[last[0]]))
    nearest_first = mine[np.argsort(wall.barrier[mine], kind='stable')]
    k = _free_tangent(nearest_first, mine, wall.touching[mine], closed, tangent, wall.away, gap_cos)
    at = int(np.flatnonzero(mine == k)[0])
    # Handed on from a thing it could pass between (a gap, not a corner of
    # one wall): go on the same way. The same sense round two things on
    # either side of a gap points opposite ways, and the robot turned back.
    before = np.flatnonzero(things == followed.thing) if followed is not None else np.zeros(0, dtype=int)
    if len(before) and not closed[at, before[0]] and float(tangent[k] @ tangent[mine[before[0]]]) < 0:
        tangent[k] *= -1.0
        return k, Followed(int(things[at]), not bool(clockwise[at]))
    return k, Followed(int(things[at]), bool(clockwise[at]))


def standing_rows(rows: RowBatch, kinds: np.ndarray, other_velocities: np.ndarray | None = None,
                  still_mps: float = 0.0) -> np.ndarray:
    """(rows,) bool: the rows of things that stand, obstacles and robots seen
    as standing (``kinds`` (B, K) :class:`NeighbourKind`). A car-like
    neighbour's pair is a static-kind row as well (kept in full), but the car
    moves: no wall to follow, unless its other robot is measured standing
    still (``other_velocities`` (K, n) or (B, K, n) m/s, slower than
    ``still_mps``): a car parked on its place, or a robot a car is held by,
    is gone round like anything else that stands, instead of queued behind."""
    static = rows.kind == _STANDING[0]
    stands = (rows.kind == _STANDING[1]) | static
    if static.any():
        at = np.flatnonzero(static)
        owner, index = rows.owner[at], rows.index[at]
        moves = kinds[owner, index] != KIND_STANDING
        if other_velocities is not None:
            velocity = other_velocities[index] if other_velocities.ndim == 2 else other_velocities[owner, index]
            moves &= np.linalg.norm(velocity, axis=1) >= still_mps
        stands[at[moves]] = False
    return stands


def _head_on(velocity_estimates: np.ndarray, away: np.ndarray, speed_mps: float, carried_cos: float) -> np.ndarray:
    """(rows,) in [0, 1], 2D: how head-on the target's motion carries the
    robot into the thing: 0 unless its velocity estimate (faster than a tenth
    of the detour's speed) heads into it within ``carried_cos``, 1 straight at
    it. A robot at its place on the circle moves with the target; a post on
    the target's path then comes straight at it in the formation's frame, and
    the QP, holding the post's barrier, slows it without a sideways part
    until the target catches up."""
    speed = np.linalg.norm(velocity_estimates, axis=1)
    cosine = -np.einsum('ij,ij->i', velocity_estimates, away) / np.maximum(speed, 1e-12)
    ramp = np.clip((cosine - carried_cos) / (1.0 - carried_cos), 0.0, 1.0)
    return np.where(speed > 0.1 * speed_mps, ramp, 0.0)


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
                  tangent: np.ndarray, away: np.ndarray, gap_heading_cos: float) -> int:
    """The nearest thing whose tangent runs into nothing else the robot
    touches or that closes the gap to it (``mine``: the robot's rows,
    ``touching`` (M,), ``closed`` (M, M) bool over them): at a concave
    corner between two things wall following turns onto the next one; the
    nearest one if every tangent is blocked."""
    for k in candidates:
        if _is_free(k, mine, touching, closed, tangent, away, gap_heading_cos):
            return int(k)
    return int(candidates[0])


def _is_free(k: int, mine: np.ndarray, touching: np.ndarray, closed: np.ndarray,
             tangent: np.ndarray, away: np.ndarray, gap_heading_cos: float) -> bool:
    """Whether thing k's tangent runs into nothing that closes the gap to it
    (a concave corner: blocked at once), nor well into something else the
    robot touches with room to pass between the two (else the QP slides it
    along that one, through the gap; a strict test flipped with millimetres
    of motion in a narrow gap, and the robot chattered there)."""
    at = int(np.flatnonzero(mine == k)[0])
    into = away[mine] @ tangent[k]
    blocked = (mine != k) & touching & ((closed[at] & (into < -1e-6)) | (into < -gap_heading_cos))
    return not blocked.any()
