"""The per-robot control-barrier-function QP of the paper.

For robot i with position x_i, target estimate (x_d, v_hat), neighbours x_j
inside the sensing radius R and static obstacles (c_k, r_k), the decision
variables are z = [u, delta] and the problem is eq. (constrain_convoying_problem)::

    min   |u - v_hat|^2 + l delta^2
    s.t.  a_i . (u - v_hat) + eta1 d_i - delta <= 0                 (b) target approach
          -e_ij . (u - v_hat) + 2 zeta (r - d_ij) / eta2 <= 0       (c) per neighbour, d_ij <= R
          -e_ik . (u - v_hat) + 2 zeta (r_k - d_ik) / eta2 <= 0     (Remark re_obstacle)
          -zeta <= u <= zeta                                        (d)
          delta >= 0

with d_i = |x_i - x_d|, a_i = (x_i - x_d)/d_i, d_ij = |x_i - x_j|,
e_ij = (x_i - x_j)/d_ij. The obstacle rows use (u - v_hat) exactly as the
paper writes them (faithful mode). The 'standoff' formulation changes the
target rows and the nominal velocity (README, "Beyond the paper").

Solving (README, "Performance"). The problem has n + 1 variables and a
diagonal Hessian, so each step first solves a relaxation in closed form,
vectorized over every robot of a batch: the problem with only the target row
and the box (:func:`target_and_box_optimum`). The optimum of a relaxation
that satisfies every constraint is the optimum of the full problem, so this
answer is exact. Otherwise the QP goes to a solver:

* ``qp_solver='daqp'`` (default): DAQP, a dense dual active-set solver. Its
  answer is exact up to rounding; the primal tolerance is tightened to 1e-10
  and proximal regularization is off (the Hessian is positive definite).
* ``qp_solver='osqp'``: one OSQP workspace per robot, warm-started, tight
  tolerances, adaptive rho on a fixed interval (the time-based rule of osqp
  1.1.3 ran away on a few instances in a thousand), polish off (it fails on
  degenerate active sets, sometimes while reporting success). The active set
  ADMM finds is then solved exactly and certified by the KKT conditions
  (:meth:`_OsqpWorkspace._refine`).

Every answer, whichever path produced it, is checked before use: finite, and
every constraint within ``FEASIBILITY_TOL``.

Fallback (a failed or infeasible solve, e.g. after a discrete-time dip below
r). In order of preference:

1. ``u = v_hat`` if it satisfies every hard constraint (c), obstacles and (d):
   the paper's own feasible point (Remark re_feasibility), it moves with the target;
2. otherwise (no u satisfies every barrier: the robot is squeezed) the same
   QP with the target keep-out softened and every collision barrier kept;
   if that is infeasible too, the least-violation command: every barrier
   softened, a collision weighted 100 times more than the keep-out;
3. if that solve fails, move away from the violated barriers: the sum of their
   outward unit normals, scaled so that |u|_inf = zeta;
4. otherwise (the normals cancel) stop: u = 0.

The result is flagged ``fallback=True`` with the reason. It is always finite
and within the box.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field
from typing import Sequence

import daqp
import numpy as np
import osqp
import scipy.sparse as sparse

from .errors import ConvoyInputError
from .geometry import as_point, as_points, unit_vectors
from .params import ConvoyParams, validate

# A constraint is satisfied if A z <= b + FEASIBILITY_TOL * max(1, |b|).
FEASIBILITY_TOL = 1e-9
# A constraint counts as active if it is within this of its bound (m/s).
ACTIVE_TOL = 1e-7
_INF = 1e30  # the solvers' infinity
# Derived standoff radius: neighbours on the circle 1.2 r apart (room to spread).
STANDOFF_SPACING = 1.2

# Accuracy first: DAQP's default primal tolerance (1e-6) would let a
# constraint be violated by more than FEASIBILITY_TOL.
DAQP_SETTINGS = dict(primal_tol=1e-10, eps_prox=0.0, iter_limit=1000)
_DAQP_EXIT = {1: 'solved', 2: 'solved', -1: 'primal infeasible', -2: 'cycling', -3: 'unbounded',
              -4: 'iteration limit', -5: 'nonconvex', -6: 'overdetermined initial active set'}

OSQP_SETTINGS = dict(
    algebra='builtin',        # avoids re-probing the CUDA/MKL back-ends (~160 us per setup)
    eps_abs=1e-9,
    eps_rel=1e-9,
    eps_prim_inf=1e-10,
    eps_dual_inf=1e-10,
    max_iter=20000,
    # OSQP's own polish is replaced by _refine (exact, and verified): polish
    # fails on degenerate active sets and prints to stdout when nothing is active.
    polishing=False,
    adaptive_rho_interval=25,  # fixed interval: the time-based default can run away
    check_termination=5,
    warm_starting=True,
    verbose=False,
)

# The closed-form relaxation is vectorized: it pays for batches of this many
# robots (the simulator), and always in front of OSQP. A lone robot's QP goes
# straight to DAQP, which is cheaper than the relaxation's array work.
RELAXATION_MIN_BATCH = 4

# Row kinds of a RowBatch, and the kinds of the ``others`` handed to a step.
TARGET, KEEPOUT, NEIGHBOUR, STATIC, OBSTACLE = range(5)
_KIND_LABEL = ('target', 'keepout', 'neighbour', 'static', 'obstacle')
ABSENT, MOVING, STANDING = 0, 1, 2
@dataclass(frozen=True)
class Obstacle:
    """A static spherical (3D) or circular (2D) obstacle: centre (m) and radius (m)."""

    center: tuple[float, ...]
    radius: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.radius) and self.radius > 0):
            raise ConvoyInputError(f'obstacle radius must be a positive number of metres, '
                                   f'got {self.radius!r}')
        if not all(math.isfinite(c) for c in self.center):
            raise ConvoyInputError(f'obstacle centre must be finite, got {self.center!r}')


@dataclass(frozen=True)
class StepResult:
    """Outcome of one control step of one robot.

    ``u`` is the commanded velocity of the controlled point (m/s, world frame),
    always finite and with |u|_inf <= zeta. ``min_barrier`` is the smallest
    h = distance - radius over the neighbours inside R and the obstacles
    (metres; +inf when there are none). ``active`` names the constraints at
    their bound: 'target', 'neighbour:<index>', 'obstacle:<index>',
    'box:<axis>', where <index> indexes the neighbour list passed in.
    """

    u: np.ndarray
    slack: float
    fallback: bool
    status: str
    reason: str = ''
    active: tuple[str, ...] = ()
    min_barrier: float = math.inf
    neighbours_in_range: tuple[int, ...] = ()
    iterations: int = 0
    solve_time_s: float = 0.0
    max_violation: float = 0.0
    """Largest constraint violation of the returned (u, slack), m/s; 0 when all hold."""


@dataclass
class ConstraintSet:
    """Inequalities G z <= h over z = [u, delta], with a label per row.

    Row order: ``head`` rows (target approach, then the keep-out row of the
    standoff formulation), then ``neighbour_rows`` neighbour rows (moving, then
    static), then one row per obstacle.
    """

    matrix: np.ndarray
    upper: np.ndarray
    labels: list[str] = field(default_factory=list)
    min_barrier: float = math.inf
    neighbours_in_range: tuple[int, ...] = ()
    head: int = 1
    neighbour_rows: int = 0


@dataclass(frozen=True)
class Standoff:
    """Extra terms of the 'standoff' formulation (README, "Beyond the paper").

    radius: rho, the sphere around the target the robots are attracted to (m);
    keepout: rho_min, the hard minimum robot-target distance (m);
    centroid: the live fleet's centroid (m), for the centring term.
    """

    radius: float
    keepout: float
    centroid: np.ndarray


def standoff_radii(params: ConvoyParams, fleet_size: int) -> tuple[float, float]:
    """(rho, rho_min) of the standoff formulation, metres.

    Derived when the parameters leave them at 0: rho is the radius of the
    circle on which N robots evenly spread are ``STANDOFF_SPACING`` * r apart,
    rho = STANDOFF_SPACING r / (2 sin(pi / N)) (N >= 3), and rho_min = rho / 2.
    """
    count = max(3, int(fleet_size))
    rho = params.standoff_radius or STANDOFF_SPACING * params.collision_radius / (2 * math.sin(math.pi / count))
    rho_min = params.keepout_radius or rho / 2
    return float(rho), float(rho_min)



@dataclass
class RowBatch:
    """The rows G z <= h of a batch of B robots' QPs, z = [u, delta] each.

    Rows 0..B-1 are the robots' target rows (in batch order); then, in this
    order, the keep-out rows (standoff), the neighbour rows (by robot, then
    by index into ``others``) and the obstacle rows. ``owner`` is the robot of
    each row, ``kind`` one of TARGET..OBSTACLE, ``index`` the neighbour's index
    into ``others`` or the obstacle's index (-1 for the head rows), and
    ``barrier`` h = distance - radius of the collision rows (inf otherwise).
    """

    owner: np.ndarray
    matrix: np.ndarray
    upper: np.ndarray
    kind: np.ndarray
    index: np.ndarray
    barrier: np.ndarray
    count: int

    def select(self, robot: int) -> np.ndarray:
        """Indices of one robot's rows, target row first."""
        return np.flatnonzero(self.owner == robot)


