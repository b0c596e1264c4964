"""What one robot believes about its fleet, and the decisions it takes on it.

The convoy node is a translator: every decision it takes on incoming data
lives here, free of ROS, so that it can be tested without DDS and shared with
the simulator:

* :class:`FleetView`: the latest accepted state of every robot (``Track``),
  the plausibility gate every odometry message and target stamp goes through
  (finite, not older than the last, not from the future, no implausible
  jump), and staleness;
* :func:`neighbour_kinds` and :func:`cooperating_centroid`: who counts as a
  cooperating (moving) neighbour and who as standing, and the centroid the
  standoff formulation centres;
* when a step is due and whether own odometry froze: :mod:`.watchdogs`.

Times: ``now_s`` is a monotonic receive clock in seconds; stamps and
``clock_ns`` (the node's clock, for the future-stamp check) are nanoseconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from .params import ConvoyParams
from .qp.steering import car_like_pair_kinds
from .vocabulary import KIND_MOVING, KIND_STANDING, KIND_STEERED
from .watchdogs import FrozenOdometryDetector

# A jump gate allowance for odometry noise on top of speed x time, metres.
JUMP_ALLOWANCE_M = 0.05
# No position in a shared localization frame is farther from its origin, metres.
WORLD_LIMIT_M = 1e5
# After this many consecutive messages refused as jumps but consistent with
# each other, the track follows them: one bad first message cannot lock the
# genuine stream out for good (the switch is reported as a conflict).
REANCHOR_MESSAGES = 5
# A neighbour's controller counts as alive while its last commanded velocity
# u* is at most this many control periods old (and never less than 0.25 s).
HEARTBEAT_PERIODS = 4
# The measured velocity is a finite difference over at least this long (s).
VELOCITY_WINDOW_S = 0.1
# Refusals of a robot's messages (out of order, jumps) within this window mark
# its stream as conflicting: two sources, or a clock far off (seconds).
CONFLICT_WINDOW_S = 1.0
CONFLICT_REFUSALS = 3


class RefusalKind(Enum):
    """Why the gate refused a message (each a defined reaction: dropped and counted)."""

    NOT_FINITE = 'not finite'
    IMPLAUSIBLE_POSITION = 'implausible position'
    NOT_NEWER = 'stamp not newer'
    FUTURE = 'stamp in the future'
    JUMP = 'implausible jump'
    REANCHORED = 'track re-anchored'
    """Refused as a jump, but the last REANCHOR_MESSAGES were consistent with
    each other: the message is kept and the track follows them from now on."""


@dataclass(frozen=True)
class Refusal:
    """A message the gate refused (or, REANCHORED, kept after refusing its stream a while)."""

    kind: RefusalKind
    reason: str
    """For operators: what was wrong, with the robot's name."""

    def __str__(self) -> str:
        return self.reason


@dataclass(frozen=True)
class ViewLimits:
    """The node's message and staleness limits (seconds, m/s)."""

    odom_timeout_s: float = 0.5
    target_timeout_s: float = 0.5
    neighbour_timeout_s: float = 1.0
    max_plausible_speed: float = 5.0
    """Default speed bound of any robot's reference point, m/s."""
    future_tolerance_s: float = 0.5
    speed_bounds: dict[str, float] = field(default_factory=dict)
    """Per robot (and 'target'): the speed bound from its vehicle's limits, m/s."""
    heartbeat_period_s: float = 0.0
    """How often a live neighbour's u* comes at the slowest (its fleet-state
    period), s; 0: every control period."""

    def speed_bound(self, name: str) -> float:
        return self.speed_bounds.get(name, self.max_plausible_speed)


@dataclass
class Track:
    """Latest accepted state of one robot (or the target)."""

    stamp_ns: int
    """The stamp used for ordering, nanoseconds: a stamp ahead of the
    receiver's clock counts as the clock's time, so that it cannot hold back
    the messages that follow it."""
    position: np.ndarray  # (3,) m
    yaw: float            # rad
    received_s: float     # monotonic receive time, s
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """Measured velocity of the reference point, m/s: a finite difference over
    at least VELOCITY_WINDOW_S of accepted messages (0 until there is one)."""
    anchor: tuple[int, np.ndarray] | None = None
    """(stamp ns, position) the velocity is measured from."""


