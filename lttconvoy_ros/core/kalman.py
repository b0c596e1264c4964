"""The model-based target estimator (``target_estimator: imm``, the
standoff formulation's default): an interacting multiple model filter over
Kalman filters on the Singer manoeuvring-target model, from a steady target
to one that manoeuvres at the class's bound (:class:`ImmTargetEstimator`).

Per axis the target's state is [position, velocity, acceleration], its
acceleration a first-order Markov process (R. A. Singer, "Estimating optimal
tracking filter performance for manned maneuvering targets", IEEE Trans.
AES, 1970)::

    d/dt a = -a / tau + w,   w white, spectral density 2 sigma_m^2 / tau

with sigma_m the model's acceleration bound (the class's,
``target_max_acceleration`` m/s^2, for the most agile model; the others
smaller, down to a small fraction of it) and tau the time it takes to
reach its speed bound at that acceleration (``target_max_speed / sigma_m``,
s): the process noise comes from the target's class, no gain is chosen by
hand. The measurement is the position, with the variance the message gives
(a PoseWithCovarianceStamped's or an Odometry's covariance) or
``target_position_noise`` (m, one standard deviation). Each filter's gain
trades lag against noise by itself, and the IMM weighs them by how well
each predicted the measurements. Discretized exactly for each step (Van
Loan's method, C. F. Van Loan, "Computing integrals involving the matrix
exponential", IEEE Trans. AC, 1978).

What it guarantees: each filter is the minimum-variance estimate for a
target that moves as its model says, and the IMM the standard approximation
of the optimal one over them; a target that accelerates steadily, or
turns, is followed without the constant-velocity model's steady lag a / chi2.
How close it comes to the best hand-tuned observer gains: docs/estimator.md.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from .estimator import TRANSITION_GRID_NS, RemainderExponential, TargetVelocityEstimator, small_expm
from .params import ConvoyParams
from .vocabulary import TargetEstimatorKind

# A target whose class leaves its bounds out (0) gets these: its speed bound
# the fastest a fleet can escort (the estimate's clamp), and the
# acceleration that takes it there from rest in this many seconds.
DEFAULT_SPEED_UP_S = 4.0
# The IMM's models: how many, spaced geometrically from a steady target's
# acceleration bound (this fraction of the class's) to the class's; how long
# (s) the target stays in a mode on average (long against a run: a switch is
# rare, so noise does not pass for one); the least probability a mode keeps
# (so that it can take over again at once). With two models a gentle
# sustained turn (a fifth of the bound) fits neither and the estimate
# wanders between them: docs/estimator.md measures the choice.
MODELS = 4
STEADY_ACCELERATION_RATIO = 0.002
MODE_DWELL_S = 300.0
PROBABILITY_FLOOR = 1e-4


def target_bounds(params: ConvoyParams) -> tuple[float, float]:
    """(speed bound m/s, acceleration bound m/s^2) of the target's class:
    the parameters', or derived from zeta (:data:`DEFAULT_SPEED_UP_S`)."""
    speed = params.target_max_speed or params.estimate_limit_ratio * params.input_limit
    acceleration = params.target_max_acceleration or speed / DEFAULT_SPEED_UP_S
    return float(speed), float(acceleration)


def model_bounds(acceleration_mps2: float) -> tuple[float, ...]:
    """The models' acceleration bounds (m/s^2), steadiest first: spaced
    geometrically from ``STEADY_ACCELERATION_RATIO`` of the class's bound to
    the whole of it, so that every acceleration in between is within the
    same factor of one model's."""
    return tuple(float(acceleration_mps2 * STEADY_ACCELERATION_RATIO ** (1.0 - k / (MODELS - 1)))
                 for k in range(MODELS))


@lru_cache(maxsize=256)
def _mode_chain(step_ns: int) -> np.ndarray:
    """The modes' Markov chain over one step of ``step_ns`` ns, [from, to]:
    the target leaves its mode at the rate 1 / ``MODE_DWELL_S``, to any other alike."""
    switch = 1.0 - np.exp(-step_ns * 1e-9 / MODE_DWELL_S)
    chain = np.full((MODELS, MODELS), switch / (MODELS - 1))
    np.fill_diagonal(chain, 1.0 - switch)
    return chain


def singer_transitions(speed_mps: float, bounds_mps2: tuple[float, ...], step_ns: int) -> tuple[np.ndarray, np.ndarray]:
    """(F, Q) of one step of ``step_ns`` ns of the Singer model at each
    acceleration bound, stacked (M x 3 x 3). As the observer's transition
    (a node's stamps jitter, so a step length is often new): the whole
    milliseconds from a cache, the remainder d from a short series, joined
    exactly (F = F_d F_g, Q = F_d Q_g F_d^T + Q_d)."""
    whole = step_ns - step_ns % TRANSITION_GRID_NS
    transitions, noises = _singer_grid(speed_mps, bounds_mps2, whole)
    if whole == step_ns:
        return transitions, noises
    rest_transitions, rest_noises = _from_van_loan(_singer_remainder(speed_mps, bounds_mps2)((step_ns - whole) * 1e-9))
    return rest_transitions @ transitions, \
        rest_transitions @ noises @ rest_transitions.swapaxes(1, 2) + rest_noises


