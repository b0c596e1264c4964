"""What a robot does when its QP has no usable answer.

In order of preference (each documented in the result's reason):

1. ``u = v_hat`` if it satisfies every hard constraint (collisions,
   obstacles, keep-out) and the box: the paper's own feasible point (Remark
   re_feasibility), it moves with the target;
2. otherwise (no u satisfies every barrier: the robot is squeezed) the same
   QP with the target keep-out softened and every collision barrier kept;
   if that is infeasible too and the neighbours' velocities are measured,
   the same with each moving neighbour's barrier taken in full against
   its measured velocity instead of shared around v_hat (a neighbour held
   by a wreck does not move at v_hat, and the shared row then asks this
   robot to flee from a robot that stands); if that is infeasible too, the
   keep-out and the moving neighbours softened, every barrier to a standing
   thing and every body row (.bodies) kept (a moving neighbour keeps the
   pair from its side too); then, for a planar robot, every barrier
   softened but those on its body (the body rows, obstacles, walls), each
   held at no closer (u = 0 satisfies them: this stage always answers);
   and only then the least-violation command: every barrier softened, a
   body row weighted most, a collision 100 times more than the keep-out;
3. if that solve fails, move away from the violated barriers: the sum of their
   outward unit normals, scaled so that |u|_inf = zeta (not for a car-like
   robot: it cannot move sideways);
4. otherwise (the normals cancel) stop: u = 0.

A car-like robot's steering rows are never softened: they say what the
base can execute, and u = 0 satisfies them.

The command is always finite and within the box.
"""

from __future__ import annotations

from enum import Enum

import numpy as np

from ..params import ConvoyParams
from ..vocabulary import ROW_ARENA, ROW_BODY, ROW_KEEPOUT, ROW_NEIGHBOUR, ROW_OBSTACLE, ROW_STEERING, RowKind
from .rows import ConstraintSet
from .solvers import FEASIBILITY_TOL, INFINITY, DenseSolver

# Weights of the softened barriers in the least-violation fallback: a robot
# would rather enter the target's keep-out than hit another robot or an obstacle.
RELAXED_WEIGHTS = {RowKind.KEEPOUT: 10.0, RowKind.NEIGHBOUR: 1e3, RowKind.STATIC: 1e3, RowKind.OBSTACLE: 1e3,
                   RowKind.ARENA: 1e3, RowKind.BODY: 1e5}


class FallbackRule(Enum):
    """Which rule of the fallback chain (module docstring) gave the command; its value is said in the diagnostics."""

    MOVE_WITH_TARGET = 'moving with the target estimate (u = v_hat)'
    KEEPOUT_SOFTENED = 'keep-out softened, collision barriers kept'
    PAIRS_IN_FULL = ("keep-out softened, collision barriers kept, moving neighbours' in full against their "
                     'measured velocities')
    MOVING_SOFTENED = 'keep-out and moving neighbours softened, barriers to standing things kept, body rows kept'
    BODIES_KEPT = 'every barrier softened but those on the body (bodies, obstacles, walls), held at no closer'
    LEAST_VIOLATION = 'least-violation QP (every barrier softened, collisions weighted most)'
    AWAY_FROM_VIOLATED = 'moving away from violated barriers'
    STOPPED = 'stopped (violated barriers cancel out)'

    @property
    def keeps_every_barrier(self) -> bool:
        """Whether the command satisfies every collision barrier (only the keep-out may yield)."""
        return self in (FallbackRule.MOVE_WITH_TARGET, FallbackRule.KEEPOUT_SOFTENED, FallbackRule.PAIRS_IN_FULL)

    @property
    def keeps_bodies(self) -> bool:
        """Whether the command satisfies every body row (bodies r apart), by construction."""
        return self.keeps_every_barrier or self in (FallbackRule.MOVING_SOFTENED, FallbackRule.BODIES_KEPT)


_STAGE_RULES = {1: FallbackRule.KEEPOUT_SOFTENED, 2: FallbackRule.PAIRS_IN_FULL, 3: FallbackRule.MOVING_SOFTENED,
                4: FallbackRule.BODIES_KEPT, 5: FallbackRule.LEAST_VIOLATION}
_WEIGHT_OF_KIND = np.array([RELAXED_WEIGHTS.get(kind, 0.0) for kind in RowKind])


def hard_violation(constraints: ConstraintSet, params: ConvoyParams,
                   u: np.ndarray, slack: float) -> float:
    """Largest violation (>= 0) of every constraint, box and slack sign included."""
    z = np.concatenate([u, [slack]])
    residual = constraints.matrix @ z - constraints.upper
    scale = np.maximum(1.0, np.abs(constraints.upper))
    worst = float(np.max(residual / scale, initial=0.0))
    box = float(np.max(np.abs(u)) - params.input_limit) / max(1.0, params.input_limit)
    return max(worst, box, -slack, 0.0)