def build_rows(params: ConvoyParams, positions: np.ndarray, others: np.ndarray, kinds: np.ndarray,
               target: np.ndarray, velocity_estimates: np.ndarray, obstacle_centers: np.ndarray,
               obstacle_radii: np.ndarray, standoff: tuple[float, float] | None) -> RowBatch:
    """Every row of B robots' QPs at once.

    positions (B, n) m; others (B, K, n) m, the robots each robot knows of
    (a (K, n) array is shared by all); kinds (B, K): ABSENT, MOVING or
    STANDING (broken or silent) as seen by each robot; target (n,) or (B, n)
    m; velocity_estimates (B, n) m/s; obstacles (O, n), (O,) m;
    standoff: (rho, rho_min) m, or None for the paper's rows.

    Faithful: (b), (c) and the obstacle rows exactly as the paper writes them,
    relative to v_hat. Standoff: (b) attracts to the sphere |x - x_d| = rho, a
    hard keep-out row keeps |x - x_d| >= rho_min, and standing robots and
    obstacles use the robot's own velocity u, the exact CBF condition for
    something that does not move. Neighbours beyond R are dropped (Lemma 1).
    """
    count, n = positions.shape
    zeta, eta1, eta2, r = params.input_limit, params.eta1, params.eta2, params.collision_radius
    gamma = 2 * zeta / eta2
    head_count = 1 if standoff is None else 2
    robots = np.arange(count)
    # Every row is built from an offset x_i - (something): the target first,
    # then the neighbours within R, then the obstacles; normalized together.
    owners = [robots]
    offsets = [positions - target]
    kinds_out = [np.full(count, TARGET, dtype=np.int8)]
    indices = [np.full(count, -1)]
    radii = [np.zeros(count)]
    if kinds.shape[1]:
        pair_offsets = positions[:, None, :] - (others if others.ndim == 3 else others[None, :, :])
        distances_sq = np.einsum('bki,bki->bk', pair_offsets, pair_offsets)
        owner, index = np.nonzero((kinds != ABSENT) & (distances_sq <= params.sensing_radius ** 2))
        owners.append(owner)
        offsets.append(pair_offsets[owner, index])
        kinds_out.append(np.where(kinds[owner, index] == STANDING, STATIC, NEIGHBOUR).astype(np.int8))
        indices.append(index)
        radii.append(np.full(len(owner), r))
    if len(obstacle_radii):
        owner, index = np.divmod(np.arange(count * len(obstacle_radii)), len(obstacle_radii))
        owners.append(owner)
        offsets.append((positions[:, None, :] - obstacle_centers[None, :, :]).reshape(-1, n))
        kinds_out.append(np.full(len(owner), OBSTACLE, dtype=np.int8))
        indices.append(index)
        radii.append(obstacle_radii[index])
    owner = np.concatenate(owners)
    distance, direction = unit_vectors(np.concatenate(offsets))
    kind = np.concatenate(kinds_out)
    radius = np.concatenate(radii)
    e_dot_v = np.einsum('ij,ij->i', direction, velocity_estimates[owner])
    total = len(owner) + (head_count - 1) * count
    matrix = np.zeros((total, n + 1))
    upper = np.empty(total)
    d_target, a, a_dot_v = distance[:count], direction[:count], e_dot_v[:count]
    if standoff is None:
        matrix[:count, :n] = a
        upper[:count] = a_dot_v - eta1 * d_target
    else:
        rho, rho_min = standoff
        # phi = |d - rho|: grad = sign(d - rho) a_i.
        sign = np.sign(d_target - rho)
        matrix[:count, :n] = sign[:, None] * a
        # The class-K gain saturates at zeta: far from the sphere the demanded
        # approach speed stays what the box allows, so the target row does
        # not drown the nominal's sideways terms (the centring).
        upper[:count] = sign * a_dot_v - np.minimum(eta1 * np.abs(d_target - rho), zeta)
        # h = d - rho_min >= 0, no slack: -a . (u - v_hat) <= gamma h.
        matrix[count:2 * count, :n] = -a
        upper[count:2 * count] = -a_dot_v + gamma * (d_target - rho_min)
    matrix[:count, n] = -1.0
    first = head_count * count
    # Collision rows -e . (u - v) + gamma (radius - d) <= 0. Standing robots
    # and obstacles: v = v_hat as the paper writes it (faithful), or v = 0
    # (standoff: exact for something that stands).
    matrix[first:, :n] = -direction[count:]
    relative = e_dot_v[count:]
    if standoff is not None:
        relative = np.where(kind[count:] == NEIGHBOUR, relative, 0.0)
    upper[first:] = -gamma * (radius[count:] - distance[count:]) - relative
    barrier = distance[count:] - radius[count:]
    if head_count == 2:
        owner = np.concatenate([robots, owner])
        kind = np.concatenate([kind[:count], np.full(count, KEEPOUT, dtype=np.int8), kind[count:]])
        indices.insert(0, np.full(count, -1))
    return RowBatch(owner, matrix, upper, kind, np.concatenate(indices),
                    np.concatenate([np.full(first, math.inf), barrier]), count)


