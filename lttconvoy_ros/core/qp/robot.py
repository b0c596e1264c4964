"""One robot's QP controller: the node's, a :class:`~.controller.FleetController` batch of one."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ..errors import ConvoyInputError
from ..geometry import Arena, Obstacle, as_checked, as_points
from ..params import ConvoyParams
from ..vocabulary import ROW_NEIGHBOUR, NeighbourKind
from .backing_out import Stalls
from .bodies import BodyPoses
from .controller import FleetController
from .fallback import FallbackRule
from .liveness import DEFAULT as DEFAULT_LIVENESS
from .liveness import LivenessSettings
from .rows import BodyOffsets, RowBatch, row_label
from .solvers import ACTIVE_TOL
from .steering import Steering


@dataclass
class StepResult:
    """Outcome of one control step of one robot.

    ``u`` is the commanded velocity of the controlled point (m/s, world frame),
    always finite and with |u|_inf <= zeta. ``min_barrier`` is the smallest
    h = distance - radius over the neighbours inside R and the obstacles
    (metres; +inf when there are none). ``max_violation``: the largest
    constraint violation of the returned (u, slack), m/s; 0 when all hold.
    """

    u: np.ndarray
    slack: float
    fallback: bool
    status: str
    reason: str = ''
    min_barrier: float = math.inf
    iterations: int = 0
    solve_time_s: float = 0.0
    max_violation: float = 0.0
    rule: FallbackRule | None = None
    """The fallback rule that gave u (None: the QP's own answer)."""
    _rows: RowBatch | None = field(default=None, repr=False)
    _moving_count: int = field(default=0, repr=False)
    _input_limit: float = field(default=math.inf, repr=False)

    @property
    def neighbours_in_range(self) -> tuple[int, ...]:
        """Indices (into the moving neighbours passed to the step) of those
        within R: the ones the QP has a row for."""
        rows = self._rows
        if rows is None:
            return ()
        return tuple(rows.index[rows.kind == ROW_NEIGHBOUR].tolist())

    @property
    def active(self) -> tuple[str, ...]:
        """The constraints at their bound: 'target', 'neighbour:<j>',
        'static:<j>', 'obstacle:<k>', 'box:<axis>' (indices into the lists
        passed to the step; none after a fallback). Built only when asked
        for (diagnostics)."""
        rows = self._rows
        if rows is None or self.fallback:
            return ()
        n = len(self.u)
        tight = np.flatnonzero(rows.upper - rows.matrix[:, :n] @ self.u - rows.matrix[:, n] * self.slack
                               <= ACTIVE_TOL)
        labels = [row_label(kind, index, self._moving_count)
                  for kind, index in zip(rows.kind[tight].tolist(), rows.index[tight].tolist(), strict=True)]
        box = np.flatnonzero(np.abs(np.abs(self.u) - self._input_limit) <= ACTIVE_TOL)
        return tuple(labels + [f'box:{axis}' for axis in box.tolist()])



_NONE = {2: np.zeros((0, 2)), 3: np.zeros((0, 3))}  # no static neighbours (never written to)


class ConvoyController:
    """One robot's QP controller (a :class:`FleetController` batch of one).

    >>> controller = ConvoyController(ConvoyParams())
    >>> result = controller.step([0.0, 0.0], [[2.0, 0.0]], [0.0, 3.0], [0.0, 0.0])
    >>> bool(abs(result.u).max() <= 0.2)
    True
    """

    def __init__(self, params: ConvoyParams, obstacles: Sequence[Obstacle] = (),
                 neighbour_capacity: int = 8, fleet_size: int | None = None, own_offset: float = 0.0,
                 body_offset: float | None = None, arena: Arena | None = None,
                 min_turning_radius: float = 0.0, can_reverse: bool = True, cars_only: bool = False,
                 liveness: LivenessSettings = DEFAULT_LIVENESS) -> None:
        """``fleet_size`` (N, this robot included) sets the standoff radius
        when it is derived (formulation 'standoff'); default neighbour_capacity + 1.
        ``own_offset``: this robot's controlled point's distance from its body
        (m); ``body_offset``: the largest in the fleet (default own_offset).
        ``arena``: walls the body stays inside. ``min_turning_radius`` (m):
        a car-like robot's (> 0; then ``step`` needs its heading), whose
        commands stay inside what it can execute, backwards too if
        ``can_reverse``; ``cars_only``: every robot of its fleet is car-like
        (its place then from the fleet's cyclic order, .steering);
        ``liveness``: the standoff formulation's liveness settings (.liveness)."""
        self.own_offset = float(own_offset)
        self.fleet = FleetController(params, obstacles,
                                     int(fleet_size if fleet_size is not None else neighbour_capacity + 1),
                                     self.own_offset if body_offset is None else float(body_offset), arena,
                                     liveness)
        self._steering: Steering | None = None
        if min_turning_radius > 0:
            self._steering = Steering(np.zeros(1, dtype=int), np.zeros(1),
                                      np.array([self.fleet.params.lookahead / min_turning_radius]),
                                      np.array([bool(can_reverse)]), np.ones(1),
                                      cars_only=np.array([bool(cars_only)]), stalls=Stalls.fresh(1))
        self.params = self.fleet.params
        self.obstacles = self.fleet.obstacles
        self.fleet_size = self.fleet.fleet_size
        self.standoff_radius, self.keepout_radius = self.fleet.standoff_radius, self.fleet.keepout_radius
        self._kinds: dict[tuple[int, int, tuple[bool, ...]], np.ndarray] = {}

    def step(self, position: object, neighbours: object, target: object,
             velocity_estimate: object, static_neighbours: object = (),
             centroid: object | None = None, offsets: object | None = None,
             static_velocities: object | None = None, heading: float | None = None,
             neighbour_velocities: object | None = None, own_body: object | None = None,
             neighbour_bodies: object | None = None, neighbour_reach: object | None = None,
             neighbour_headings: object | None = None, target_turn_rate: float = 0.0,
             steered: object | None = None) -> StepResult:
        """Solve the QP for one robot.

        position: (n,) own position, metres; neighbours: (K, n) other working
        robots' positions (any K; those beyond R are ignored, Lemma 1);
        target: (n,) target position (or its estimate), metres;
        velocity_estimate: (n,) v_hat, m/s; static_neighbours: (S, n) robots
        known not to move (broken, silent), avoided like the others;
        centroid: (n,) the working fleet's centroid, this robot included, for
        the standoff formulation's centring term (default: mean of position and
        neighbours); offsets: (K + S,) the others' controlled points' distances
        from their bodies, m, moving then static (default: all the own
        offset); static_velocities: (S, n) m/s, the measured velocities of
        the static neighbours (default 0: they stand); neighbour_velocities:
        (K, n) m/s, the moving ones' measured velocities (for the squeezed
        fallback; default: not known); heading: rad, the
        robot's (needed by a car-like robot); own_body (2,), neighbour_bodies
        (K + S, 2) m, moving then static, and neighbour_reach (K + S,) m:
        where the bodies (base_link) are and how far each other may have
        moved since it was heard, and neighbour_headings (K + S,) rad, for
        a planar robot's body rows (.bodies; default: none);
        target_turn_rate: rad/s, the target's estimated turn rate
        (TargetVelocityEstimator.turn_rate), a car-like robot's tracking
        feed-forward; steered: (S,) bool, the static neighbours that are a
        car's pairs with a cooperating robot (the fleet view's
        ``NeighbourSet.steered``): kept in full like a standing one, counted
        as working (the standoff radius, the spreading) as in the simulator;
        default none. Raises ConvoyInputError on NaN/inf or wrong shapes.

        Long because every argument is checked and shaped here, at the edge,
        before the batched step that trusts them.
        """
        n = self.params.dimension
        named = {'own position': (position, True), 'neighbour positions': (neighbours, False),
                 'target position': (target, True), 'target velocity estimate': (velocity_estimate, True)}
        has_static = not (isinstance(static_neighbours, (tuple, list)) and len(static_neighbours) == 0)
        if has_static:
            named['static neighbour positions'] = (static_neighbours, False)
        if centroid is not None:
            named['fleet centroid'] = (centroid, True)
        x, moving, x_d, v_hat, *rest = as_checked(n, named)
        static = rest[0] if has_static else _NONE[n]
        c_bar = None if centroid is None else rest[-1][None, :]
        kinds = self._neighbour_kinds(len(moving), len(static), steered)
        others = np.vstack([moving, static]) if len(static) else moving
        body = None
        if self.fleet.body_offset:
            other_offsets = (np.full(len(others), self.own_offset) if offsets is None
                             else np.asarray(offsets, dtype=float).reshape(len(others)))
            body = BodyOffsets(np.array([self.own_offset]), other_offsets)
        velocities = None
        if neighbour_velocities is not None or (static_velocities is not None and len(static)):
            velocities = np.zeros_like(others)
            if neighbour_velocities is not None:
                velocities[:len(moving)] = as_points(neighbour_velocities, n, 'neighbour velocities')
            if static_velocities is not None and len(static):
                velocities[len(moving):] = as_points(static_velocities, n, 'static neighbour velocities')
        steering = self._steering_at(heading, target_turn_rate)
        bodies = self._body_poses(own_body, heading, neighbour_bodies, neighbour_reach, neighbour_headings,
                                  len(others))
        out = self.fleet.step(x[None, :], others, kinds, x_d, v_hat[None, :], c_bar, check_inputs=False, body=body,
                              other_velocities=velocities, steering=steering, bodies=bodies)
        fallback = bool(out.fallback[0])
        return StepResult(out.u[0], out.slack.item(), fallback, out.status[0], out.reasons[0] if fallback else '',
                          out.min_barrier.item(), out.iterations.item(), out.solve_time_s,
                          out.max_violation.item() if fallback else 0.0, out.rules[0] if fallback else None,
                          out.rows, len(moving), self.params.input_limit)

    @property
    def backing_out(self) -> bool:
        """A car-like robot backing out of a standstill its barriers held it in (.backing_out)."""
        stalls = None if self._steering is None else self._steering.stalls
        return stalls is not None and bool(stalls.left[0] > 0)

    def _neighbour_kinds(self, moving: int, static: int, steered: object | None) -> np.ndarray:
        """(1, moving + static) the neighbours' kinds: moving, then standing
        or, where ``steered``, a car's pair (cached: a node's few layouts)."""
        flags = () if steered is None else tuple(bool(f) for f in np.asarray(steered, dtype=bool).reshape(-1).tolist())
        if flags and len(flags) != static:
            raise ConvoyInputError(f'steered: one flag per static neighbour ({static}), got {len(flags)}')
        key = (moving, static, flags if any(flags) else ())
        kinds = self._kinds.get(key)
        if kinds is None:
            static_kinds = [NeighbourKind.STEERED if key[2] and key[2][j] else NeighbourKind.STANDING
                            for j in range(static)]
            kinds = self._kinds[key] = np.array([[NeighbourKind.MOVING] * moving + static_kinds], dtype=np.int8)
        return kinds

    def _body_poses(self, own_body: object | None, heading: float | None, neighbour_bodies: object | None,
                    neighbour_reach: object | None, neighbour_headings: object | None,
                    count: int) -> BodyPoses | None:
        """The body poses of a planar robot's body rows (.bodies), or None
        when this robot is not planar or they were not given."""
        if own_body is None or neighbour_bodies is None or heading is None or self.own_offset <= 0:
            return None
        others = np.asarray(neighbour_bodies, dtype=float).reshape(count, -1)[:, :2]
        reach = None if neighbour_reach is None else np.asarray(neighbour_reach, dtype=float).reshape(count)
        theirs = None if neighbour_headings is None else np.asarray(neighbour_headings, dtype=float).reshape(count)
        if not (np.isfinite(others).all() and math.isfinite(heading)
                and all(x is None or np.isfinite(x).all() for x in (reach, theirs))):
            raise ConvoyInputError('neighbour bodies, their reach and headings and the heading must be finite')
        own = np.asarray(own_body, dtype=float).reshape(-1)[:2]
        return BodyPoses(own[None, :], np.array([heading]), others, reach, theirs)

    def _steering_at(self, heading: float | None, turn_rate: float) -> Steering | None:
        """This robot's steering state at ``heading`` (rad), the target
        turning at ``turn_rate`` (rad/s); None unless car-like."""
        steering = self._steering
        if steering is not None:
            if heading is None or not math.isfinite(heading):
                raise ConvoyInputError(f'a car-like robot needs a finite heading (rad), got {heading!r}')
            if not math.isfinite(turn_rate):
                raise ConvoyInputError(f'the target turn rate must be finite (rad/s), got {turn_rate!r}')
            steering.headings[0] = heading
            steering.turn_rates = np.array([float(turn_rate)])
        return steering