@lru_cache(maxsize=256)
def _singer_grid(speed_mps: float, bounds_mps2: tuple[float, ...], step_ns: int) -> tuple[np.ndarray, np.ndarray]:
    """(F, Q) of each model over a whole number of milliseconds (``step_ns``), cached."""
    return _from_van_loan(small_expm(_singer_van_loan_matrix(speed_mps, bounds_mps2) * (step_ns * 1e-9)))


@lru_cache(maxsize=16)
def _singer_remainder(speed_mps: float, bounds_mps2: tuple[float, ...]) -> RemainderExponential:
    """The Van Loan exponential of each model over a remainder under a millisecond."""
    return RemainderExponential(_singer_van_loan_matrix(speed_mps, bounds_mps2))


def _singer_van_loan_matrix(speed_mps: float, bounds_mps2: tuple[float, ...]) -> np.ndarray:
    """(M, 6, 6) per second: Van Loan's matrix [[-A, W], [0, A^T]] of each
    model (A its system matrix, W its process noise's spectral density)."""
    bounds = np.asarray(bounds_mps2, dtype=float)
    taus = speed_mps / bounds
    system = np.zeros((len(taus), 3, 3))
    system[:, 0, 1] = system[:, 1, 2] = 1.0
    system[:, 2, 2] = -1.0 / taus
    van_loan = np.zeros((len(taus), 6, 6))
    van_loan[:, :3, :3], van_loan[:, 3:, 3:] = -system, np.swapaxes(system, 1, 2)
    van_loan[:, 2, 5] = 2.0 * bounds ** 2 / taus
    return van_loan


