"""The per-robot control-barrier-function QP of the paper, solved with OSQP.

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
paper writes them (faithful mode).

Solving. One OSQP workspace per robot, set up once with a fixed sparsity
pattern (rows for up to ``neighbour_capacity`` neighbours; unused rows are
zero with infinite bounds) and updated every step, warm-started. Settings are
chosen for accuracy: tight tolerances and adaptive rho updated on a fixed
interval (with osqp 1.1.3 the default time-based rule ran away on a few
instances in a thousand). OSQP's own polish is off: it fails on degenerate
active sets (a robot touching several neighbours), sometimes while reporting
success. Instead the active set ADMM found is solved exactly and the result is
certified by the KKT conditions (:meth:`ConvoyController._refine`). Every
answer is checked before use: solver status, finiteness and every constraint
to ``FEASIBILITY_TOL``.

Fallback (a failed or infeasible solve, e.g. after a discrete-time dip below
r). In order of preference:

1. ``u = v_hat`` if it satisfies every hard constraint (c), obstacles and (d):
   the paper's own feasible point (Remark re_feasibility), it moves with the target;
2. otherwise (no u satisfies every barrier: the robot is squeezed) the
   least-violation command: the same QP with every barrier softened, a
   collision weighted 100 times more than the target keep-out;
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
_INF = 1e30  # OSQP's infinity
# Derived standoff radius: neighbours on the circle 1.2 r apart (room to spread).
STANDOFF_SPACING = 1.2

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


def barrier_rows(params: ConvoyParams, position: np.ndarray, neighbours: np.ndarray,
                 target: np.ndarray, velocity_estimate: np.ndarray,
                 obstacles: Sequence[Obstacle], static_neighbours: np.ndarray | None = None,
                 standoff: Standoff | None = None) -> ConstraintSet:
    """The rows of the QP, as G z <= h (the box and delta >= 0 are bounds).

    Faithful (``standoff=None``): (b), (c) and the obstacle rows exactly as the
    paper writes them, relative to v_hat. Standoff: (b) attracts to the sphere
    |x - x_d| = rho, a hard keep-out row keeps |x - x_d| >= rho_min, and static
    things (``static_neighbours``: broken or silent robots; obstacles) use the
    robot's own velocity u, which is the exact CBF condition for something
    that does not move. Neighbours beyond R are dropped (Lemma 1).
    """
    n = params.dimension
    zeta, eta1, eta2, r = params.input_limit, params.eta1, params.eta2, params.collision_radius
    gamma = 2 * zeta / eta2
    rows: list[np.ndarray] = []
    upper: list[float] = []
    labels: list[str] = []

    d_target, a = unit_vectors((position - target)[None, :])
    d_i, a_i = float(d_target[0]), a[0]
    if standoff is None:
        rows.append(np.concatenate([a_i, [-1.0]]))
        upper.append(float(a_i @ velocity_estimate - eta1 * d_i))
        labels.append('target')
    else:
        # phi = |d - rho|: grad = sign(d - rho) a_i.
        sign = float(np.sign(d_i - standoff.radius))
        rows.append(np.concatenate([sign * a_i, [-1.0]]))
        upper.append(float(sign * a_i @ velocity_estimate - eta1 * abs(d_i - standoff.radius)))
        labels.append('target')
        # h = d - rho_min >= 0, no slack: -a . (u - v_hat) <= gamma h.
        rows.append(np.concatenate([-a_i, [0.0]]))
        upper.append(float(-a_i @ velocity_estimate + gamma * (d_i - standoff.keepout)))
        labels.append('keepout')
    head = len(rows)

    blocks = [np.array(rows).reshape(-1, n + 1)]
    uppers = [np.array(upper)]
    barriers = [np.zeros(0)]
    in_range: tuple[int, ...] = ()
    if len(neighbours):
        index, block, bound, h = _repulsion(position, neighbours, r, params.sensing_radius,
                                            gamma, velocity_estimate)
        in_range = tuple(int(j) for j in index)
        labels += [f'neighbour:{j}' for j in in_range]
        blocks.append(block), uppers.append(bound), barriers.append(h)
    # Static things: relative to v_hat as the paper writes it (faithful), or
    # to the robot's own velocity (standoff: exact for something that stands).
    relative_to = velocity_estimate if standoff is None else None
    if static_neighbours is not None and len(static_neighbours):
        index, block, bound, h = _repulsion(position, static_neighbours, r, params.sensing_radius,
                                            gamma, relative_to)
        labels += [f'static:{j}' for j in index]
        blocks.append(block), uppers.append(bound), barriers.append(h)
    neighbour_rows = len(labels) - head
    if obstacles:
        centers = np.array([o.center for o in obstacles], dtype=float)
        radii = np.array([o.radius for o in obstacles])
        _, block, bound, h = _repulsion(position, centers, radii, math.inf, gamma, relative_to)
        labels += [f'obstacle:{k}' for k in range(len(obstacles))]
        blocks.append(block), uppers.append(bound), barriers.append(h)
    h_all = np.concatenate(barriers)
    return ConstraintSet(np.vstack(blocks), np.concatenate(uppers), labels,
                         float(h_all.min()) if len(h_all) else math.inf, in_range, head, neighbour_rows)


def _repulsion(position: np.ndarray, others: np.ndarray, radius: float | np.ndarray, reach: float,
               gamma: float, relative_to: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Collision rows -e . (u - v) + gamma (radius - d) <= 0 for the ``others``
    within ``reach`` (v = ``relative_to``, or 0): (indices, rows, bounds, h = d - radius)."""
    distances, directions = unit_vectors(position[None, :] - others)
    index = np.flatnonzero(distances <= reach)
    distances, directions = distances[index], directions[index]
    radius = radius[index] if isinstance(radius, np.ndarray) else radius
    block = np.zeros((len(index), position.shape[0] + 1))
    block[:, :-1] = -directions
    bound = -gamma * (radius - distances)
    if relative_to is not None:
        bound = bound - directions @ relative_to
    return index, block, bound, distances - radius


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


