"""The per-robot QP controller: rows, nominal velocity, solve, check, fallback.

Each step, for every robot of a batch (one robot in a node, every robot of
every run in the simulator):

1. the rows (:mod:`.rows`) and the nominal velocity the QP stays closest to
   (v_hat; with the standoff formulation's centring and spreading terms);
2. for batches of ``RELAXATION_MIN_BATCH`` or more, the closed-form optimum of
   the target-and-box relaxation (:mod:`.relaxation`), exact where it
   satisfies every row; the rest go to the solver (:mod:`.solvers`);
3. every answer is checked against every row, the box and delta >= 0;
4. a robot whose QP failed or whose answer fails the check gets the fallback
   command (:mod:`.fallback`), flagged with its reason;
5. a car-like robot whose answer its base cannot execute solves again with
   its steering rows (:mod:`.steering`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ..errors import ConvoyInputError, ConvoyParamError
from ..geometry import Arena, Obstacle
from ..params import ConvoyParams, body_problems, validate
from ..profiling import STEP, timed
from ..vocabulary import (
    KIND_MOVING,
    KIND_STANDING,
    KIND_STEERED,
    ROW_NEIGHBOUR,
    ROW_OBSTACLE,
    ROW_STATIC,
    ROW_STEERING,
    ROW_TARGET,
    QpSolver,
)
from .backing_out import backing_out_references, watch
from .bodies import BodyPoses, bodies_let_closer, slid_along_contacts, with_body_rows
from .detour import detoured_nominal, standing_rows
from .fallback import FallbackRule, fallback_command, hard_violation
from .lift import lift
from .liveness import DEFAULT as DEFAULT_LIVENESS
from .liveness import LivenessSettings
from .one_robot import one_robot_rows
from .relaxation import target_and_box_optimum
from .rows import (
    BodyOffsets,
    ConstraintSet,
    RowBatch,
    build_rows,
    constraint_set,
)
from .solvers import FEASIBILITY_TOL, INFINITY, SOLVED, DenseSolver, OsqpWorkspace
from .standoff import standoff_radii, working_radii
from .steering import (
    TURN_SPEED_RATIO,
    Steering,
    TrackingInput,
    ring_slot_bearings,
    steering_rows,
    tracking_reference,
)
from .surroundings import Surroundings
from .way_round import DetourMemory, thing_of

# The closed-form relaxation is vectorized: it pays for batches of this many
# robots (the simulator), and always in front of OSQP. A lone robot's QP goes
# straight to DAQP, which is cheaper than the relaxation's array work.
RELAXATION_MIN_BATCH = 4
_COOPERATING = (KIND_MOVING, KIND_STEERED)


@dataclass
class FleetStep:
    """Outcome of one control step of a batch of B robots (arrays over the batch).

    u (B, n) m/s, always finite and within the box; slack (B,); fallback (B,)
    bool; status: 'solved' or why the QP failed, per robot; reasons: the
    fallback rule per robot, as said in the diagnostics (empty when none);
    rules: the same as :class:`~.fallback.FallbackRule` (None when none); min_barrier (B,) m;
    max_violation (B,) m/s (0 when every constraint holds); iterations (B,)
    (0 when a closed-form relaxation was exact); rows: the QP rows.
    """

    u: np.ndarray
    slack: np.ndarray
    fallback: np.ndarray
    status: list[str]
    reasons: list[str]
    min_barrier: np.ndarray
    max_violation: np.ndarray
    iterations: np.ndarray
    rows: RowBatch
    solve_time_s: float
    rules: list[FallbackRule | None] = field(default_factory=list)

    def __post_init__(self) -> None:
        if not self.rules:
            self.rules = [None] * len(self.status)


def _check_finite(named: dict[str, np.ndarray | None]) -> None:
    """Raise ConvoyInputError naming the first input with NaN or infinity."""
    for what, values in named.items():
        if values is not None and not np.isfinite(values).all():
            raise ConvoyInputError(f'{what}: contains NaN or infinity')


class FleetController:
    """The QP controller of any number of robots sharing parameters.

    Each robot's QP is independent (decentralized: it uses only what that
    robot sees); batching them only shares the array work. The simulator
    steps every robot in one call; :class:`ConvoyController` is a batch of one.
    The robots share the obstacles and the arena, or, with ``groups``, each
    robot has its group's (:mod:`.surroundings`: the simulator's runs side by side).
    """

    def __init__(self, params: ConvoyParams, obstacles: Sequence[Obstacle] = (),
                 fleet_size: int = 3, body_offset: float = 0.0, arena: Arena | None = None,
                 liveness: LivenessSettings = DEFAULT_LIVENESS,
                 groups: Sequence[tuple[Sequence[Obstacle], Arena | None]] | None = None) -> None:
        """``fleet_size`` (N) sets the standoff radius when it is derived;
        ``body_offset`` (m) is the largest distance of a controlled point from
        its robot's body in the fleet (the NID look-ahead when there is a
        planar robot): the paper's Assumption 3 is checked with the inflated
        radius r + 2 offset. Raises ConvoyParamError if it does not hold.
        ``arena``: walls every body stays inside (one hard row per wall).
        ``liveness``: the settings of the standoff formulation's liveness
        parts (:mod:`.liveness`). ``groups``: in place of ``obstacles`` and
        ``arena``, those of each group of robots (:meth:`step`'s ``groups``
        says each robot's)."""
        self.params = validate(params)
        self.liveness = liveness
        problems = body_problems(self.params, body_offset)
        if problems:
            raise ConvoyParamError(problems)
        self.fleet_size = int(fleet_size)
        self.body_offset = float(body_offset)
        self.standoff_radius, self.keepout_radius = standoff_radii(self.params, self.fleet_size, self.body_offset)
        if groups is not None and (obstacles or arena is not None):
            raise ConvoyInputError('FleetController: give the obstacles and the arena, or groups of them, not both')
        self.obstacles = tuple(obstacles)
        self.arena = arena
        self.surroundings = Surroundings.of(params.dimension, [(self.obstacles, arena)] if groups is None
                                            else [(tuple(o), a) for o, a in groups])
        n = params.dimension
        self._dense = DenseSolver(np.concatenate([np.full(n, 2.0), [2.0 * params.slack_weight]]),
                                  np.concatenate([np.full(n, -params.input_limit), [0.0]]),
                                  np.concatenate([np.full(n, params.input_limit), [INFINITY]]))
        self._workspaces: dict[int, OsqpWorkspace] = {}
        self._daqp = params.qp_solver == QpSolver.DAQP
        self._linear = np.zeros(n + 1)  # the QP's linear term -2 nominal, 0 (for the slack)
        self._linear_u = self._linear[:-1]
        # By slot: what each robot's detour follows, carried from one step to the next.
        self._detours = DetourMemory(params.control_period_s, liveness.way_round, liveness.wavefront)
        self._radii: dict[int, tuple[float, float]] = {}  # working count -> (rho, rho_min), one robot

    def nominal_velocity(self, rows: RowBatch, positions: np.ndarray, others: np.ndarray,
                         kinds: np.ndarray, target: np.ndarray, velocity_estimates: np.ndarray,
                         centroid: np.ndarray | None, rho: np.ndarray | None = None,
                         slots: Sequence[int] | np.ndarray | None = None,
                         memory: DetourMemory | None = None, other_velocities: np.ndarray | None = None
                         ) -> tuple[np.ndarray, np.ndarray | None, DetourMemory]:
        """(u_nom (B, n) m/s, the target rows' relaxation (B,) m/s or None,
        the detour memory for the next step): the velocity each robot's QP
        stays closest to, v_hat (faithful), or with the standoff
        formulation's liveness terms (:mod:`.liveness`: centring, spreading,
        boundary following, lift; rho (B,) m: each robot's standoff radius,
        default the fleet's). The relaxation is to be added to the upper
        bounds of the (slacked) target rows of a robot held in a notch or a
        gap (.detour); ``memory``: what each robot (``slots``, as
        :meth:`step`'s) followed at the last step (default none);
        ``other_velocities`` as :meth:`step`'s (a car pair's other robot
        measured standing still is gone round as something that stands). Neither
        ``rows`` nor ``memory`` is changed."""
        memory = self._detours.empty() if memory is None else memory
        if not self.params.standoff:
            return velocity_estimates, None, memory
        if centroid is None:  # this robot and the moving robots it knows of
            moving = ((kinds == KIND_MOVING) | (kinds == KIND_STEERED)).astype(float)
            seen = moving @ others if others.ndim == 2 else np.einsum('bk,bkn->bn', moving, others)
            centroid = (positions + seen) / (1.0 + moving.sum(axis=1))[:, None]
        # Centring: the tangential part of this pull spreads the robots
        # around the sphere until the centroid sits on the target.
        nominal = velocity_estimates - self.params.centring_gain * (centroid - target)
        relaxation = None
        if self.params.spreading_gain:
            nominal = nominal + self._spreading(rows, kinds, len(nominal))
        if self.params.detour_gain:
            # Around what stands in the way to the sphere (.detour), the target
            # row loosened for a robot held in a notch or a gap (rows in place).
            speed = self.params.detour_gain * self.params.input_limit
            nominal, along, memory = detoured_nominal(rows, positions, target, nominal, velocity_estimates,
                                                      self.standoff_radius if rho is None else rho,
                                                      self.params.collision_radius, speed,
                                                      standing_rows(rows, kinds, other_velocities,
                                                                    self.liveness.way_round.still_mps),
                                                      memory, None if slots is None else list(slots), self.liveness)
            if along.any():
                count, n = rows.count, self.params.dimension
                demanded = np.einsum('ij,ij->i', rows.matrix[:count, :n], velocity_estimates) - rows.upper[:count]
                relaxation = along * (np.maximum(demanded, 0.0) + speed)
        if self.params.dimension == 3 and self.params.spreading_gain:
            # A flat fleet stays flat: lift it out of its plane (.lift).
            counted = (kinds == KIND_MOVING) | (kinds == KIND_STEERED)
            nominal = nominal + lift(positions, others, np.broadcast_to(counted, (len(positions), counted.shape[-1])),
                                     target, self.params.spreading_gain * self.params.input_limit, self.liveness.lift)
        # Bodies in contact slide along it, as points do along a point row (.bodies).
        return slid_along_contacts(self.params, rows, nominal), relaxation, memory

    def _spreading(self, rows: RowBatch, kinds: np.ndarray, count: int) -> np.ndarray:
        """(B, n) m/s: a push away from cooperating neighbours inside R (cars
        included: their pairs are static-kind rows), fading to 0 at R. On the
        sphere it spreads the robots evenly (a good hull in 3D, where a ring
        also centres but has no interior)."""
        big_r = self.params.sensing_radius
        pairs = np.flatnonzero(rows.kind == ROW_NEIGHBOUR)
        steered = np.flatnonzero(rows.kind == ROW_STATIC)
        if len(steered):
            steered = steered[kinds[rows.owner[steered], rows.index[steered]] == KIND_STEERED]
            pairs = np.concatenate([pairs, steered])
        radius = self.params.collision_radius if rows.radius is None else rows.radius[pairs]
        weights = (big_r - (rows.barrier[pairs] + radius)) / big_r
        push = np.zeros((count, self.params.dimension))
        np.add.at(push, rows.owner[pairs], -weights[:, None] * rows.matrix[pairs, :-1])
        return self.params.spreading_gain * self.params.input_limit * push

    @timed(STEP)
    def step(self, positions: np.ndarray, others: np.ndarray, kinds: np.ndarray, target: np.ndarray,
             velocity_estimates: np.ndarray, centroid: np.ndarray | None = None,
             slots: Sequence[int] | np.ndarray | None = None, check_inputs: bool = True,
             body: BodyOffsets | None = None, other_velocities: np.ndarray | None = None,
             steering: Steering | None = None, bodies: BodyPoses | None = None,
             groups: np.ndarray | None = None) -> FleetStep:
        """Solve B robots' QPs.

        positions (B, n) controlled points, m; others (K, n) m and kinds (B, K)
        (:class:`NeighbourKind`): who each robot sees; target (n,) m;
        velocity_estimates (B, n) m/s; centroid (n,) or (B, n) m, the working
        fleet's centroid for the standoff formulation (default per robot:
        itself and the moving robots it sees); slots: a stable id per robot
        for the 'osqp' solver's warm start (default 0..B-1); body: the
        controlled points' offsets from the bodies (default 0: the points
        are the bodies); steering: the car-like robots of the batch (their
        ``directions`` are updated in place; standoff formulation only);
        bodies: where the bodies are, for the planar robots' body rows
        (.bodies); groups: (B,) each robot's group of obstacles and walls
        (the constructor's ``groups``; default all the one group 0). Raises
        ConvoyInputError on NaN or infinity (``check_inputs=False``: the
        caller has checked).
        """
        if check_inputs:
            _check_finite({'positions': positions, 'other robots': others, 'target': target,
                           'velocity estimates': velocity_estimates, 'fleet centroid': centroid})
        standoff = self._working_radii(kinds)
        rho = None if standoff is None else standoff[0]
        rows = self._rows(positions, others, kinds, target, velocity_estimates, standoff, body, other_velocities,
                          bodies, groups)
        nominal, relaxation, self._detours = self.nominal_velocity(rows, positions, others, kinds, target,
                                                                   velocity_estimates, centroid, rho, slots,
                                                                   self._detours, other_velocities)
        count = rows.count
        if relaxation is not None:  # the liveness terms' one change to a row: the slacked target rows
            rows.upper[:count] += relaxation
        started = time.perf_counter()
        if count == 1 and self._daqp:
            result, failed = self._solve_alone(rows, nominal[0])
        else:
            result, failed = self._solve_batch(rows, nominal, slots)
        for robot in failed:
            self._fall_back(result, robot, velocity_estimates[robot], nominal[robot])
        if steering is not None and len(steering.robots) and rho is not None:
            # The paper's formulation stays as written: its car-like robots
            # get the NID's command clipped to what they can execute.
            self._steer(result, steering, self._tracking_input(steering, positions, others, kinds, target,
                                                               velocity_estimates, centroid, rho, groups),
                        velocity_estimates, self._detouring(steering, nominal, kinds, slots))
        result.solve_time_s = time.perf_counter() - started
        if count > 1:
            np.minimum.at(result.min_barrier, rows.owner, rows.barrier)  # head rows have inf
        return result

    def _solve_batch(self, rows: RowBatch, nominal: np.ndarray,
                     slots: Sequence[int] | np.ndarray | None) -> tuple[FleetStep, list[int]]:
        """A batch's QPs: the closed-form relaxation first where it pays, the
        solver for the rest. (result, the robots whose QP failed)."""
        params, count = self.params, rows.count
        if count >= RELAXATION_MIN_BATCH or params.qp_solver == QpSolver.OSQP:
            # The relaxation with only the target row and the box, in closed
            # form (exact): if it satisfies every other row it is the optimum.
            u, slack = target_and_box_optimum(rows.matrix[:count, :params.dimension], rows.upper[:count],
                                              nominal, params.input_limit, params.slack_weight)
            pending = ~self._feasible(rows, u, slack)
        else:
            u, slack = np.zeros_like(nominal), np.zeros(count)
            pending = np.ones(count, dtype=bool)
        result = FleetStep(u, slack, np.zeros(count, dtype=bool), [SOLVED] * count, [''] * count,
                           np.full(count, math.inf), np.zeros(count), np.zeros(count, dtype=int), rows, 0.0)
        return result, self._solve_pending(result, pending, nominal, slots).nonzero()[0].tolist()

    def _solve_alone(self, rows: RowBatch, nominal: np.ndarray) -> tuple[FleetStep, list[int]]:
        """A batch of one (a node's QP) straight to DAQP: the batch's
        bookkeeping would cost more than the solve. (result, [0] if it failed else [])."""
        n = self.params.dimension
        z, status, iterations = self._solve_one(rows.matrix, rows.upper, nominal, 0)
        if z is None:
            z, ok = np.zeros(n + 1), False
        else:  # _solve_one leaves the box and delta >= 0 exact: the rows remain
            ok = self._rows_hold(rows, z)
        result = FleetStep(z[None, :n], z[n:], np.zeros(1, dtype=bool), [status], [''],
                           np.array([min(rows.barrier.tolist())]), np.zeros(1), np.array([iterations]), rows, 0.0)
        return result, [] if ok else [0]

    def _rows(self, positions: np.ndarray, others: np.ndarray, kinds: np.ndarray, target: np.ndarray,
              velocity_estimates: np.ndarray, standoff: tuple[np.ndarray, np.ndarray] | None,
              body: BodyOffsets | None, other_velocities: np.ndarray | None,
              bodies: BodyPoses | None = None, groups: np.ndarray | None = None) -> RowBatch:
        """The batch's rows; one robot's (a node's: one group) by the one-robot
        builder; with ``bodies``, the planar robots' body rows (.bodies)."""
        if len(positions) > 1 or others.ndim == 3 or self.surroundings.groups > 1:
            rows = build_rows(self.params, positions, others, kinds, target, velocity_estimates,
                              self.surroundings, standoff, body, other_velocities, groups)
        else:
            if body is not None and body.others.ndim == 2:
                body = BodyOffsets(body.own, body.others[0])
            if other_velocities is not None:
                other_velocities = other_velocities.reshape(others.shape)
            rows = one_robot_rows(self.params, positions[0], others, kinds[0], target.reshape(-1),
                                  velocity_estimates[0], self.surroundings,
                                  None if standoff is None else (float(standoff[0][0]), float(standoff[1][0])), body,
                                  other_velocities)
        return with_body_rows(self.params, rows, body, bodies, kinds, other_velocities, self.surroundings)

    def _working_radii(self, kinds: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """(rho, rho_min) (B,) m of the standoff formulation for the robots each
        robot counts as working (itself and its cooperating neighbours), at
        most the fleet's size; None for the paper's formulation."""
        if not self.params.standoff:
            return None
        if len(kinds) == 1:  # one robot (a node): counted in Python
            count = min(1 + sum(1 for kind in kinds[0].tolist() if kind in _COOPERATING), self.fleet_size)
            if count not in self._radii:  # (they depend on the count only)
                self._radii[count] = standoff_radii(self.params, count, self.body_offset)
            return np.array([self._radii[count][0]]), np.array([self._radii[count][1]])
        working = 1 + ((kinds == KIND_MOVING) | (kinds == KIND_STEERED)).sum(axis=1)
        return working_radii(self.params, np.minimum(working, self.fleet_size), self.body_offset)

    def _solve_pending(self, result: FleetStep, pending: np.ndarray, nominal: np.ndarray,
                       slots: Sequence[int] | np.ndarray | None) -> np.ndarray:
        """Solve the QPs the relaxation did not settle, in place; (B,) bool of
        the robots whose QP failed or whose answer fails the check."""
        rows, n = result.rows, self.params.dimension
        solved_by_solver = []
        for robot in np.flatnonzero(pending).tolist():
            chosen = rows.select(robot) if rows.count > 1 else slice(None)
            z, result.status[robot], result.iterations[robot] = self._solve_one(
                rows.matrix[chosen], rows.upper[chosen], nominal[robot],
                robot if slots is None else int(slots[robot]))
            if z is not None:
                result.u[robot], result.slack[robot] = z[:n], z[n]
                solved_by_solver.append(robot)
        if solved_by_solver:
            return pending & ~self._feasible(rows, result.u, result.slack)
        return pending

    def _tracking_input(self, steering: Steering, positions: np.ndarray, others: np.ndarray, kinds: np.ndarray,
                        target: np.ndarray, velocity_estimates: np.ndarray, centroid: np.ndarray | None,
                        rho: np.ndarray, groups: np.ndarray | None) -> TrackingInput:
        cars = steering.robots
        targets = np.broadcast_to(target, positions.shape)[cars]
        errors = np.zeros_like(targets)
        if centroid is not None:
            errors = np.broadcast_to(centroid, positions.shape)[cars] - targets
        slots = None
        if steering.cars_only is not None and steering.cars_only.any():
            # A fleet of cars alone: each car's place among the cars it sees working.
            seen = np.broadcast_to(others, (len(positions),) + others.shape[-2:])[cars]
            slots = np.where(steering.cars_only, ring_slot_bearings(positions[cars], targets, seen,
                                                                    np.isin(kinds[cars], _COOPERATING)), np.nan)
        return TrackingInput(positions[cars], targets, velocity_estimates[cars], errors, rho[cars],
                             self.surroundings.walls, None if groups is None else np.asarray(groups)[cars], slots)

    def _detouring(self, steering: Steering, nominal: np.ndarray, kinds: np.ndarray,
                   slots: Sequence[int] | np.ndarray | None) -> np.ndarray | None:
        """(S, n) m/s: the nominal velocity of each car going round something
        that stands for good in its way this step (.detour: a post, or a robot
        seen standing; not a car measured slow, which moves on), NaN rows for
        the others; or None."""
        followed = self._detours.followed
        if not followed:
            return None
        ids = steering.robots if slots is None else np.asarray(slots)[steering.robots]
        going_round = np.zeros(len(ids), dtype=bool)
        for s, (robot, slot) in enumerate(zip(steering.robots.tolist(), ids.tolist(), strict=True)):
            thing = followed.get(int(slot))
            if thing is not None:
                row_kind, index = thing_of(thing.thing)
                going_round[s] = row_kind == ROW_OBSTACLE or (row_kind == ROW_STATIC
                                                              and kinds[robot, index] == KIND_STANDING)
        if not going_round.any():
            return None
        return np.where(going_round[:, None], nominal[steering.robots], np.nan)

    def _steer(self, result: FleetStep, steering: Steering, given: TrackingInput,
               velocity_estimates: np.ndarray, detours: np.ndarray | None = None) -> None:
        """Car-like robots: the barrier-filtered command of the tracking law
        (:mod:`.steering`), in place of their QP answer. When the nappe the
        law drives in leaves no safe command and the car may reverse, the
        other nappe is tried before the fallback (a car cannot step aside).
        ``detours``: the velocities of the cars going round what stands
        (:meth:`_detouring`), which their laws follow; a car its filter has
        held still backs out instead (.backing_out)."""
        n = self.params.dimension
        laws = tracking_reference(steering, given, self.params.lookahead, self.params.input_limit, detours)
        references, stalls = laws, steering.stalls
        if stalls is not None and stalls.left.any():  # cars backing out of a standstill (.backing_out)
            backing = stalls.left > 0
            references = laws.copy()
            references[backing, :2], steering.directions[backing] = backing_out_references(
                stalls.take(backing), steering.headings[backing], steering.slope[backing], self.params.lookahead,
                self.params.input_limit, TURN_SPEED_RATIO)
        for s, robot in enumerate(steering.robots.tolist()):
            base = constraint_set(result.rows, robot)
            direction = float(steering.directions[s])
            tries = (direction, -direction) if steering.can_reverse[s] else (direction,)
            for attempt in tries:
                constraints = self._nappe_rows(base, float(steering.headings[s]), float(steering.slope[s]), attempt)
                z, status, iterations = self._dense.solve(np.append(-2.0 * references[s], 0.0),
                                                          constraints.matrix, constraints.upper)
                result.iterations[robot] += iterations
                if z is not None and hard_violation(constraints, self.params, z[:n], 0.0) <= FEASIBILITY_TOL:
                    self._steered(result, robot, z[:n])
                    steering.directions[s] = attempt
                    break
            else:
                result.status[robot] = f'steering QP: {status}' if z is None else 'steering QP: constraint check failed'
                self._fall_back(result, robot, velocity_estimates[robot], references[s],
                                self._nappe_rows(base, float(steering.headings[s]), float(steering.slope[s]),
                                                 direction))
        if stalls is not None:
            watch(stalls, given.points[:, :2], laws[:, :2], result.u[steering.robots, :2], steering.headings,
                  steering.directions, steering.can_reverse, self.params.control_period_s, self.liveness.way_round,
                  self.liveness.backing_out)

    @staticmethod
    def _nappe_rows(base: ConstraintSet, heading: float, slope: float, direction: float) -> ConstraintSet:
        """A car's safety filter: every hard row (no target row: the tracking
        law does the approach) and the two rows of one nappe of its cone."""
        hard = base.kind != ROW_TARGET
        cone = steering_rows(heading, slope, direction, base.matrix.shape[1] - 1)
        return ConstraintSet(np.vstack([base.matrix[hard], cone]), np.concatenate([base.upper[hard], np.zeros(2)]),
                             np.concatenate([base.kind[hard], np.full(2, ROW_STEERING, dtype=np.int8)]),
                             np.concatenate([base.index[hard], np.full(2, -1)]),
                             measured_upper=None if base.measured_upper is None
                             else np.concatenate([base.measured_upper[hard], np.full(2, math.nan)]),
                             body_matrix=base.body_matrix, body_upper=base.body_upper, body_index=base.body_index)

    def _steered(self, result: FleetStep, robot: int, u: np.ndarray) -> None:
        """A car's filtered command in place of its QP answer (the slack is
        what the target row would need)."""
        n = self.params.dimension
        result.u[robot] = np.clip(u, -self.params.input_limit, self.params.input_limit)
        target = result.rows.select(robot)[0]
        result.slack[robot] = max(0.0, float(result.rows.matrix[target, :n] @ result.u[robot]
                                             - result.rows.upper[target]))
        result.fallback[robot], result.reasons[robot], result.status[robot] = False, '', SOLVED
        result.rules[robot] = None
        result.max_violation[robot] = 0.0

    def _fall_back(self, result: FleetStep, robot: int, velocity_estimate: np.ndarray,
                   nominal: np.ndarray, constraints: ConstraintSet | None = None) -> None:
        """Replace one robot's answer by the fallback command, in place."""
        params, rows, n = self.params, result.rows, self.params.dimension
        if result.status[robot] == SOLVED:  # solved, yet the final check on (u, slack) failed
            result.status[robot] = 'constraint check failed'
        if constraints is None:
            constraints = constraint_set(rows, robot)
        u_fb, rule = fallback_command(constraints, params, velocity_estimate, nominal)
        # The slack that makes the target row hold for the fallback command.
        slack_fb = max(0.0, float(rows.matrix[robot, :n] @ u_fb - rows.upper[robot]))
        result.u[robot], result.slack[robot] = u_fb, slack_fb
        result.fallback[robot] = True
        result.reasons[robot] = f'QP {result.status[robot]}; {rule.value}'
        if not rule.keeps_bodies:
            closer = bodies_let_closer(constraints, u_fb)
            if closer:
                result.reasons[robot] += f' (body rows let closer: neighbours {closer})'
        result.rules[robot] = rule
        result.max_violation[robot] = hard_violation(constraints, params, u_fb, slack_fb)

    def _feasible(self, rows: RowBatch, u: np.ndarray, slack: np.ndarray) -> np.ndarray:
        """(B,) bool: every row, the box and delta >= 0 hold (to FEASIBILITY_TOL)."""
        n = self.params.dimension
        zeta = self.params.input_limit
        if rows.count == 1:  # the same test, without the per-owner bookkeeping
            values = u[0].tolist()
            return np.array([slack[0] >= 0 and max(map(abs, values)) <= zeta * (1 + FEASIBILITY_TOL)
                             and self._rows_hold(rows, np.append(u[0], slack[0]))])
        residual = (np.einsum('ij,ij->i', rows.matrix[:, :n], u[rows.owner]) + rows.matrix[:, n] * slack[rows.owner]
                    - rows.upper)
        bad = residual > FEASIBILITY_TOL * np.maximum(1.0, np.abs(rows.upper))
        ok = np.bincount(rows.owner[bad], minlength=rows.count) == 0
        return ok & (np.abs(u).max(axis=1) <= zeta * (1 + FEASIBILITY_TOL)) & (slack >= 0)

    @staticmethod
    def _rows_hold(rows: RowBatch, z: np.ndarray) -> bool:
        """One robot's rows M z <= upper to FEASIBILITY_TOL (scaled by max(1, |upper|)); a NaN fails."""
        residual = rows.matrix @ z - rows.upper  # the slack's column is only the target row's
        return (all(value <= FEASIBILITY_TOL for value in residual.tolist())
                or bool((residual <= FEASIBILITY_TOL * np.maximum(1.0, np.abs(rows.upper))).all()))

    def _solve_one(self, matrix: np.ndarray, upper: np.ndarray, nominal: np.ndarray,
                   slot: int) -> tuple[np.ndarray | None, str, int]:
        if not self._daqp:
            workspace = self._workspaces.get(slot)
            if workspace is None:
                workspace = self._workspaces[slot] = OsqpWorkspace(self.params, max(8, len(upper)))
            z, status, iterations = workspace.solve(matrix, upper, nominal)
        else:
            np.multiply(nominal, -2.0, out=self._linear_u)  # DAQP does not keep it
            z, status, iterations = self._dense.solve(self._linear, matrix, upper)
        if z is not None:  # bounds hold up to rounding: make them exact
            zeta, values = self.params.input_limit, z.tolist()
            if values[-1] < 0.0 or max(map(abs, values[:-1])) > zeta:
                z[:] = [min(max(c, -zeta), zeta) for c in values[:-1]] + [max(values[-1], 0.0)]
        return z, status, iterations