@dataclass
class _Controller:
    """What a neighbour's convoy node last said: its commanded u* (m/s)."""

    received_s: float
    u: np.ndarray
    following: FrozenOdometryDetector


@dataclass
class _Refusals:
    """Recent refusals of one stream, and a candidate to re-anchor on."""

    times_s: list[float] = field(default_factory=list)
    candidate: Track | None = None
    consistent: int = 0


@dataclass
class FleetView:
    """One robot's view of its fleet: tracks, the message gate, staleness."""

    robot: str
    fleet: list[str]
    limits: ViewLimits = field(default_factory=ViewLimits)
    tracks: dict[str, Track] = field(default_factory=dict)
    target_received_s: float | None = None
    dropped: int = 0
    input_limit: float = 0.2
    """zeta, m/s: a neighbour's u* above a quarter of it must move its base."""
    summary_heard: dict[str, float] = field(default_factory=dict)
    """Robots heard only in their fleet summary, by its period (s): their
    heartbeat and staleness windows are that period's."""
    _refusals: dict[str, _Refusals] = field(default_factory=dict)
    _controllers: dict[str, _Controller] = field(default_factory=dict)

    @property
    def others(self) -> list[str]:
        return [name for name in self.fleet if name != self.robot]

    def fresh_window_s(self, name: str) -> float:
        """Robot ``name`` silent for longer than this is stale (s): the
        neighbour timeout, or HEARTBEAT_PERIODS of its summary if that is
        all it is heard in."""
        return max(self.limits.neighbour_timeout_s, HEARTBEAT_PERIODS * self.summary_heard.get(name, 0.0))

    def stamp_problem(self, stamp_ns: int, last_ns: int | None, clock_ns: int) -> Refusal | None:
        """Why a stamp is refused (None: accepted): not newer than the last
        accepted one, or further ahead of the clock than the tolerance."""
        if last_ns is not None and stamp_ns <= last_ns:
            return Refusal(RefusalKind.NOT_NEWER, 'stamp not newer than the last one (duplicate or out of order)')
        if stamp_ns - clock_ns > int(self.limits.future_tolerance_s * 1e9):
            return Refusal(RefusalKind.FUTURE, 'stamp in the future')
        return None

    def odometry_problem(self, name: str, stamp_ns: int, position: np.ndarray, yaw: float,
                         clock_ns: int) -> Refusal | None:
        """Why a message of robot (or 'target') ``name`` is refused (None: plausible)."""
        values = position.tolist()  # a few floats: Python's arithmetic beats numpy's per-call cost
        if not (all(math.isfinite(c) for c in values) and math.isfinite(yaw)):
            return Refusal(RefusalKind.NOT_FINITE, f'{name} odometry has NaN/inf')
        farthest = max(abs(c) for c in values)
        if farthest > WORLD_LIMIT_M:
            return Refusal(RefusalKind.IMPLAUSIBLE_POSITION,
                           f'{name} position {farthest:.3g} m from the origin is implausible')
        last = self.tracks.get(name)
        problem = self.stamp_problem(stamp_ns, None if last is None else last.stamp_ns, clock_ns)
        if problem is not None:
            return Refusal(problem.kind, f'{name} odometry: {problem.reason}')
        if last is not None:
            return self._jump_problem(name, last, min(stamp_ns, clock_ns), position)
        return None

    def _jump_problem(self, name: str, last: Track, stamp_ns: int, position: np.ndarray) -> Refusal | None:
        dt = max(stamp_ns - last.stamp_ns, 0) * 1e-9
        jump = math.dist(position.tolist(), last.position.tolist())
        bound = self.limits.speed_bound(name)
        if jump > bound * dt + JUMP_ALLOWANCE_M:
            return Refusal(RefusalKind.JUMP,
                           f'{name} odometry jumped {jump:.2f} m in {dt:.3f} s (speed bound {bound:.3g} m/s)')
        return None

    def accept_odometry(self, name: str, stamp_ns: int, position: np.ndarray, yaw: float,
                        now_s: float, clock_ns: int) -> Refusal | None:
        """Gate one message of robot (or 'target') ``name`` and keep it if
        plausible: None, or why it was dropped (kind REANCHORED: why the
        track switched to it)."""
        problem = self.odometry_problem(name, stamp_ns, position, yaw, clock_ns)
        ordered_ns = min(stamp_ns, clock_ns)
        if problem is None:
            self.tracks[name] = _advanced(self.tracks.get(name), Track(ordered_ns, position, yaw, now_s))
            return None
        self.dropped += 1
        if self._conflicting(name, stamp_ns, position, problem):
            refusals = self._refusals.setdefault(name, _Refusals())
            refusals.times_s = [t for t in refusals.times_s if now_s - t <= CONFLICT_WINDOW_S] + [now_s]
            if problem.kind is RefusalKind.JUMP and self._reanchor(name, refusals,
                                                                   Track(ordered_ns, position, yaw, now_s)):
                return Refusal(RefusalKind.REANCHORED, f'{problem.reason}; {REANCHOR_MESSAGES} consistent messages '
                               'since: the track follows them')
        return problem

    def _conflicting(self, name: str, stamp_ns: int, position: np.ndarray, problem: Refusal) -> bool:
        """A refusal that hints at a second source: a position the track
        cannot have reached (a jump, or an old or repeated stamp far from the
        track). A late or repeated message near the track is what a lossy,
        reordering link delivers, not a conflict."""
        last = self.tracks.get(name)
        if problem.kind is RefusalKind.JUMP:
            return True
        if last is None or problem.kind is not RefusalKind.NOT_NEWER:
            return False
        dt = abs(stamp_ns - last.stamp_ns) * 1e-9
        jump = float(np.linalg.norm(position - last.position))
        return jump > self.limits.speed_bound(name) * dt + JUMP_ALLOWANCE_M

    def _reanchor(self, name: str, refusals: _Refusals, message: Track) -> bool:
        """Count consistent refused messages; adopt them after REANCHOR_MESSAGES."""
        candidate = refusals.candidate
        if (candidate is not None and message.stamp_ns > candidate.stamp_ns
                and self._jump_problem(name, candidate, message.stamp_ns, message.position) is None):
            refusals.consistent += 1
        else:
            refusals.consistent = 1
        refusals.candidate = message
        if refusals.consistent >= REANCHOR_MESSAGES:
            self.tracks[name] = message
            refusals.candidate, refusals.consistent = None, 0
            return True
        return False

    def heard_controller(self, name: str, u: np.ndarray, now_s: float, point: np.ndarray | None) -> None:
        """Robot ``name``'s convoy node published u* (m/s); ``point`` is where
        its controlled point is now (None if unknown), for the following check."""
        if not all(math.isfinite(c) for c in u.tolist()):
            return
        heard = self._controllers.get(name)
        if heard is None:
            heard = self._controllers[name] = _Controller(now_s, u, FrozenOdometryDetector(1.0, self.input_limit))
        heard.received_s, heard.u = now_s, u
        if point is not None:
            heard.following.update(now_s, point, u)

    def cooperating(self, name: str, now_s: float, period_s: float) -> bool:
        """A neighbour counts as cooperating (taking its share of each pair)
        only with positive evidence: its odometry is fresh, its convoy node
        published u* within HEARTBEAT_PERIODS periods (0.25 s at least), and
        its base follows u* (not standing still for a second while u* asks
        for motion). Otherwise this robot takes full responsibility."""
        heard = self._controllers.get(name)
        track = self.tracks.get(name)
        if heard is None or track is None:
            return False
        fresh = now_s - track.received_s <= self.fresh_window_s(name)
        period_s = max(period_s, self.limits.heartbeat_period_s, self.summary_heard.get(name, 0.0))
        alive = now_s - heard.received_s <= max(HEARTBEAT_PERIODS * period_s, 0.25)
        return fresh and alive and heard.following.frozen_at is None

    def neighbours(self, params: ConvoyParams, now_s: float, points: dict[str, np.ndarray],
                   offsets: dict[str, float], car_like: frozenset[str] = frozenset()) -> NeighbourSet:
        """What the QP gets of the neighbours heard so far: ``points`` (their
        controlled points, m) split into cooperating (moving) and standing
        ones by :func:`neighbour_kinds` (standoff: a neighbour that is not
        :meth:`cooperating` stands, with its measured velocity clipped to its
        speed bound), with their body ``offsets`` (m). ``points`` holds the
        neighbours heard so far (:meth:`known_neighbours`), in fleet order.
        ``car_like``: the fleet's car-like robots (:func:`car_like_pair_kinds`).

        A neighbour's pose is as old as its stamp (``now_s`` is the same
        clock): by now it may have moved on, a cooperating one at most at
        its controller's top speed (zeta per axis), another one at its
        measured speed. That distance (for an age of at most its
        :meth:`fresh_window_s`) is added to its body offset, so that r holds
        from where it may be, not from where it was. A stale neighbour stands
        where it was last heard, with velocity 0: its last measured velocity
        with a pose that no longer moves would let the others close in on it
        for as long as it stays silent."""
        known = list(points)
        n = params.dimension
        passive = [name for name in known if not self.cooperating(name, now_s, params.control_period_s)]
        kinds = neighbour_kinds(params, np.array([name in passive for name in known], dtype=bool))
        cooperating = (kinds == KIND_MOVING).tolist()
        if params.standoff and car_like:
            kinds = car_like_pair_kinds(kinds, self.robot in car_like,
                                        np.array([name in car_like for name in known], dtype=bool))
        stale, top = self.stale_neighbours(now_s), top_speed(params.input_limit, n)
        # One pass in Python floats (a numpy call costs a microsecond or two
        # whatever its size): per group, moving or not, points, offsets, velocities.
        seen: dict[bool, tuple[list, list, list, list, list, list, list]] = {True: ([], [], [], [], [], [], []),
                                                                              False: ([], [], [], [], [], [], [])}
        together = []
        for name, kind, cooperates in zip(known, kinds.tolist(), cooperating, strict=True):
            track, bound = self.tracks[name], self.limits.speed_bound(name)
            velocity = [min(max(c, -bound), bound) for c in track.velocity[:n].tolist()]
            age_s = min(max(now_s - track.stamp_ns * 1e-9, 0.0), self.fresh_window_s(name))
            speed = top if cooperates else math.sqrt(sum(c * c for c in velocity))
            point = points[name].tolist()
            if cooperates:
                together.append(point)
            points_of, offsets_of, velocities_of, bodies_of, reach_of, headings_of, steered_of = \
                seen[kind == KIND_MOVING]
            points_of.append(point)
            offsets_of.append(offsets[name] + speed * age_s)
            velocities_of.append([0.0] * n if name in stale else velocity)
            bodies_of.append(track.position[:n].tolist())
            reach_of.append(speed * age_s)
            headings_of.append(track.yaw)
            steered_of.append(kind == KIND_STEERED)
        moving, moving_offsets, moving_velocities, moving_bodies, moving_reach, moving_headings, _ = seen[True]
        standing, standing_offsets, standing_velocities, standing_bodies, standing_reach, standing_headings, \
            steered = seen[False]
        return NeighbourSet(_rows(moving, n), _rows(standing, n), np.array(moving_offsets + standing_offsets, float),
                            _rows(standing_velocities, n), stale, passive, _rows(together, n),
                            _rows(moving_velocities, n), _rows(moving_bodies + standing_bodies, n),
                            np.array(moving_reach + standing_reach, float),
                            np.array(moving_headings + standing_headings, float), np.array(steered, dtype=bool))

    def conflicts(self, now_s: float) -> list[str]:
        """Streams with CONFLICT_REFUSALS or more refused messages in the last
        CONFLICT_WINDOW_S: two sources on one topic, or a clock far off."""
        return sorted(name for name, refusals in self._refusals.items()
                      if sum(1 for t in refusals.times_s if now_s - t <= CONFLICT_WINDOW_S) >= CONFLICT_REFUSALS)

    def drop(self) -> None:
        """Count a message refused before it reached the view (e.g. wrong frame)."""
        self.dropped += 1

    def own_age_s(self, now_s: float) -> float:
        own = self.tracks.get(self.robot)
        return math.inf if own is None else now_s - own.received_s

    def target_age_s(self, now_s: float) -> float:
        return math.inf if self.target_received_s is None else now_s - self.target_received_s

    def stale_input(self, now_s: float) -> str | None:
        """'own odometry' or 'target pose' when it is older than its timeout, else None."""
        if self.own_age_s(now_s) > self.limits.odom_timeout_s:
            return 'own odometry'
        if self.target_age_s(now_s) > self.limits.target_timeout_s:
            return 'target pose'
        return None

    def known_neighbours(self) -> list[str]:
        """The other robots heard at least once, in fleet order."""
        return [name for name in self.others if name in self.tracks]

    def stale_neighbours(self, now_s: float) -> list[str]:
        """Neighbours heard once but silent for longer than their :meth:`fresh_window_s`."""
        return [name for name in self.known_neighbours()
                if now_s - self.tracks[name].received_s > self.fresh_window_s(name)]