def _row_label(kind: int, index: int, moving_count: int) -> str:
    if kind in (TARGET, KEEPOUT):
        return _KIND_LABEL[kind]
    if kind == STATIC:
        return f'static:{index - moving_count}'
    return f'{_KIND_LABEL[kind]}:{index}'


def _constraint_set(rows: RowBatch, robot: int, moving_count: int) -> 'ConstraintSet':
    chosen = rows.select(robot)
    kind, index = rows.kind[chosen], rows.index[chosen]
    labels = [_row_label(int(k), int(j), moving_count) for k, j in zip(kind, index)]
    head = int(np.count_nonzero(kind <= KEEPOUT))
    neighbour_rows = int(np.count_nonzero((kind == NEIGHBOUR) | (kind == STATIC)))
    barrier = rows.barrier[chosen]
    return ConstraintSet(rows.matrix[chosen], rows.upper[chosen], labels,
                         float(barrier.min()) if len(barrier) else math.inf,
                         tuple(int(j) for j in index[kind == NEIGHBOUR]), head, neighbour_rows)


def barrier_rows(params: ConvoyParams, position: np.ndarray, neighbours: np.ndarray,
                 target: np.ndarray, velocity_estimate: np.ndarray,
                 obstacles: Sequence[Obstacle], static_neighbours: np.ndarray | None = None,
                 standoff: Standoff | None = None) -> ConstraintSet:
    """One robot's rows, as G z <= h (the box and delta >= 0 are bounds); see
    :func:`build_rows`. Labels: 'target', 'keepout', 'neighbour:<j>' and
    'static:<j>' (indices into ``neighbours`` and ``static_neighbours``),
    'obstacle:<k>'."""
    n = params.dimension
    moving = np.asarray(neighbours, dtype=float).reshape(-1, n)
    static = np.zeros((0, n)) if static_neighbours is None else np.asarray(static_neighbours, float).reshape(-1, n)
    others = np.vstack([moving, static])
    kinds = np.concatenate([np.full(len(moving), MOVING), np.full(len(static), STANDING)])[None, :]
    centers, radii = _obstacle_arrays(obstacles, n)
    rows = build_rows(params, np.asarray(position, float)[None, :], others, kinds.astype(np.int8),
                      np.asarray(target, float), np.asarray(velocity_estimate, float)[None, :],
                      centers, radii, None if standoff is None else (standoff.radius, standoff.keepout))
    return _constraint_set(rows, 0, len(moving))


def _obstacle_arrays(obstacles: Sequence[Obstacle], dimension: int) -> tuple[np.ndarray, np.ndarray]:
    if not obstacles:
        return np.zeros((0, dimension)), np.zeros(0)
    return (np.array([o.center for o in obstacles], dtype=float),
            np.array([o.radius for o in obstacles], dtype=float))