def _from_van_loan(exponential: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(F, Q) of each model from the exponential of its Van Loan matrix times the step."""
    transitions = exponential[:, 3:, 3:].swapaxes(1, 2)
    covariances = transitions @ exponential[:, :3, 3:]
    return transitions, 0.5 * (covariances + covariances.swapaxes(1, 2))


class ImmTargetEstimator(TargetVelocityEstimator):
    """:class:`TargetVelocityEstimator`'s interface, with an interacting
    multiple model filter (IMM: H. A. P. Blom and Y. Bar-Shalom, "The
    interacting multiple model algorithm for systems with Markovian switching
    coefficients", IEEE Trans. AC, 1988) over ``MODELS`` Singer models in
    place of the paper's observer, from a steady target (its acceleration at
    most ``STEADY_ACCELERATION_RATIO`` of the bound: standing, or driving
    straight at a constant speed) to a manoeuvring one (turning, speeding up,
    stopping: the whole bound), their bounds spaced geometrically in between
    (:func:`model_bounds`). Each measurement weighs them by how well they
    predicted it, so the estimate is smooth while the target drives steadily
    and fast while it manoeuvres; the target switches between them as a
    Markov chain that stays in a mode ``MODE_DWELL_S`` on average. Each
    axis keeps its own covariances (the mixing's spread differs by axis)."""

    def __init__(self, params: ConvoyParams, batch: int | None = None) -> None:
        self._speed, self._acceleration = target_bounds(params)
        self._default_variance = params.target_position_noise ** 2
        self._bounds = model_bounds(self._acceleration)
        super().__init__(params, batch)

    def reset(self) -> None:
        super().reset()
        self._states: np.ndarray | None = None          # ([B,] M, 3, n) per model
        self._covariances: np.ndarray | None = None     # ([B,] M, n, 3, 3)
        self._probabilities: np.ndarray = np.full(MODELS, 1.0 / MODELS)  # ([B,] M)

    @property
    def mode_probabilities(self) -> np.ndarray:
        """([B,] M) how likely each model is, steadiest first, given the measurements so far."""
        return self._probabilities.copy()

    def _variance(self, variance: float | np.ndarray | None) -> float | np.ndarray:
        """The measurement's variance (m^2; a batch: one per target, or one
        for all): the one given (0 for an exact one), else the parameter's."""
        if variance is None:
            return max(self._default_variance, 1e-12)
        if np.ndim(variance):
            return np.maximum(np.where(np.asarray(variance) >= 0, variance, self._default_variance), 1e-12)
        # An exact measurement: the filter follows it, without dividing by 0.
        return max(float(variance) if variance >= 0 else self._default_variance, 1e-12)

    def _start(self, position: np.ndarray, variance: float | None) -> None:
        super()._start(position, variance)
        assert self._state is not None
        n, leading = position.shape[-1], position.shape[:-1]
        start = np.zeros(leading + (3, 3))
        start[..., 0, 0], start[..., 1, 1], start[..., 2, 2] = self._variance(variance), self._speed ** 2, \
            self._acceleration ** 2
        self._states = np.repeat(self._state[..., None, :, :], MODELS, axis=-3)
        self._covariances = np.broadcast_to(start[..., None, None, :, :], leading + (MODELS, n, 3, 3)).copy()
        self._probabilities = np.full(leading + (MODELS,), 1.0 / MODELS)

    def _advance(self, step_ns: int, position: np.ndarray, last: np.ndarray, variance: float | None) -> np.ndarray:
        """Long because the IMM's cycle (mixing, every model's Kalman step, the
        modes' update) is one piece of arithmetic, written once for one target
        and a batch alike (the leading axes)."""
        assert self._states is not None and self._covariances is not None
        measured = np.asarray(self._variance(variance))[..., None, None]          # ([B,] 1, 1): by model, axis
        states, covariances, probabilities = self._states, self._covariances, self._probabilities
        # Mixing: each model starts from the others' estimates, weighed by
        # how likely the target switched from them within the step.
        chain = _mode_chain(step_ns)                                                # [from, to]
        predicted_modes = probabilities @ chain
        weights_to = (chain * (probabilities[..., :, None] / predicted_modes[..., None, :])).swapaxes(-1, -2)
        flat = states.shape[:-2] + (-1,)
        mixed = (weights_to @ states.reshape(flat)).reshape(states.shape)
        # The spread of the estimates mixed in, ([B,] to, n, from, 3): its weighted outer products in one matmul.
        spread = (states[..., None, :, :, :] - mixed[..., :, None, :, :]).swapaxes(-1, -2).swapaxes(-3, -2)
        mixed_covariances = (weights_to @ covariances.reshape(covariances.shape[:-3] + (-1,))) \
            .reshape(covariances.shape) + (spread * weights_to[..., :, None, :, None]).swapaxes(-1, -2) @ spread
        # Every model's Kalman step at once: transitions (M, 3, 3).
        transitions, noises = singer_transitions(self._speed, self._bounds, step_ns)
        states = transitions @ mixed
        covariances = transitions[:, None] @ mixed_covariances @ transitions.swapaxes(1, 2)[:, None] \
            + noises[:, None]
        innovations = position[..., None, :] - states[..., 0, :]                    # ([B,] M, n)
        innovation_variances = covariances[..., 0, 0] + measured                    # ([B,] M, n)
        gains = covariances[..., :, 0] / innovation_variances[..., None]            # ([B,] M, n, 3)
        states = states + gains.swapaxes(-1, -2) * innovations[..., None, :]
        # Joseph's form: the covariances stay symmetric and positive.
        keep = np.broadcast_to(np.eye(3), covariances.shape).copy()
        keep[..., :, 0] -= gains
        covariances = keep @ covariances @ keep.swapaxes(-1, -2) \
            + measured[..., None, None] * gains[..., :, None] * gains[..., None, :]
        log_likelihood = -0.5 * (innovations ** 2 / innovation_variances
                                 + np.log(2.0 * np.pi * innovation_variances)).sum(axis=-1)
        posterior = np.log(np.maximum(predicted_modes, 1e-300)) + log_likelihood
        posterior = np.exp(posterior - posterior.max(axis=-1, keepdims=True))
        probabilities = np.maximum(posterior / posterior.sum(axis=-1, keepdims=True), PROBABILITY_FLOOR)
        self._probabilities = probabilities / probabilities.sum(axis=-1, keepdims=True)
        self._states, self._covariances = states, covariances
        return (self._probabilities[..., None, :] @ states.reshape(flat)).reshape(states.shape[:-3] + states.shape[-2:])

    def acceleration(self) -> np.ndarray:
        """The filter's acceleration estimate (m/s^2); zeros with a known velocity or before a measurement."""
        if self._state is None or self._known_velocity is not None:
            return self._zeros()
        return self._state[..., 2, :].copy()

    def predicted_target(self, stamp_ns: int) -> np.ndarray:
        """The last measured position moved on by the estimated velocity and
        acceleration to ``stamp_ns`` (m)."""
        if self._known_velocity is not None or self._state is None:
            return super().predicted_target(stamp_ns)
        age_s = max(0, int(stamp_ns) - int(self._last_stamp_ns or 0)) * 1e-9
        return self._last_position + self.velocity() * age_s + 0.5 * self.acceleration() * age_s ** 2


def make_target_estimator(params: ConvoyParams, batch: int | None = None) -> TargetVelocityEstimator:
    """The estimator ``target_estimator`` names: the paper's observer
    ('observer'), the IMM filter ('imm'), or the formulation's own ('auto',
    the default: :attr:`~.params.ConvoyParams.estimator_kind`)."""
    if params.estimator_kind is TargetEstimatorKind.IMM:
        return ImmTargetEstimator(params, batch)
    return TargetVelocityEstimator(params, batch)
