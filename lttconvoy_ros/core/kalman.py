"""The model-based target estimator (``target_estimator: imm``): an
interacting multiple model filter over two Kalman filters on the Singer
manoeuvring-target model (:class:`ImmTargetEstimator`).

Per axis the target's state is [position, velocity, acceleration], its
acceleration a first-order Markov process (R. A. Singer, "Estimating optimal
tracking filter performance for manned maneuvering targets", IEEE Trans.
AES, 1970)::

    d/dt a = -a / tau + w,   w white, spectral density 2 sigma_m^2 / tau

with sigma_m the target's acceleration bound (``target_max_acceleration``,
m/s^2; the steady model a small fraction of it) and tau the time it takes to
reach its speed bound at that acceleration (``target_max_speed / sigma_m``,
s): the process noise comes from the target's class, no gain is chosen by
hand. The measurement is the position, with the variance the message gives
(a PoseWithCovarianceStamped's or an Odometry's covariance) or
``target_position_noise`` (m, one standard deviation). Each filter's gain
trades lag against noise by itself, and the IMM weighs the two by how well
each predicted the measurements. Discretized exactly for each step (Van
Loan's method, C. F. Van Loan, "Computing integrals involving the matrix
exponential", IEEE Trans. AC, 1978).

What it guarantees: each filter is the minimum-variance estimate for a
target that moves as its model says, and the IMM the standard approximation
of the optimal one over the two; a target that accelerates steadily, or
turns, is followed without the constant-velocity model's steady lag a / chi2.
How close it comes to the best hand-tuned observer gains: docs/estimator.md.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from .estimator import TargetVelocityEstimator, small_expm
from .params import ConvoyParams
from .vocabulary import TargetEstimatorKind

# A target whose class leaves its bounds out (0) gets these: its speed bound
# the fastest a fleet can escort (the estimate's clamp), and the
# acceleration that takes it there from rest in this many seconds.
DEFAULT_SPEED_UP_S = 4.0
# The IMM's models: a steady target's acceleration bound, as a fraction of
# the class's; how long (s) the target stays in a mode on average; the least
# probability a mode keeps (so that it can take over again at once).
MODELS = 2
STEADY_ACCELERATION_RATIO = 0.002
MODE_DWELL_S = 30.0
PROBABILITY_FLOOR = 1e-4


def target_bounds(params: ConvoyParams) -> tuple[float, float]:
    """(speed bound m/s, acceleration bound m/s^2) of the target's class:
    the parameters', or derived from zeta (:data:`DEFAULT_SPEED_UP_S`)."""
    speed = params.target_max_speed or params.estimate_limit_ratio * params.input_limit
    acceleration = params.target_max_acceleration or speed / DEFAULT_SPEED_UP_S
    return float(speed), float(acceleration)


@lru_cache(maxsize=256)
def singer_transition(speed_mps: float, acceleration_mps2: float, step_ns: int) -> tuple[np.ndarray, np.ndarray]:
    """(F, Q) of one step of ``step_ns`` ns of the Singer model (3 x 3)."""
    tau = speed_mps / acceleration_mps2
    system = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0 / tau]])
    noise = np.zeros((3, 3))
    noise[2, 2] = 2.0 * acceleration_mps2 ** 2 / tau
    step_s = step_ns * 1e-9
    van_loan = np.zeros((6, 6))
    van_loan[:3, :3], van_loan[:3, 3:], van_loan[3:, 3:] = -system, noise, system.T
    exponential = small_expm(van_loan * step_s)
    transition = exponential[3:, 3:].T
    covariance = transition @ exponential[:3, 3:]
    return transition, 0.5 * (covariance + covariance.T)