def least_violation_command(constraints: ConstraintSet, params: ConvoyParams,
                            nominal: np.ndarray) -> np.ndarray | None:
    """When no u satisfies every barrier: min |u - nominal|^2 + sum_k w_k s_k^2
    subject to G_k u <= h_k + s_k, s >= 0, |u|_inf <= zeta. Always feasible;
    returns None only if the solver fails (then the simpler rules apply)."""
    n = params.dimension
    zeta = params.input_limit
    hard = [k for k, label in enumerate(constraints.labels) if not label.startswith('target')]
    if not hard:
        return None
    g = constraints.matrix[hard, :n]
    h = constraints.upper[hard]
    weights = np.array([RELAXED_WEIGHTS[constraints.labels[k].split(':')[0]] for k in hard])
    m = len(hard)
    a = np.zeros((m + n + m, n + m))
    a[:m, :n], a[:m, n:] = g, -np.eye(m)
    a[m:m + n, :n] = np.eye(n)
    a[m + n:, n:] = np.eye(m)
    lower = np.concatenate([np.full(m, -_INF), np.full(n, -zeta), np.zeros(m)])
    upper = np.concatenate([h, np.full(n, zeta), np.full(m, _INF)])
    solver = osqp.OSQP(algebra='builtin')
    # A best-effort command, box-clipped: moderate accuracy is enough and the
    # large weights make tight tolerances slow to reach.
    settings = {k: v for k, v in OSQP_SETTINGS.items() if k != 'algebra'}
    settings.update(eps_abs=1e-6, eps_rel=1e-6, max_iter=4000)
    solver.setup(P=sparse.diags(np.concatenate([np.full(n, 2.0), 2.0 * weights]), format='csc'),
                 q=np.concatenate([-2.0 * nominal, np.zeros(m)]), A=sparse.csc_matrix(a),
                 l=lower, u=upper, **settings)
    result = solver.solve(raise_error=False)
    if 'interrupted' in str(result.info.status):
        raise KeyboardInterrupt  # OSQP caught the user's Ctrl-C: pass it on
    if str(result.info.status) not in ('solved', 'solved inaccurate', 'maximum iterations reached') \
            or result.x is None:
        return None
    u = np.asarray(result.x[:n], dtype=float)
    if not np.all(np.isfinite(u)):
        return None
    return np.clip(u, -zeta, zeta)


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
        return relaxed, 'least-violation QP (every barrier softened, collisions weighted most)'
    # Rows are -e . u <= ...; the outward normal of a violated barrier is e = -row.
    outward = -matrix[residual > 0].sum(axis=0)
    peak = float(np.max(np.abs(outward)))
    if peak > 1e-12:
        return outward * (zeta / peak), 'moving away from violated barriers'
    return np.zeros(n), 'stopped (violated barriers cancel out)'