def least_violation_command(constraints: ConstraintSet, params: ConvoyParams,
                            nominal: np.ndarray) -> tuple[np.ndarray, FallbackRule] | None:
    """When no u satisfies every barrier, in order of preference:

    1. keep every collision barrier (robots, obstacles) hard and soften only
       the target keep-out: min |u - nominal|^2 + w s^2, s >= 0;
    2. the same with the moving neighbours' rows in full against their
       measured velocities (``ConstraintSet.measured_upper``), every
       barrier still hard;
    3. soften the keep-out and the moving neighbours' rows (in full, when
       measured), keep the barriers to standing things (obstacles, broken
       robots, walls) and every body row (.bodies) hard: a moving neighbour
       keeps the pair from its side too, a standing thing does not; u = 0
       satisfies every standing barrier that holds;
    4. (a planar robot) soften every barrier but those on its body: the
       body rows, the obstacles' and the walls', each asking at most that
       the body come no closer (its bound raised to 0 where it asked for a
       recovery): u = 0 satisfies them whenever the others stand or
       cooperate, even for bodies that a lag or the discretization brought
       inside r, so this stage always has a command;
    5. soften every barrier: min |u - nominal|^2 + sum_k w_k s_k^2 subject to
       G_k u <= h_k + s_k, a body row weighted most, a collision 100 times
       the keep-out.

    All keep |u|_inf <= zeta. (u, which one) or None if the solver fails
    (then the simpler rules apply).
    """
    n = params.dimension
    zeta = params.input_limit
    hard = np.flatnonzero(constraints.hard)
    if not len(hard):
        return None
    own = len(hard)  # the set's own rows; the body rows kept aside follow (from stage 3 on)
    matrix, upper, kinds, in_full = _with_bodies_aside(constraints, hard)
    moving = (kinds == ROW_KEEPOUT) | (kinds == ROW_NEIGHBOUR)
    # What keeps a planar robot's body off the others and off what stands (its point rows aside).
    bodily = (kinds == ROW_BODY) | (kinds == ROW_OBSTACLE) | (kinds == ROW_ARENA)
    planar = constraints.body_matrix is not None
    everything = np.arange(len(kinds))
    stages = ((1, kinds == ROW_KEEPOUT, upper, everything[:own]), (2, kinds == ROW_KEEPOUT, in_full, everything[:own]),
              (3, moving, upper if in_full is None else in_full, everything),
              (4, ~bodily & (kinds != ROW_STEERING), np.where(bodily, np.maximum(upper, 0.0), upper), everything),
              (5, kinds != ROW_STEERING, upper, everything))
    for stage, softened_all, bounds, used in stages:
        softened = softened_all[used]
        if bounds is None or (not softened.any() and stage not in (2, 4)) or (stage == 3 and softened.all()) \
                or (stage == 4 and not planar):
            continue  # no measured velocities to take in full, nothing to soften, or a later stage anyway
        soft = used[softened]
        z = _softened_solve(matrix[:, :n], bounds, soft, used[~softened], _WEIGHT_OF_KIND[kinds[soft]], nominal, zeta)
        if z is not None:
            return np.clip(z[:n], -zeta, zeta), _STAGE_RULES[stage]
    return None


def _softened_solve(matrix: np.ndarray, bounds: np.ndarray, soft: np.ndarray, kept: np.ndarray,
                    weights: np.ndarray, nominal: np.ndarray, zeta: float) -> np.ndarray | None:
    """min |u - nominal|^2 + sum_k w_k s_k^2 over (u, s): the ``soft`` rows
    G_k u <= h_k + s_k (s >= 0), the ``kept`` rows hard, |u|_inf <= zeta.
    z = [u, s], or None if the solver fails."""
    n, m = matrix.shape[1], len(soft)
    rows = np.zeros((m + len(kept), n + m))
    rows[:m, :n] = matrix[soft]
    rows[:m, n:] = -np.eye(m)
    rows[m:, :n] = matrix[kept]
    z, _, _ = DenseSolver.once(np.concatenate([np.full(n, 2.0), 2.0 * weights]),
                               np.concatenate([-2.0 * nominal, np.zeros(m)]), rows,
                               np.concatenate([bounds[soft], bounds[kept]]),
                               np.concatenate([np.full(n, -zeta), np.zeros(m)]),
                               np.concatenate([np.full(n, zeta), np.full(m, INFINITY)]))
    return z


def _with_bodies_aside(constraints: ConstraintSet, hard: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """(matrix, upper, kinds, upper in full or None) of the hard rows, the
    body rows kept aside appended (kind BODY)."""
    matrix, upper, kinds = constraints.matrix[hard], constraints.upper[hard], constraints.kind[hard]
    measured = constraints.measured_upper
    in_full = None
    if measured is not None and np.isfinite(measured[hard]).any():
        in_full = np.where(np.isfinite(measured[hard]), measured[hard], upper)
    if constraints.body_matrix is not None and constraints.body_upper is not None and len(constraints.body_matrix):
        extra = len(constraints.body_matrix)
        matrix = np.vstack([matrix, constraints.body_matrix])
        upper = np.concatenate([upper, constraints.body_upper])
        kinds = np.concatenate([kinds, np.full(extra, ROW_BODY, dtype=kinds.dtype)])
        in_full = None if in_full is None else np.concatenate([in_full, constraints.body_upper])
    return matrix, upper, kinds, in_full


def fallback_command(constraints: ConstraintSet, params: ConvoyParams,
                     velocity_estimate: np.ndarray,
                     nominal: np.ndarray | None = None) -> tuple[np.ndarray, FallbackRule]:
    """The fallback of the module docstring: (u, which rule was used)."""
    n = params.dimension
    zeta = params.input_limit
    hard = constraints.hard
    matrix = constraints.matrix[hard, :n]
    upper = constraints.upper[hard]
    candidate = np.clip(velocity_estimate, -zeta, zeta)
    residual = matrix @ candidate - upper
    if np.all(residual <= FEASIBILITY_TOL * np.maximum(1.0, np.abs(upper))):
        return candidate, FallbackRule.MOVE_WITH_TARGET
    relaxed = least_violation_command(constraints, params, candidate if nominal is None else nominal)
    if relaxed is not None:
        return relaxed
    # Rows are -e . u <= ...; the outward normal of a violated barrier is e = -row.
    outward = -matrix[residual > 0].sum(axis=0)
    peak = float(np.max(np.abs(outward)))
    if peak > 1e-12 and not np.any(constraints.kind == ROW_STEERING):
        return outward * (zeta / peak), FallbackRule.AWAY_FROM_VIOLATED
    return np.zeros(n), FallbackRule.STOPPED