class ImmTargetEstimator(TargetVelocityEstimator):
    """:class:`TargetVelocityEstimator`'s interface, with an interacting
    multiple model filter (IMM: H. A. P. Blom and Y. Bar-Shalom, "The
    interacting multiple model algorithm for systems with Markovian switching
    coefficients", IEEE Trans. AC, 1988) over two Singer models in place of
    the paper's observer: a steady target (its acceleration at most
    ``STEADY_ACCELERATION_RATIO`` of the bound: standing, or driving straight
    at a constant speed) and a manoeuvring one (turning, speeding up,
    stopping: the whole bound). Each measurement weighs the two by how well
    they predicted it, so the estimate is smooth while the target drives
    steadily and fast while it manoeuvres; the target switches between them
    as a Markov chain that stays in a mode ``MODE_DWELL_S`` on average. Each
    axis keeps its own covariances (the mixing's spread differs by axis)."""

    def __init__(self, params: ConvoyParams) -> None:
        self._speed, self._acceleration = target_bounds(params)
        self._default_variance = params.target_position_noise ** 2
        self._bounds = (STEADY_ACCELERATION_RATIO * self._acceleration, self._acceleration)
        super().__init__(params)

    def reset(self) -> None:
        super().reset()
        self._states: np.ndarray | None = None          # (M, 3, n) per model
        self._covariances: np.ndarray | None = None     # (M, n, 3, 3)
        self._probabilities = np.full(MODELS, 1.0 / MODELS)

    @property
    def manoeuvre_probability(self) -> float:
        """How likely the manoeuvring model is, given the measurements so far."""
        return float(self._probabilities[1])

    def _variance(self, variance: float | None) -> float:
        """The measurement's variance (m^2): the one given (0 for an exact one), else the parameter's."""
        given = self._default_variance if variance is None or not variance >= 0 else variance
        return max(float(given), 1e-12)  # an exact measurement: the filter follows it, without dividing by 0

    def _start(self, position: np.ndarray, variance: float | None) -> None:
        super()._start(position, variance)
        n = len(position)
        start = np.diag([self._variance(variance), self._speed ** 2, self._acceleration ** 2])
        self._states = np.repeat(np.vstack([position, np.zeros((2, n))])[None], MODELS, axis=0)
        self._covariances = np.broadcast_to(start, (MODELS, n, 3, 3)).copy()
        self._probabilities = np.full(MODELS, 1.0 / MODELS)

    def _advance(self, step_ns: int, position: np.ndarray, last: np.ndarray, variance: float | None) -> np.ndarray:
        assert self._states is not None and self._covariances is not None
        measured = self._variance(variance)
        # Mixing: each model starts from the others' estimates, weighed by
        # how likely the target switched from them within the step.
        switch = 1.0 - np.exp(-step_ns * 1e-9 / MODE_DWELL_S)
        chain = np.array([[1.0 - switch, switch], [switch, 1.0 - switch]])   # [from, to]
        predicted_modes = self._probabilities @ chain
        weights = chain * self._probabilities[:, None] / predicted_modes[None, :]  # [from, to]
        mixed = np.einsum('ij,ikn->jkn', weights, self._states)
        spread = self._states[:, None] - mixed[None]                             # (from, to, 3, n)
        mixed_covariances = np.einsum('ij,inkl->jnkl', weights, self._covariances) \
            + np.einsum('ij,ijkn,ijln->jnkl', weights, spread, spread)
        states, covariances, log_likelihood = np.empty_like(mixed), np.empty_like(mixed_covariances), np.empty(MODELS)
        for model, bound in enumerate(self._bounds):
            transition, noise = singer_transition(self._speed, bound, step_ns)
            state = transition @ mixed[model]
            covariance = transition @ mixed_covariances[model] @ transition.T + noise     # (n, 3, 3)
            innovation = position - state[0]                                              # (n,)
            innovation_variance = covariance[:, 0, 0] + measured                          # (n,)
            gain = covariance[:, :, 0] / innovation_variance[:, None]                     # (n, 3)
            states[model] = state + gain.T * innovation[None, :]
            # Joseph's form: the covariance stays symmetric and positive.
            keep = np.broadcast_to(np.eye(3), covariance.shape).copy()
            keep[:, :, 0] -= gain
            covariances[model] = keep @ covariance @ np.swapaxes(keep, 1, 2) \
                + measured * np.einsum('nk,nl->nkl', gain, gain)
            log_likelihood[model] = -0.5 * float(np.sum(innovation ** 2 / innovation_variance
                                                        + np.log(2.0 * np.pi * innovation_variance)))
        posterior = np.log(np.maximum(predicted_modes, 1e-300)) + log_likelihood
        posterior = np.exp(posterior - posterior.max())
        self._probabilities = np.maximum(posterior / posterior.sum(), PROBABILITY_FLOOR)
        self._probabilities /= self._probabilities.sum()
        self._states, self._covariances = states, covariances
        return np.einsum('j,jkn->kn', self._probabilities, states)

    def acceleration(self) -> np.ndarray:
        """The filter's acceleration estimate (m/s^2); zeros with a known velocity or before a measurement."""
        if self._state is None or self._known_velocity is not None:
            return np.zeros(self.params.dimension)
        return self._state[2].copy()

    def predicted_target(self, stamp_ns: int) -> np.ndarray:
        """The last measured position moved on by the estimated velocity and
        acceleration to ``stamp_ns`` (m)."""
        if self._known_velocity is not None or self._state is None:
            return super().predicted_target(stamp_ns)
        age_s = max(0, int(stamp_ns) - int(self._last_stamp_ns or 0)) * 1e-9
        return self._last_position + self.velocity() * age_s + 0.5 * self.acceleration() * age_s ** 2


def make_target_estimator(params: ConvoyParams) -> TargetVelocityEstimator:
    """The estimator ``target_estimator`` names: the paper's observer
    ('observer', the default) or the IMM filter ('imm')."""
    if TargetEstimatorKind(params.target_estimator) is TargetEstimatorKind.IMM:
        return ImmTargetEstimator(params)
    return TargetVelocityEstimator(params)