class ConvoyController:
    """One robot's QP controller; holds the OSQP workspace between steps.

    >>> controller = ConvoyController(ConvoyParams())
    >>> result = controller.step([0.0, 0.0], [[2.0, 0.0]], [0.0, 3.0], [0.0, 0.0])
    >>> bool(abs(result.u).max() <= 0.2)
    True
    """

    HEAD_ROWS = 2  # target approach, keep-out (unused, infinite bound, when faithful)

    def __init__(self, params: ConvoyParams, obstacles: Sequence[Obstacle] = (),
                 neighbour_capacity: int = 8, fleet_size: int | None = None) -> None:
        """``fleet_size`` (N, this robot included) sets the standoff radius
        when it is derived (formulation 'standoff'); default neighbour_capacity + 1."""
        self.params = validate(params)
        self.fleet_size = int(fleet_size if fleet_size is not None else neighbour_capacity + 1)
        self.standoff_radius, self.keepout_radius = standoff_radii(self.params, self.fleet_size)
        self.obstacles = tuple(obstacles)
        for obstacle in self.obstacles:
            if len(obstacle.center) != params.dimension:
                raise ConvoyInputError(
                    f'obstacle centre {obstacle.center} has {len(obstacle.center)} coordinates, '
                    f'the controller works in dimension {params.dimension}')
        self._capacity = 0
        self._solver: osqp.OSQP | None = None
        self._build(max(1, int(neighbour_capacity)))

    # -- workspace ---------------------------------------------------------------
    def _build(self, capacity: int) -> None:
        """(Re)create the OSQP workspace for up to ``capacity`` neighbours."""
        n = self.params.dimension
        self._capacity = capacity
        barrier_count = self.HEAD_ROWS + capacity + len(self.obstacles)
        self._barrier_count = barrier_count
        rows_total = barrier_count + n + 1
        mask = np.zeros((rows_total, n + 1), dtype=bool)
        mask[:barrier_count, :n] = True
        mask[0, n] = True                       # delta in the target row
        mask[barrier_count:barrier_count + n, :n] = np.eye(n, dtype=bool)
        mask[rows_total - 1, n] = True           # delta >= 0
        self._mask_t = mask.T.copy()             # CSC data order = column-major
        row_idx, col_idx = np.nonzero(mask)
        order = np.lexsort((row_idx, col_idx))
        self._a_full = np.zeros((rows_total, n + 1))
        self._a_full[barrier_count:barrier_count + n, :n] = np.eye(n)
        self._a_full[rows_total - 1, n] = 1.0
        self._a_full[0, n] = -1.0
        values = np.ones(len(row_idx))          # placeholder values, replaced each step
        a_matrix = sparse.csc_matrix((values, (row_idx[order], col_idx[order])),
                                     shape=(rows_total, n + 1))
        self._lower = np.full(rows_total, -_INF)
        self._upper = np.full(rows_total, _INF)
        zeta = self.params.input_limit
        self._lower[barrier_count:barrier_count + n] = -zeta
        self._upper[barrier_count:barrier_count + n] = zeta
        self._lower[rows_total - 1] = 0.0
        p_diag = np.concatenate([np.full(n, 2.0), [2.0 * self.params.slack_weight]])
        self._solver = osqp.OSQP(algebra='builtin')
        settings = {k: v for k, v in OSQP_SETTINGS.items() if k != 'algebra'}
        self._solver.setup(P=sparse.diags(p_diag, format='csc'), q=np.zeros(n + 1),
                           A=a_matrix, l=self._lower, u=self._upper, **settings)

    # -- control step ------------------------------------------------------------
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
        others = as_points(neighbours, n, 'neighbour positions')
        static = as_points(static_neighbours, n, 'static neighbour positions')
        x_d = as_point(target, n, 'target position')
        v_hat = as_point(velocity_estimate, n, 'target velocity estimate')
        nominal = v_hat
        standoff = None
        if self.params.formulation == 'standoff':
            c_bar = (np.vstack([x[None, :], others]).mean(axis=0) if centroid is None
                     else as_point(centroid, n, 'fleet centroid'))
            standoff = Standoff(self.standoff_radius, self.keepout_radius, c_bar)
            # Centring: the tangential part of this pull spreads the robots
            # around the sphere until the centroid sits on the target.
            nominal = v_hat - self.params.centring_gain * (c_bar - x_d)
            if self.params.spreading_gain and len(others):
                # Spreading: a push away from neighbours inside R, fading to 0
                # at R. On the sphere it spreads the robots evenly (a good hull
                # in 3D, where a ring also centres but has no interior).
                offsets = x[None, :] - others
                distances, directions = unit_vectors(offsets)
                near = distances < self.params.sensing_radius
                weights = (self.params.sensing_radius - distances[near]) / self.params.sensing_radius
                push = (weights[:, None] * directions[near]).sum(axis=0)
                nominal = nominal + self.params.spreading_gain * self.params.input_limit * push
        constraints = barrier_rows(self.params, x, others, x_d, v_hat, self.obstacles,
                                   static_neighbours=static, standoff=standoff)
        if constraints.neighbour_rows > self._capacity:
            self._build(max(constraints.neighbour_rows, 2 * self._capacity))
        start = time.perf_counter()
        u, slack, status, iterations = self._solve(constraints, nominal)
        elapsed = time.perf_counter() - start
        violation = hard_violation(constraints, self.params, u, slack) if status == 'solved' \
            else math.inf
        if status == 'solved' and violation <= FEASIBILITY_TOL:
            return StepResult(u=u, slack=slack, fallback=False, status=status,
                              active=self._active_labels(constraints, u, slack),
                              min_barrier=constraints.min_barrier,
                              neighbours_in_range=constraints.neighbours_in_range,
                              iterations=iterations, solve_time_s=elapsed)
        if status == 'solved':  # solved, yet the final check on (u, slack) failed
            status = 'constraint check failed'
        u_fb, rule = fallback_command(constraints, self.params, v_hat, nominal)
        # The slack that makes the target row hold for the fallback command.
        target_row = constraints.matrix[0]
        slack_fb = max(0.0, float(target_row[:n] @ u_fb - constraints.upper[0]))
        return StepResult(u=u_fb, slack=slack_fb, fallback=True, status=status,
                          reason=f'QP {status}; {rule}',
                          active=(), min_barrier=constraints.min_barrier,
                          neighbours_in_range=constraints.neighbours_in_range,
                          iterations=iterations, solve_time_s=elapsed,
                          max_violation=hard_violation(constraints, self.params, u_fb, slack_fb))

    def _solve(self, constraints: ConstraintSet,
               v_hat: np.ndarray) -> tuple[np.ndarray, float, str, int]:
        """Solve min |u - v_hat|^2 + l delta^2 (v_hat: the nominal velocity)."""
        n = self.params.dimension
        barriers = self._barrier_count
        head, neighbours = constraints.head, constraints.neighbour_rows
        obstacles = len(self.obstacles)
        a_full, upper = self._a_full, self._upper
        # Fixed row layout: the head rows, the neighbour block (unused rows
        # zero with an infinite bound), then the obstacles in their own rows.
        a_full[:barriers, :] = 0.0
        upper[:barriers] = _INF
        a_full[:head] = constraints.matrix[:head]
        upper[:head] = constraints.upper[:head]
        first = self.HEAD_ROWS
        a_full[first:first + neighbours] = constraints.matrix[head:head + neighbours]
        upper[first:first + neighbours] = constraints.upper[head:head + neighbours]
        if obstacles:
            a_full[barriers - obstacles:barriers] = constraints.matrix[head + neighbours:]
            upper[barriers - obstacles:barriers] = constraints.upper[head + neighbours:]
        q = np.concatenate([-2.0 * v_hat, [0.0]])
        assert self._solver is not None
        self._solver.update(q=q, u=upper, Ax=a_full.T[self._mask_t])
        result = self._solver.solve(raise_error=False)
        status = str(result.info.status)
        if 'interrupted' in status:
            # OSQP catches SIGINT while it solves ("Solver interrupted") and
            # returns: hand the user's Ctrl-C on instead of swallowing it.
            raise KeyboardInterrupt
        z = result.x
        iterations = int(result.info.iter)
        if z is None or not np.all(np.isfinite(z)):
            return np.zeros(n), 0.0, status, iterations
        z = np.asarray(z, dtype=float)
        product = self._a_full @ z
        scale = np.maximum(1.0, np.minimum(np.abs(self._upper), np.abs(self._lower)))
        violation = float(np.max(np.maximum(product - self._upper, self._lower - product) / scale))
        # Certify the optimum exactly from ADMM's active-set guess (also when
        # ADMM stopped early); if that fails, ADMM's own answer must pass the
        # constraint check, else the caller falls back.
        refined = self._refine(z, np.asarray(result.y, dtype=float), q)
        if refined is not None:
            return np.array(refined[:n]), float(refined[n]), 'solved', iterations
        if status != 'solved':
            return np.zeros(n), 0.0, status, iterations
        if violation > FEASIBILITY_TOL:
            return np.zeros(n), 0.0, 'constraint check failed', iterations
        return np.array(z[:n]), float(z[n]), 'solved', iterations

    def _refine(self, z: np.ndarray, y: np.ndarray, q: np.ndarray) -> np.ndarray | None:
        """Exact solve on an active set taken from OSQP's duals.

        The QP is strictly convex, so its unique optimum satisfies the KKT
        conditions on some set of at most n + 1 linearly independent active
        rows. The candidates are the rows OSQP marks active (non-zero dual);
        subsets are tried largest first, keeping the rows with the largest
        multipliers, and the first whose equality-constrained solution is
        primal feasible with correctly signed multipliers is the exact optimum.
        Returns None if no subset verifies (the caller then checks OSQP's own
        answer and falls back if it is not good enough).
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

    def _active_labels(self, constraints: ConstraintSet, u: np.ndarray,
                       slack: float) -> tuple[str, ...]:
        z = np.concatenate([u, [slack]])
        gap = constraints.upper - constraints.matrix @ z
        active = [label for label, g in zip(constraints.labels, gap) if g <= ACTIVE_TOL]
        zeta = self.params.input_limit
        active += [f'box:{axis}' for axis in range(self.params.dimension)
                   if abs(abs(u[axis]) - zeta) <= ACTIVE_TOL]
        return tuple(active)
