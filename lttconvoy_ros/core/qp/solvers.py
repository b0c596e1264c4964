"""QP solvers for the robots' QPs: DAQP (default) and OSQP with an exact certificate.

The problem has n + 1 variables (u, delta) and a diagonal Hessian.

* ``qp_solver='daqp'``: DAQP, a dense dual active-set solver. Its answer is
  exact up to rounding; the primal tolerance is tightened to 1e-10 and
  proximal regularization is off (the Hessian is positive definite).
* ``qp_solver='osqp'``: one OSQP workspace per robot, warm-started, tight
  tolerances, adaptive rho on a fixed interval (the time-based rule of osqp
  1.1.3 ran away on a few instances in a thousand), polish off (it fails on
  degenerate active sets, sometimes while reporting success). The active set
  ADMM finds is then solved exactly and certified by the KKT conditions
  (:meth:`OsqpWorkspace._refine`).

Whichever solver answers, the controller checks the answer against every
constraint before it is used (``FEASIBILITY_TOL``).
"""

from __future__ import annotations

import itertools
import math

import daqp
import numpy as np

from ..params import ConvoyParams
from ..profiling import SOLVE, timed

# A constraint is satisfied if A z <= b + FEASIBILITY_TOL * max(1, |b|).
FEASIBILITY_TOL = 1e-9
# A constraint counts as active if it is within this of its bound (m/s).
ACTIVE_TOL = 1e-7
INFINITY = 1e30  # the solvers' infinity

# Accuracy first: DAQP's default primal tolerance (1e-6) would let a
# constraint be violated by more than FEASIBILITY_TOL.
DAQP_SETTINGS = dict(primal_tol=1e-10, eps_prox=0.0, iter_limit=1000)
SOLVED = 'solved'
"""The status of a QP solved to the solvers' tolerance (any other status says why not)."""
_DAQP_EXIT = {1: SOLVED, 2: SOLVED, -1: 'primal infeasible', -2: 'cycling', -3: 'unbounded',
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


class DenseSolver:
    """DAQP for QPs with a fixed diagonal Hessian and fixed bounds on z; the
    rows change every call. Holds the fixed arrays so a call only stacks bounds."""

    def __init__(self, hessian_diagonal: np.ndarray, lower_bounds: np.ndarray, upper_bounds: np.ndarray) -> None:
        self._hessian = np.diag(hessian_diagonal)
        self._lower_bounds = np.asarray(lower_bounds, dtype=float)
        self._upper_bounds = np.asarray(upper_bounds, dtype=float)
        self._arrays: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    @classmethod
    def once(cls, hessian_diagonal: np.ndarray, linear: np.ndarray, matrix: np.ndarray, upper: np.ndarray,
             lower_bounds: np.ndarray, upper_bounds: np.ndarray) -> tuple[np.ndarray | None, str, int]:
        """min 1/2 z' diag(H) z + f' z  s.t.  matrix z <= upper, lower_bounds <= z <= upper_bounds,
        for a QP solved only once (the fallback's): (z or None, status, iterations)."""
        return cls(hessian_diagonal, lower_bounds, upper_bounds).solve(linear, matrix, upper)

    @timed(SOLVE)
    def solve(self, linear: np.ndarray, matrix: np.ndarray,
              upper: np.ndarray) -> tuple[np.ndarray | None, str, int]:
        """(z or None, status, iterations) for rows ``matrix z <= upper``."""
        count = len(upper)
        arrays = self._arrays.get(count)
        if arrays is None:  # per row count: the senses and both bound vectors, the fixed parts filled in
            bounds = len(self._upper_bounds)
            arrays = self._arrays[count] = (np.zeros(bounds + count, dtype=np.intc),
                                            np.concatenate((self._upper_bounds, np.zeros(count))),
                                            np.concatenate((self._lower_bounds, np.full(count, -INFINITY))))
        sense, bupper, blower = arrays
        bupper[len(self._upper_bounds):] = upper
        z, _, exitflag, info = daqp.solve(self._hessian, linear,
                                          matrix if matrix.flags.c_contiguous else np.ascontiguousarray(matrix),
                                          bupper, blower, sense, **DAQP_SETTINGS)
        status = _DAQP_EXIT.get(exitflag) or f'daqp exit flag {exitflag}'
        if status != SOLVED or z is None or not all(map(math.isfinite, z.tolist())):
            return None, status, int(info['iterations'])
        return z, status, int(info['iterations'])


class OsqpWorkspace:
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
        self._lower = np.full(rows_total, -INFINITY)
        self._upper = np.full(rows_total, INFINITY)
        zeta = self.params.input_limit
        self._lower[capacity:capacity + n] = -zeta
        self._upper[capacity:capacity + n] = zeta
        self._lower[rows_total - 1] = 0.0
        p_diag = np.concatenate([np.full(n, 2.0), [2.0 * self.params.slack_weight]])
        import osqp  # only when selected: the import costs ~0.1 s
        import scipy.sparse as sparse

        self._solver = osqp.OSQP(algebra='builtin')
        settings = {k: v for k, v in OSQP_SETTINGS.items() if k != 'algebra'}
        a_matrix = sparse.csc_matrix((np.ones(len(row_idx)), (row_idx[order], col_idx[order])),
                                     shape=(rows_total, n + 1))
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
        self._upper[:self.capacity] = INFINITY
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
            return refined, SOLVED, iterations
        return (z, status, iterations) if status == SOLVED else (None, status, iterations)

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