def hard_violation(constraints: ConstraintSet, params: ConvoyParams,
                   u: np.ndarray, slack: float) -> float:
    """Largest violation (>= 0) of every constraint, box and slack sign included."""
    z = np.concatenate([u, [slack]])
    residual = constraints.matrix @ z - constraints.upper
    scale = np.maximum(1.0, np.abs(constraints.upper))
    worst = float(np.max(residual / scale, initial=0.0))
    box = float(np.max(np.abs(u)) - params.input_limit) / max(1.0, params.input_limit)
    return max(worst, box, -slack, 0.0)


# Weights of the softened barriers in the least-violation fallback: a robot
# would rather enter the target's keep-out than hit another robot or an obstacle.
RELAXED_WEIGHTS = {'keepout': 10.0, 'neighbour': 1e3, 'static': 1e3, 'obstacle': 1e3}


def solve_dense(hessian_diagonal: np.ndarray, linear: np.ndarray, matrix: np.ndarray, upper: np.ndarray,
                lower_bounds: np.ndarray, upper_bounds: np.ndarray) -> tuple[np.ndarray | None, str, int]:
    """min 1/2 z' diag(H) z + f' z  s.t.  matrix z <= upper, lower_bounds <= z <= upper_bounds,
    with DAQP: (z or None, status, iterations)."""
    return DenseSolver(hessian_diagonal, lower_bounds, upper_bounds).solve(linear, matrix, upper)


class DenseSolver:
    """DAQP for QPs with a fixed diagonal Hessian and fixed bounds on z; the
    rows change every call. Holds the fixed arrays so a call only stacks bounds."""

    def __init__(self, hessian_diagonal: np.ndarray, lower_bounds: np.ndarray, upper_bounds: np.ndarray) -> None:
        self._hessian = np.diag(hessian_diagonal)
        self._lower_bounds = np.asarray(lower_bounds, dtype=float)
        self._upper_bounds = np.asarray(upper_bounds, dtype=float)
        self._senses: dict[int, np.ndarray] = {}

    def solve(self, linear: np.ndarray, matrix: np.ndarray,
              upper: np.ndarray) -> tuple[np.ndarray | None, str, int]:
        """(z or None, status, iterations) for rows ``matrix z <= upper``."""
        count = len(upper)
        sense = self._senses.get(count)
        if sense is None:
            sense = self._senses[count] = np.zeros(len(self._upper_bounds) + count, dtype=np.intc)
        bupper = np.concatenate((self._upper_bounds, upper))
        blower = np.concatenate((self._lower_bounds, np.full(count, -_INF)))
        z, _, exitflag, info = daqp.solve(self._hessian, linear, np.ascontiguousarray(matrix),
                                          bupper, blower, sense, **DAQP_SETTINGS)
        status = _DAQP_EXIT.get(int(exitflag), f'daqp exit flag {exitflag}')
        if status != 'solved' or z is None or not np.isfinite(z).all():
            return None, status, int(info['iterations'])
        return z, status, int(info['iterations'])


def least_violation_command(constraints: ConstraintSet, params: ConvoyParams,
                            nominal: np.ndarray) -> tuple[np.ndarray, str] | None:
    """When no u satisfies every barrier, in order of preference:

    1. keep every collision barrier (robots, obstacles) hard and soften only
       the target keep-out: min |u - nominal|^2 + w s^2, s >= 0;
    2. soften every barrier: min |u - nominal|^2 + sum_k w_k s_k^2 subject to
       G_k u <= h_k + s_k, a collision weighted 100 times the keep-out.

    Both keep |u|_inf <= zeta. (u, which one) or None if the solver fails
    (then the simpler rules apply).
    """
    n = params.dimension
    zeta = params.input_limit
    hard = [k for k, label in enumerate(constraints.labels) if not label.startswith('target')]
    if not hard:
        return None
    kinds = [constraints.labels[k].split(':')[0] for k in hard]
    for stage, softened in ((1, {'keepout'}), (2, set(RELAXED_WEIGHTS))):
        soft = [k for k, kind in zip(hard, kinds) if kind in softened]
        if stage == 1 and not soft:
            continue
        kept = [k for k in hard if k not in soft]
        m = len(soft)
        weights = np.array([RELAXED_WEIGHTS[constraints.labels[k].split(':')[0]] for k in soft])
        matrix = np.zeros((len(soft) + len(kept), n + m))
        matrix[:m, :n] = constraints.matrix[soft, :n]
        matrix[:m, n:] = -np.eye(m)
        matrix[m:, :n] = constraints.matrix[kept, :n]
        z, _, _ = solve_dense(np.concatenate([np.full(n, 2.0), 2.0 * weights]),
                              np.concatenate([-2.0 * nominal, np.zeros(m)]), matrix,
                              np.concatenate([constraints.upper[soft], constraints.upper[kept]]),
                              np.concatenate([np.full(n, -zeta), np.zeros(m)]),
                              np.concatenate([np.full(n, zeta), np.full(m, _INF)]))
        if z is not None:
            rule = ('keep-out softened, collision barriers kept' if stage == 1
                    else 'least-violation QP (every barrier softened, collisions weighted most)')
            return np.clip(z[:n], -zeta, zeta), rule
    return None