@dataclass
class NeighbourSet:
    """The neighbours as one robot's QP takes them (see :meth:`FleetView.neighbours`)."""

    moving: np.ndarray
    """(M, n) controlled points of the cooperating neighbours, m."""
    static: np.ndarray
    """(S, n) controlled points of the standing ones, m."""
    offsets: np.ndarray
    """(M + S,) their controlled points' distances from their bodies, m."""
    static_velocities: np.ndarray
    """(S, n) the standing ones' measured velocities, m/s."""
    stale: list[str]
    passive: list[str]
    """Heard, but without evidence of a live controller that its base follows."""
    cooperating: np.ndarray | None = None
    """(C, n) the cooperating neighbours' points, for the centroid (default: ``moving``)."""
    moving_velocities: np.ndarray | None = None
    """(M, n) the moving ones' measured velocities, m/s (the squeezed fallback's)."""
    bodies: np.ndarray | None = None
    """(M + S, n) where their bodies (base_link) were heard, m, moving then standing."""
    reach: np.ndarray | None = None
    """(M + S,) how far each may have moved since, m (the body rows' allowance)."""
    headings: np.ndarray | None = None
    """(M + S,) their headings as heard, rad."""
    steered: np.ndarray | None = None
    """(S,) bool: the standing ones that are a car's pairs with a cooperating
    robot (KIND_STEERED: kept in full, yet the robot works; its QP counts it
    as the simulator's does), default none."""

    def closest_body_m(self, own_body: np.ndarray) -> float:
        """How near the nearest neighbour's body may be to ``own_body`` (m):
        its distance as heard, less how far the neighbour may have moved
        since; inf without neighbours' bodies."""
        if self.bodies is None or not len(self.bodies):
            return math.inf
        n = min(len(own_body), self.bodies.shape[1])
        gaps = np.linalg.norm(self.bodies[:, :n] - np.asarray(own_body)[:n], axis=1)
        return float(np.min(gaps - (0.0 if self.reach is None else self.reach)))

    def centroid(self, own_point: np.ndarray) -> np.ndarray:
        """The centroid the standoff formulation centres: this robot and the
        cooperating neighbours (summed in order, as :func:`cooperating_centroid`)."""
        points = [own_point.tolist()] + (self.moving if self.cooperating is None else self.cooperating).tolist()
        return np.array([sum(column) / len(points) for column in zip(*points, strict=True)])


