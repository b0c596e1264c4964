"""Position-only target velocity estimator: eq. (example_estimator) of the
paper, optionally with an acceleration state.

Per axis, with measured target position x_d and e = x_hat - x_d::

    d/dt x_hat = -chi1 e + v_hat
    d/dt v_hat = -chi1 chi2 e + a_hat
    d/dt a_hat = -chi1 chi2 chi3 e

With chi3 = 0 (the default) a_hat stays 0 and this is the paper's
estimator: for a constant-velocity target v_hat -> v_d exponentially, but a
target accelerating at a leaves v_hat behind by a / chi2 (m/s), which the
standoff formulation turns into a centroid error of about a / centring_gain.
With 0 < chi3 < chi1 (the characteristic polynomial s^3 + chi1 s^2 +
chi1 chi2 s + chi1 chi2 chi3 is then Hurwitz) the estimator follows a
constant acceleration without a steady error, and a target on a circle with
a small one.

Discretization is exact for variable time steps: between two measurement
stamps the target position is taken as the straight line joining the two
measurements (first-order hold), and the linear ODE is integrated in closed
form with a matrix exponential. For a constant-velocity target this is the
continuous-time estimator sampled without any discretization error.

The estimate handed to the controller is clamped to
``estimate_limit_ratio * zeta`` in infinity norm (Assumption 2 asks
|v_hat|_inf < zeta); the internal state is not clamped, so the linear error
dynamics (and their convergence) are untouched.
"""

from __future__ import annotations

from collections import deque
from functools import lru_cache

import numpy as np

from .errors import ConvoyInputError
from .geometry import as_point, as_points
from .params import ConvoyParams, validate
from .profiling import ESTIMATOR, timed

# Below this magnitude (m, m/s) no step of the state update can overflow,
# so the update runs without numpy's error-state guard (a sizeable part of
# a node's estimator step); beyond it the guarded update, whose overflow
# restarts the estimate.
UNGUARDED_MAGNITUDE = 1e100
# turn_rate(): the window v_hat's turn is fitted over (s: long against the
# measurement noise, short against a car's heading dynamics, tens of seconds;
# its lag on a changing turn is half of it), and the speed (m/s) below which
# a direction of travel is noise.
TURN_WINDOW_S = 4.0
TURN_MIN_SPEED_MPS = 0.01


def small_expm(matrix: np.ndarray) -> np.ndarray:
    """exp(matrix) of a small square matrix, or of each of a stack of them
    (..., k, k): scaling and squaring with an 18-term Taylor series (to
    double precision once the scaled norm is <= 1/2; tested against
    scipy.linalg.expm). Importing scipy.linalg for the estimator's 5 x 5
    exponential took 40 % of a node's start-up."""
    norm = float(np.abs(matrix).sum(axis=-2).max())
    squarings = max(0, int(np.ceil(np.log2(norm / 0.5)))) if norm > 0.5 else 0
    scaled = matrix / (2.0 ** squarings)
    identity = np.broadcast_to(np.eye(matrix.shape[-1]), matrix.shape)
    result, term = identity.copy(), identity
    for k in range(1, 19):
        term = term @ scaled / k
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result


# Steps are split at whole multiples of this (ns): the exponential of the
# whole part is cached, the remainder's is a short series (a real target's
# stamps jitter, and a full exponential per message cost ~0.1 ms).
TRANSITION_GRID_NS = 1_000_000
SHORT_SERIES_NORM = 0.01


# The remainder's series: powers 0 to SERIES_ORDER of the matrix.
SERIES_ORDER = 5