def fallback_command(constraints: ConstraintSet, params: ConvoyParams,
                     velocity_estimate: np.ndarray,
                     nominal: np.ndarray | None = None) -> tuple[np.ndarray, str]:
    """The documented fallback (module docstring): (u, which rule was used)."""
    n = params.dimension
    zeta = params.input_limit
    hard = np.array([not label.startswith('target') for label in constraints.labels])
    matrix = constraints.matrix[hard, :n]
    upper = constraints.upper[hard]
    candidate = np.clip(velocity_estimate, -zeta, zeta)
    residual = matrix @ candidate - upper
    if np.all(residual <= FEASIBILITY_TOL * np.maximum(1.0, np.abs(upper))):
        return candidate, 'moving with the target estimate (u = v_hat)'
    relaxed = least_violation_command(constraints, params, candidate if nominal is None else nominal)
    if relaxed is not None:
        return relaxed
    # Rows are -e . u <= ...; the outward normal of a violated barrier is e = -row.
    outward = -matrix[residual > 0].sum(axis=0)
    peak = float(np.max(np.abs(outward)))
    if peak > 1e-12:
        return outward * (zeta / peak), 'moving away from violated barriers'
    return np.zeros(n), 'stopped (violated barriers cancel out)'




class _OsqpWorkspace:
    """One robot's OSQP workspace ('osqp' solver), warm-started between steps.

    Fixed sparsity: ``capacity`` constraint rows (row 0 the target row, the
    only one with delta; unused rows zero with infinite bounds), the box and
    delta >= 0. Rebuilt larger when a step has more rows.
    """

    def __init__(self, params: ConvoyParams, capacity: int) -> None:
        self.params = params
        self._build(capacity)

    def _build(self, capacity: int) -> None:
        n = self.params.dimension
        self.capacity = capacity
        rows_total = capacity + n + 1
        mask = np.zeros((rows_total, n + 1), dtype=bool)
        mask[:capacity, :n] = True
        mask[0, n] = True                        # delta in the target row
        mask[capacity:capacity + n, :n] = np.eye(n, dtype=bool)
        mask[rows_total - 1, n] = True           # delta >= 0
        self._mask_t = mask.T.copy()             # CSC data order = column-major
        row_idx, col_idx = np.nonzero(mask)
        order = np.lexsort((row_idx, col_idx))
        self._a_full = np.zeros((rows_total, n + 1))
        self._a_full[capacity:capacity + n, :n] = np.eye(n)
        self._a_full[rows_total - 1, n] = 1.0
        a_matrix = sparse.csc_matrix((np.ones(len(row_idx)), (row_idx[order], col_idx[order])),
                                     shape=(rows_total, n + 1))
        self._lower = np.full(rows_total, -_INF)
        self._upper = np.full(rows_total, _INF)
        zeta = self.params.input_limit
        self._lower[capacity:capacity + n] = -zeta
        self._upper[capacity:capacity + n] = zeta
        self._lower[rows_total - 1] = 0.0
        p_diag = np.concatenate([np.full(n, 2.0), [2.0 * self.params.slack_weight]])
        self._solver = osqp.OSQP(algebra='builtin')
        settings = {k: v for k, v in OSQP_SETTINGS.items() if k != 'algebra'}
        self._solver.setup(P=sparse.diags(p_diag, format='csc'), q=np.zeros(n + 1),
                           A=a_matrix, l=self._lower, u=self._upper, **settings)

    def solve(self, matrix: np.ndarray, upper: np.ndarray,
              nominal: np.ndarray) -> tuple[np.ndarray | None, str, int]:
        """min |u - nominal|^2 + l delta^2 s.t. matrix z <= upper (row 0 the target
        row), the box and delta >= 0: (z or None, status, iterations)."""
        if len(upper) > self.capacity:
            self._build(max(len(upper), 2 * self.capacity))
        count = len(upper)
        self._a_full[:self.capacity] = 0.0
        self._upper[:self.capacity] = _INF
        self._a_full[:count] = matrix
        self._upper[:count] = upper
        q = np.concatenate([-2.0 * nominal, [0.0]])
        self._solver.update(q=q, u=self._upper, Ax=self._a_full.T[self._mask_t])
        result = self._solver.solve(raise_error=False)
        status = str(result.info.status)
        if 'interrupted' in status:
            # OSQP catches SIGINT while it solves ("Solver interrupted") and
            # returns: hand the user's Ctrl-C on instead of swallowing it.
            raise KeyboardInterrupt
        iterations = int(result.info.iter)
        if result.x is None or not np.all(np.isfinite(result.x)):
            return None, status, iterations
        z = np.asarray(result.x, dtype=float)
        # Certify the optimum exactly from ADMM's active-set guess (also when
        # ADMM stopped early); if that fails, ADMM's own answer must pass the
        # caller's constraint check.
        refined = self._refine(z, np.asarray(result.y, dtype=float), q)
        if refined is not None:
            return refined, 'solved', iterations
        return (z, status, iterations) if status == 'solved' else (None, status, iterations)

    def _refine(self, z: np.ndarray, y: np.ndarray, q: np.ndarray) -> np.ndarray | None:
        """Exact solve on an active set taken from OSQP's duals.

        The QP is strictly convex, so its unique optimum satisfies the KKT
        conditions on some set of at most n + 1 linearly independent active
        rows. The candidates are the rows OSQP marks active (non-zero dual);
        subsets are tried largest first, keeping the rows with the largest
        multipliers, and the first whose equality-constrained solution is
        primal feasible with correctly signed multipliers is the exact optimum.
        Returns None if no subset verifies.
        """
        n_var = len(z)
        a_full, lower, upper = self._a_full, self._lower, self._upper
        inverse_p = 1.0 / np.concatenate([np.full(n_var - 1, 2.0), [2.0 * self.params.slack_weight]])
        scale = np.maximum(1.0, np.minimum(np.abs(upper), np.abs(lower)))
        product = a_full @ z
        tight_upper = upper - product <= 1e-4 * scale
        tight_lower = product - lower <= 1e-4 * scale
        # Which bound each candidate row would be held at: the dual's sign, or
        # the tight side for rows OSQP left with a zero dual.
        side_upper = np.where(np.abs(y) > 1e-9, y > 0, tight_upper)
        candidates = [int(i) for i in np.argsort(-np.abs(y))
                      if abs(y[i]) > 1e-9 or tight_upper[i] or tight_lower[i]]
        for size in range(min(len(candidates), n_var), -1, -1):
            for subset in itertools.combinations(candidates, size):
                chosen = list(subset)
                rows = a_full[chosen]
                at_upper = side_upper[chosen]
                bounds = np.where(at_upper, upper[chosen], lower[chosen])
                # P is diagonal: eliminate z (Schur complement), solve for the
                # multipliers, z = -P^-1 (q + A' y).
                scaled = rows * inverse_p
                try:
                    multipliers = np.linalg.solve(scaled @ rows.T, -(scaled @ q) - bounds) if size else np.zeros(0)
                except np.linalg.LinAlgError:
                    continue  # dependent rows: a smaller subset will do
                if not np.all(np.where(at_upper, multipliers >= -1e-12, multipliers <= 1e-12)):
                    continue
                z_new = -inverse_p * (q + rows.T @ multipliers)
                product = a_full @ z_new
                if (np.all(product <= upper + 1e-12 * scale)
                        and np.all(product >= lower - 1e-12 * scale)):
                    return z_new
        return None