def _rows(values: list[list[float]], n: int) -> np.ndarray:
    """(len(values), n) floats."""
    return np.array(values, dtype=float).reshape(-1, n)


def _advanced(last: Track | None, new: Track) -> Track:
    """``new`` with its measured velocity, from ``last``'s anchor."""
    if last is None or last.anchor is None:
        new.anchor = (new.stamp_ns, new.position)
        return new
    stamp, position = last.anchor
    dt = (new.stamp_ns - stamp) * 1e-9
    if dt >= VELOCITY_WINDOW_S:
        new.velocity = (new.position - position) / dt
        new.anchor = (new.stamp_ns, new.position)
    else:
        new.velocity, new.anchor = last.velocity, last.anchor
    return new


def top_speed(input_limit: float, dimension: int) -> float:
    """A cooperating robot's controlled point moves at most this fast, m/s (zeta per axis)."""
    return input_limit * math.sqrt(dimension)


def neighbour_kinds(params: ConvoyParams, silent: np.ndarray) -> np.ndarray:
    """:class:`NeighbourKind` per robot from whether it is silent (or broken).

    The standoff formulation treats silent robots as standing (maybe broken:
    avoided with the exact condition for something still, and left out of the
    centroid); the paper's controller treats every robot as moving.
    """
    standing = np.asarray(silent, dtype=bool) & params.standoff
    return np.where(standing, KIND_STANDING, KIND_MOVING).astype(np.int8)


def cooperating_centroid(points: np.ndarray, cooperating: np.ndarray) -> np.ndarray:
    """Centroid (..., n) of the cooperating robots among points (..., K, n)
    (mask (..., K)), metres: the point the standoff formulation centres."""
    counts = np.maximum(cooperating.sum(axis=-1), 1)
    return (points * cooperating[..., None]).sum(axis=-2) / counts[..., None]