class RemainderExponential:
    """exp(A d) of a fixed matrix A (per second; or a stack of them) for
    remainders d of under ``TRANSITION_GRID_NS``: its Taylor series to the
    fifth power, sum_k (A^k / k!) d^k, with the terms A^k / k! computed
    once, so that a step costs one product of the powers of d with them.
    The series is exact to rounding while the 1-norm of A d is at most
    ``SHORT_SERIES_NORM`` (the error is below 1.4e-15 of it); for a matrix
    whose norm over a whole grid step exceeds it (very large gains),
    :func:`small_expm` of A d instead."""

    def __init__(self, rate_matrix: np.ndarray) -> None:
        self.rate_matrix = np.asarray(rate_matrix, dtype=float)
        grid_norm = float(np.abs(self.rate_matrix).sum(axis=-2).max()) * TRANSITION_GRID_NS * 1e-9
        self.terms: np.ndarray | None = None
        if grid_norm <= SHORT_SERIES_NORM:
            term = np.broadcast_to(np.eye(self.rate_matrix.shape[-1]), self.rate_matrix.shape)
            terms = [term]
            for k in range(1, SERIES_ORDER + 1):
                term = term @ self.rate_matrix / k
                terms.append(term)
            self.terms = np.stack(terms).reshape(SERIES_ORDER + 1, -1)   # (k, every entry)

    def __call__(self, seconds: float) -> np.ndarray:
        """exp(A seconds), for 0 <= seconds < the grid step."""
        if self.terms is None:
            return small_expm(self.rate_matrix * seconds)
        powers = seconds ** np.arange(SERIES_ORDER + 1)
        return (powers @ self.terms).reshape(self.rate_matrix.shape)


@lru_cache(maxsize=16)
def _augmented(chi1: float, chi2: float, chi3: float) -> np.ndarray:
    """The 5 x 5 matrix of the estimator with the first-order hold: the
    states x_hat, v_hat, a_hat, then the held position and its slope."""
    gains = np.array([chi1, chi1 * chi2, chi1 * chi2 * chi3])
    augmented = np.zeros((5, 5))
    augmented[:3, 0] = -gains
    augmented[0, 1] = augmented[1, 2] = 1.0
    augmented[:3, 3] = gains
    augmented[3, 4] = 1.0
    return augmented


@lru_cache(maxsize=256)
def _grid_exponential(chi1: float, chi2: float, chi3: float, step_ns: int) -> np.ndarray:
    """exp(augmented h) for h = ``step_ns`` ns."""
    return small_expm(_augmented(chi1, chi2, chi3) * (step_ns * 1e-9))


@lru_cache(maxsize=16)
def _remainder_exponential(chi1: float, chi2: float, chi3: float) -> RemainderExponential:
    return RemainderExponential(_augmented(chi1, chi2, chi3))