@dataclass
class FleetStep:
    """Outcome of one control step of a batch of B robots (arrays over the batch).

    u (B, n) m/s, always finite and within the box; slack (B,); fallback (B,)
    bool; status: 'solved' or why the QP failed, per robot; reasons: the
    fallback rule per robot (empty when none); min_barrier (B,) m;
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


def target_and_box_optimum(g: np.ndarray, bound: np.ndarray, nominal: np.ndarray, zeta: float,
                           slack_weight: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact optimum, for B robots at once, of min |u - w|^2 + l delta^2 subject
    to only the target row g . u - delta <= b, |u|_inf <= zeta and delta >= 0.

    KKT: u(lam) = clip(w - lam g / 2, -zeta, zeta), delta = lam / (2 l), and
    lam >= 0 the root of phi(lam) = g . u(lam) - delta(lam) - b (lam = 0 if
    phi(0) <= 0). phi is piecewise linear and strictly decreasing (slope at
    most -1 / (2 l)); its kinks are where a component reaches the box, so the
    root is found exactly by evaluating phi at the kinks and interpolating on
    the segment that brackets it.
    """
    count, n = g.shape
    scale = 0.5 / slack_weight

    def phi(lam: np.ndarray) -> np.ndarray:  # lam (B, m) -> (B, m)
        u = np.clip(nominal[:, None, :] - 0.5 * lam[..., None] * g[:, None, :], -zeta, zeta)
        return np.einsum('bmi,bi->bm', u, g) - scale * lam - bound[:, None]

    with np.errstate(divide='ignore', invalid='ignore'):
        kinks = 2.0 * (nominal[:, :, None] - np.array([zeta, -zeta])) / g[:, :, None]
    kinks = np.where(np.isfinite(kinks) & (kinks > 0), kinks, 0.0).reshape(count, 2 * n)
    lams = np.sort(np.concatenate([np.zeros((count, 1)), kinks], axis=1), axis=1)
    values = phi(lams)
    # Past the last kink phi falls at least at 1/(2l): this point has phi <= 0.
    beyond = lams[:, -1] + np.maximum(values[:, -1], 0.0) / scale + 1.0
    lams = np.concatenate([lams, beyond[:, None]], axis=1)
    values = np.concatenate([values, phi(beyond[:, None])], axis=1)
    root = np.argmax(values <= 0.0, axis=1)
    rows = np.arange(count)
    low = np.maximum(root - 1, 0)
    lam_low, lam_high = lams[rows, low], lams[rows, root]
    phi_low, phi_high = values[rows, low], values[rows, root]
    with np.errstate(divide='ignore', invalid='ignore'):
        lam = np.where(root == 0, 0.0, lam_low + phi_low * (lam_high - lam_low) / (phi_low - phi_high))
    u = np.clip(nominal - 0.5 * lam[:, None] * g, -zeta, zeta)
    return u, scale * lam


class FleetController:
    """The QP controller of any number of robots sharing parameters and obstacles.

    Each robot's QP is independent (decentralized: it uses only what that
    robot sees); batching them only shares the array work. The simulator
    steps every robot in one call; :class:`ConvoyController` is a batch of one.
    """

    def __init__(self, params: ConvoyParams, obstacles: Sequence[Obstacle] = (),
                 fleet_size: int = 3) -> None:
        """``fleet_size`` (N) sets the standoff radius when it is derived."""
        self.params = validate(params)
        self.fleet_size = int(fleet_size)
        self.standoff_radius, self.keepout_radius = standoff_radii(self.params, self.fleet_size)
        self.obstacles = tuple(obstacles)
        for obstacle in self.obstacles:
            if len(obstacle.center) != params.dimension:
                raise ConvoyInputError(
                    f'obstacle centre {obstacle.center} has {len(obstacle.center)} coordinates, '
                    f'the controller works in dimension {params.dimension}')
        self._obstacle_centers, self._obstacle_radii = _obstacle_arrays(self.obstacles, params.dimension)
        n = params.dimension
        self._dense = DenseSolver(np.concatenate([np.full(n, 2.0), [2.0 * params.slack_weight]]),
                                  np.concatenate([np.full(n, -params.input_limit), [0.0]]),
                                  np.concatenate([np.full(n, params.input_limit), [_INF]]))
        self._workspaces: dict[int, _OsqpWorkspace] = {}

    def nominal_velocity(self, rows: RowBatch, positions: np.ndarray, others: np.ndarray,
                         kinds: np.ndarray, target: np.ndarray, velocity_estimates: np.ndarray,
                         centroid: np.ndarray | None) -> np.ndarray:
        """The velocity each robot's QP stays closest to: v_hat (faithful), or
        with the standoff formulation's centring and spreading terms."""
        if self.params.formulation != 'standoff':
            return velocity_estimates
        if centroid is None:  # this robot and the moving robots it knows of
            moving = (kinds == MOVING).astype(float)
            seen = moving @ others if others.ndim == 2 else np.einsum('bk,bkn->bn', moving, others)
            centroid = (positions + seen) / (1.0 + moving.sum(axis=1))[:, None]
        # Centring: the tangential part of this pull spreads the robots
        # around the sphere until the centroid sits on the target.
        nominal = velocity_estimates - self.params.centring_gain * (centroid - target)
        if self.params.spreading_gain:
            # Spreading: a push away from moving neighbours inside R, fading to
            # 0 at R. On the sphere it spreads the robots evenly (a good hull
            # in 3D, where a ring also centres but has no interior).
            big_r = self.params.sensing_radius
            pairs = np.flatnonzero(rows.kind == NEIGHBOUR)
            weights = (big_r - (rows.barrier[pairs] + self.params.collision_radius)) / big_r
            push = np.zeros_like(nominal)
            np.add.at(push, rows.owner[pairs], -weights[:, None] * rows.matrix[pairs, :-1])
            nominal = nominal + self.params.spreading_gain * self.params.input_limit * push
        return nominal

    def step(self, positions: np.ndarray, others: np.ndarray, kinds: np.ndarray, target: np.ndarray,
             velocity_estimates: np.ndarray, centroid: np.ndarray | None = None,
             slots: Sequence[int] | None = None, check_inputs: bool = True) -> FleetStep:
        """Solve B robots' QPs.

        positions (B, n) controlled points, m; others (K, n) m and kinds (B, K)
        (ABSENT, MOVING, STANDING): who each robot sees; target (n,) m;
        velocity_estimates (B, n) m/s; centroid (n,) m, the working fleet's
        centroid for the standoff formulation (default per robot: itself and
        the moving robots it sees); slots: a stable id per robot for the
        'osqp' solver's warm start (default 0..B-1). Raises ConvoyInputError
        on NaN or infinity (``check_inputs=False``: the caller has checked).
        """
        params = self.params
        n = params.dimension
        if check_inputs:
            named = {'positions': positions, 'other robots': others, 'target': target,
                     'velocity estimates': velocity_estimates, 'fleet centroid': centroid}
            for what, values in named.items():
                if values is not None and not np.isfinite(values).all():
                    raise ConvoyInputError(f'{what}: contains NaN or infinity')
        standoff = (self.standoff_radius, self.keepout_radius) if params.formulation == 'standoff' else None
        rows = build_rows(params, positions, others, kinds, target, velocity_estimates,
                          self._obstacle_centers, self._obstacle_radii, standoff)
        nominal = self.nominal_velocity(rows, positions, others, kinds, target, velocity_estimates, centroid)
        count = rows.count
        started = time.perf_counter()
        if count >= RELAXATION_MIN_BATCH or params.qp_solver == 'osqp':
            # The relaxation with only the target row and the box, in closed
            # form (exact): if it satisfies every other row it is the optimum.
            u, slack = target_and_box_optimum(rows.matrix[:count, :n], rows.upper[:count], nominal,
                                              params.input_limit, params.slack_weight)
            pending = ~self._feasible(rows, u, slack)
        else:
            u, slack = np.zeros_like(nominal), np.zeros(count)
            pending = np.ones(count, dtype=bool)
        status = ['solved'] * count
        iterations = np.zeros(count, dtype=int)
        fallback = np.zeros(count, dtype=bool)
        reasons = [''] * count
        violation = np.zeros(count)
        solved_by_solver = []
        for robot in np.flatnonzero(pending).tolist():
            chosen = rows.select(robot) if count > 1 else slice(None)
            z, status[robot], iterations[robot] = self._solve_one(
                rows.matrix[chosen], rows.upper[chosen], nominal[robot],
                robot if slots is None else int(slots[robot]))
            if z is not None:
                u[robot], slack[robot] = z[:n], z[n]
                solved_by_solver.append(robot)
        if solved_by_solver:
            failed = pending & ~self._feasible(rows, u, slack)
        else:
            failed = pending
        for robot in np.flatnonzero(failed).tolist():
            if status[robot] == 'solved':  # solved, yet the final check on (u, slack) failed
                status[robot] = 'constraint check failed'
            constraints = _constraint_set(rows, robot, 0)
            u_fb, rule = fallback_command(constraints, params, velocity_estimates[robot], nominal[robot])
            # The slack that makes the target row hold for the fallback command.
            slack_fb = max(0.0, float(rows.matrix[robot, :n] @ u_fb - rows.upper[robot]))
            u[robot], slack[robot] = u_fb, slack_fb
            fallback[robot] = True
            reasons[robot] = f'QP {status[robot]}; {rule}'
            violation[robot] = hard_violation(constraints, params, u_fb, slack_fb)
        elapsed = time.perf_counter() - started
        if count == 1:
            min_barrier = np.array([rows.barrier.min()])
        else:
            min_barrier = np.full(count, math.inf)
            np.minimum.at(min_barrier, rows.owner, rows.barrier)  # head rows have inf
        return FleetStep(u, slack, fallback, status, reasons, min_barrier, violation, iterations, rows, elapsed)

    def _feasible(self, rows: RowBatch, u: np.ndarray, slack: np.ndarray) -> np.ndarray:
        """(B,) bool: every row, the box and delta >= 0 hold (to FEASIBILITY_TOL)."""
        n = self.params.dimension
        if rows.count == 1:  # the same test, without the per-owner bookkeeping
            z = np.append(u[0], slack[0])
            ok = bool(np.all(rows.matrix @ z - rows.upper <= FEASIBILITY_TOL * np.maximum(1.0, np.abs(rows.upper)))
                      and np.abs(u[0]).max() <= self.params.input_limit * (1 + FEASIBILITY_TOL) and slack[0] >= 0)
            return np.array([ok])
        residual = (np.einsum('ij,ij->i', rows.matrix[:, :n], u[rows.owner]) + rows.matrix[:, n] * slack[rows.owner]
                    - rows.upper)
        bad = residual > FEASIBILITY_TOL * np.maximum(1.0, np.abs(rows.upper))
        ok = np.bincount(rows.owner[bad], minlength=rows.count) == 0
        zeta = self.params.input_limit
        return ok & (np.abs(u).max(axis=1) <= zeta * (1 + FEASIBILITY_TOL)) & (slack >= 0)

    def _solve_one(self, matrix: np.ndarray, upper: np.ndarray, nominal: np.ndarray,
                   slot: int) -> tuple[np.ndarray | None, str, int]:
        if self.params.qp_solver == 'osqp':
            workspace = self._workspaces.get(slot)
            if workspace is None:
                workspace = self._workspaces[slot] = _OsqpWorkspace(self.params, max(8, len(upper)))
            z, status, iterations = workspace.solve(matrix, upper, nominal)
        else:
            linear = np.zeros(len(nominal) + 1)
            linear[:-1] = -2.0 * nominal
            z, status, iterations = self._dense.solve(linear, matrix, upper)
        if z is not None:  # bounds hold up to rounding: make them exact
            np.clip(z[:-1], -self.params.input_limit, self.params.input_limit, out=z[:-1])
            z[-1] = max(z[-1], 0.0)
        return z, status, iterations