def _transition(chi1: float, chi2: float, chi3: float, step_ns: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Phi, Gamma0, Gamma1) of one first-order-hold step of ``step_ns`` nanoseconds.

    z(t + h) = Phi z(t) + Gamma0 x_d(t) + Gamma1 * slope, with slope the
    target velocity along the segment (m/s) and z = [x_hat, v_hat, a_hat].
    Exact: exp(M (g + d)) = exp(M g) exp(M d) for the grid part g and the
    remainder d < 1 ms (:class:`RemainderExponential`).
    """
    whole = step_ns - step_ns % TRANSITION_GRID_NS
    exponential = _grid_exponential(chi1, chi2, chi3, whole)
    if whole != step_ns:
        exponential = exponential @ _remainder_exponential(chi1, chi2, chi3)((step_ns - whole) * 1e-9)
    return exponential[:3, :3], exponential[:3, 3], exponential[:3, 4]


class TargetVelocityEstimator:
    """One robot's estimator of the target velocity from stamped positions.

    With ``batch`` = B, B independent estimators of B targets measured at
    the same stamps, stepped together (the offline simulator's runs side by
    side): positions, estimates and turn rates then carry a leading axis of
    B; the arithmetic is the same, element by element."""

    def __init__(self, params: ConvoyParams, batch: int | None = None) -> None:
        self.params = validate(params)
        self.batch = batch
        self._state: np.ndarray | None = None        # ([B,] 3, n): rows x_hat, v_hat, a_hat
        self._last_position: np.ndarray | None = None
        self._last_stamp_ns: int | None = None
        self._known_velocity: np.ndarray | None = None
        # By step length (ns): (Phi, Gamma0 as a column, Gamma1 as a column).
        self._transitions: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._limit = self.params.estimate_limit_ratio * self.params.input_limit
        self.reset()

    @property
    def initialized(self) -> bool:
        return self._state is not None

    @property
    def last_stamp_ns(self) -> int | None:
        """Stamp of the last accepted measurement, nanoseconds."""
        return self._last_stamp_ns

    @property
    def last_position(self) -> np.ndarray | None:
        """Last accepted target position, metres (a copy)."""
        return None if self._last_position is None else self._last_position.copy()

    def reset(self) -> None:
        """Forget everything (e.g. after the target stream was lost)."""
        self._state = None
        self._last_position = None
        self._last_stamp_ns = None
        self._known_velocity = None
        self._clamped: np.ndarray | None = None  # velocity(), until the next measurement
        self._recent: deque[tuple[int, np.ndarray]] = deque()  # (stamp ns, v_hat) over TURN_WINDOW_S

    @timed(ESTIMATOR)
    def update(self, stamp_ns: int, position: object, known_velocity: object | None = None,
               position_variance: float | None = None) -> bool:
        """Feed one measurement; returns False (and changes nothing) if its stamp
        is not newer than the last one (duplicate or out of order).

        ``known_velocity`` (m/s), when given, is used as the estimate instead of
        the observer's (the target publishes its velocity);
        ``position_variance`` (m^2): the measurement's, where the message
        gives one (the IMM filter's; the paper's observer has no use for it).
        """
        n = self.params.dimension
        if self.batch is None:
            x_d = as_point(position, n, 'target position')
            velocity = None if known_velocity is None else as_point(known_velocity, n, 'target velocity')
        else:
            x_d = as_points(position, n, 'target positions')
            velocity = None if known_velocity is None else as_points(known_velocity, n, 'target velocities')
            if len(x_d) != self.batch or (velocity is not None and velocity.shape != x_d.shape):
                raise ConvoyInputError(f'a batch of {self.batch} estimators takes {self.batch} target positions '
                                       f'(and velocities), got {len(x_d)}')
        stamp_ns = int(stamp_ns)
        if self._last_stamp_ns is not None and stamp_ns <= self._last_stamp_ns:
            return False
        if self._state is None or self._last_stamp_ns is None or self._last_position is None:
            self._start(x_d, position_variance)
        else:
            step_ns = stamp_ns - self._last_stamp_ns
            last = self._last_position
            if max(map(abs, self._state.ravel().tolist() + x_d.ravel().tolist() + last.ravel().tolist())) \
                    < UNGUARDED_MAGNITUDE:
                self._state = self._advance(step_ns, x_d, last, position_variance)
            else:
                with np.errstate(all='ignore'):  # an overflow is caught below
                    state = self._advance(step_ns, x_d, last, position_variance)
                # A state that overflowed (an absurd measurement got through) starts
                # again from this measurement instead of poisoning every later step.
                if np.isfinite(state).all():
                    self._state = state
                else:
                    self._start(x_d, position_variance)
        self._last_position = x_d
        self._last_stamp_ns = stamp_ns
        self._known_velocity = velocity
        self._clamped = None
        if n == 2 and self._state is not None:
            self._recent.append((stamp_ns, self._state[..., 1, :].copy()))
            while len(self._recent) > 2 and stamp_ns - self._recent[1][0] >= TURN_WINDOW_S * 1e9:
                self._recent.popleft()
        return True

    def _start(self, position: np.ndarray, variance: float | None) -> None:
        """The state at the first measurement (or after an overflow): there, at rest."""
        self._state = np.zeros(position.shape[:-1] + (3, position.shape[-1]))
        self._state[..., 0, :] = position

    def _advance(self, step_ns: int, position: np.ndarray, last: np.ndarray, variance: float | None) -> np.ndarray:
        """The state at a new measurement ``step_ns`` ns after the last one
        (the observer's exact first-order-hold step)."""
        phi, gamma0, gamma1 = self._transition(step_ns)
        slope = (position - last) / (step_ns * 1e-9)
        return phi @ self._state + gamma0 * last[..., None, :] + gamma1 * slope[..., None, :]

    def _transition(self, step_ns: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Phi, Gamma0, Gamma1) of a step of ``step_ns`` ns, the Gammas as
        columns (the last 64 step lengths kept: a node's jitter by a few)."""
        cached = self._transitions.get(step_ns)
        if cached is None:
            phi, gamma0, gamma1 = _transition(self.params.chi1, self.params.chi2, self.params.chi3, step_ns)
            if len(self._transitions) >= 64:
                self._transitions.clear()
            cached = self._transitions[step_ns] = (phi, gamma0[:, None], gamma1[:, None])
        return cached

    def raw_velocity(self) -> np.ndarray:
        """The observer's unclamped v_hat (m/s); zeros before the first measurement."""
        if self._state is None:
            return self._zeros()
        return self._state[..., 1, :].copy()

    def _zeros(self) -> np.ndarray:
        """A velocity or acceleration of 0 for each target."""
        n = self.params.dimension
        return np.zeros(n) if self.batch is None else np.zeros((self.batch, n))

    def velocity(self) -> np.ndarray:
        """The estimate for the controller: v_hat (or the known velocity), m/s,
        clamped to |.|_inf <= estimate_limit_ratio * zeta."""
        if self._clamped is not None:
            return self._clamped.copy()
        if self._known_velocity is not None:
            source = self._known_velocity
        elif self._state is not None:
            source = self._state[..., 1, :]
        else:
            return self._zeros()
        limit = self._limit
        self._clamped = np.minimum(np.maximum(source, -limit), limit)  # np.clip, at a third of its cost
        return self._clamped.copy()

    def acceleration(self) -> np.ndarray:
        """The observer's a_hat (m/s^2); zeros with chi3 = 0 or before the first measurement."""
        if self._state is None or self._known_velocity is not None:
            return self._zeros()
        return self._state[..., 2, :].copy()

    def turn_rate(self) -> float | np.ndarray:
        """The target's estimated turn rate (rad/s, 2D, counter-clockwise
        positive): the least-squares slope of v_hat's direction over the last
        ``TURN_WINDOW_S`` of measurements (a fit over a window, not a
        per-step difference: the direction's change per step is mostly the
        measurement noise, amplified by 1 / |v_hat|). 0 in 3D, with a known
        velocity, below ``TURN_MIN_SPEED_MPS`` or before half a window of
        measurements. A batch: (B,), each target's."""
        none = 0.0 if self.batch is None else np.zeros(self.batch)
        if self.params.dimension != 2 or self._known_velocity is not None or len(self._recent) < 3:
            return none
        stamps = np.array([stamp for stamp, _ in self._recent], dtype=float) * 1e-9
        velocities = np.array([velocity for _, velocity in self._recent])     # (K, [B,] 2)
        if stamps[-1] - stamps[0] < 0.5 * TURN_WINDOW_S:
            return none
        slowest = np.min(np.sum(velocities * velocities, axis=-1), axis=0)
        directions = np.unwrap(np.arctan2(velocities[..., 1], velocities[..., 0]), axis=0)
        t = stamps - stamps.mean()
        rates = t @ (directions - directions.mean(axis=0)) / (t @ t)
        rates = np.where(slowest < TURN_MIN_SPEED_MPS ** 2, 0.0, rates)
        return float(rates) if self.batch is None else rates

    def position(self) -> np.ndarray:
        """The observer's x_hat, metres."""
        if self._state is None:
            raise ConvoyInputError('no target measurement received yet')
        return self._state[..., 0, :].copy()

    def predicted_target(self, stamp_ns: int) -> np.ndarray:
        """Last measured target position moved on by v_hat (and a_hat) to
        ``stamp_ns`` (metres). Used when the control tick is later than the last measurement.
        """
        if self._last_position is None or self._last_stamp_ns is None:
            raise ConvoyInputError('no target measurement received yet')
        age_s = max(0, int(stamp_ns) - self._last_stamp_ns) * 1e-9
        if self.params.chi3 == 0 or self._known_velocity is not None:  # a_hat is 0
            return self._last_position + self.velocity() * age_s
        return self._last_position + self.velocity() * age_s + 0.5 * self.acceleration() * age_s ** 2