class ConvoyController:
    """One robot's QP controller (a :class:`FleetController` batch of one).

    >>> controller = ConvoyController(ConvoyParams())
    >>> result = controller.step([0.0, 0.0], [[2.0, 0.0]], [0.0, 3.0], [0.0, 0.0])
    >>> bool(abs(result.u).max() <= 0.2)
    True
    """

    def __init__(self, params: ConvoyParams, obstacles: Sequence[Obstacle] = (),
                 neighbour_capacity: int = 8, fleet_size: int | None = None) -> None:
        """``fleet_size`` (N, this robot included) sets the standoff radius
        when it is derived (formulation 'standoff'); default neighbour_capacity + 1."""
        self.fleet = FleetController(params, obstacles,
                                     int(fleet_size if fleet_size is not None else neighbour_capacity + 1))
        self.params = self.fleet.params
        self.obstacles = self.fleet.obstacles
        self.fleet_size = self.fleet.fleet_size
        self.standoff_radius, self.keepout_radius = self.fleet.standoff_radius, self.fleet.keepout_radius
        self._kinds: dict[tuple[int, int], np.ndarray] = {}

    def step(self, position: object, neighbours: object, target: object,
             velocity_estimate: object, static_neighbours: object = (),
             centroid: object | None = None) -> StepResult:
        """Solve the QP for one robot.

        position: (n,) own position, metres; neighbours: (K, n) other working
        robots' positions (any K; those beyond R are ignored, Lemma 1);
        target: (n,) target position (or its estimate), metres;
        velocity_estimate: (n,) v_hat, m/s; static_neighbours: (S, n) robots
        known not to move (broken, silent), avoided like the others;
        centroid: (n,) the working fleet's centroid, this robot included, for
        the standoff formulation's centring term (default: mean of position and
        neighbours). Raises ConvoyInputError on NaN/inf or wrong shapes.
        """
        n = self.params.dimension
        x = as_point(position, n, 'own position')
        moving = as_points(neighbours, n, 'neighbour positions')
        static = as_points(static_neighbours, n, 'static neighbour positions')
        x_d = as_point(target, n, 'target position')
        v_hat = as_point(velocity_estimate, n, 'target velocity estimate')
        c_bar = None if centroid is None else as_point(centroid, n, 'fleet centroid')[None, :]
        key = (len(moving), len(static))
        kinds = self._kinds.get(key)
        if kinds is None:
            kinds = self._kinds[key] = np.array([[MOVING] * key[0] + [STANDING] * key[1]], dtype=np.int8)
        others = np.vstack([moving, static]) if len(static) else moving
        out = self.fleet.step(x[None, :], others, kinds, x_d, v_hat[None, :], c_bar, check_inputs=False)
        rows = out.rows
        u, slack = out.u[0], float(out.slack[0])
        in_range = tuple(rows.index[rows.kind == NEIGHBOUR].tolist())
        if out.fallback[0]:
            return StepResult(u=u, slack=slack, fallback=True, status=out.status[0], reason=out.reasons[0],
                              min_barrier=float(out.min_barrier[0]), neighbours_in_range=in_range,
                              iterations=int(out.iterations[0]), solve_time_s=out.solve_time_s,
                              max_violation=float(out.max_violation[0]))
        tight = np.flatnonzero(rows.upper - rows.matrix[:, :n] @ u - rows.matrix[:, n] * slack <= ACTIVE_TOL)
        active = [_row_label(kind, index, len(moving))
                  for kind, index in zip(rows.kind[tight].tolist(), rows.index[tight].tolist())]
        box = np.abs(np.abs(u) - self.params.input_limit) <= ACTIVE_TOL
        active += [f'box:{axis}' for axis in np.flatnonzero(box).tolist()]
        return StepResult(u=u, slack=slack, fallback=False, status='solved', active=tuple(active),
                          min_barrier=float(out.min_barrier[0]), neighbours_in_range=in_range,
                          iterations=int(out.iterations[0]), solve_time_s=out.solve_time_s)
