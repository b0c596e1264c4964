import math

import numpy as np
import pytest
from scipy.linalg import expm

from lttconvoy_ros.core.estimator import TargetVelocityEstimator, small_expm
from lttconvoy_ros.core.params import PAPER_2D, PAPER_3D

NS = 1_000_000_000


def feed(estimator, times_s, path):
    for t in times_s:
        estimator.update(int(round(t * NS)), path(t))


def test_constant_velocity_converges_exponentially():
    params = PAPER_3D
    v_d = np.array([1.0, -0.5, 0.2])
    estimator = TargetVelocityEstimator(params)
    errors = []
    for k in range(0, 401):
        t = k * 0.02
        estimator.update(int(round(t * NS)), np.array([3.0, 1.0, 0.0]) + v_d * t)
        errors.append(np.linalg.norm(estimator.raw_velocity() - v_d))
    errors = np.array(errors)
    # chi1 = 2, chi2 = 1: eigenvalues -1 +- 1j, so |e(t)| <= K exp(-t) |e(0)|.
    times = np.arange(401) * 0.02
    envelope = errors * np.exp(times) / np.linalg.norm(v_d)
    assert envelope[100:].max() <= 3.0
    assert errors[-1] < 1e-3 < errors[0]


def test_variable_steps_are_exact_for_a_constant_velocity_target():
    """The sampled estimator equals the continuous one: e(t) = expm(A t) e(0)."""
    params = PAPER_2D
    v_d = np.array([0.06, -0.03])
    rng = np.random.default_rng(1)
    stamps = np.concatenate([[0.0], np.cumsum(rng.uniform(0.01, 0.3, 60))])
    estimator = TargetVelocityEstimator(params)
    feed(estimator, stamps, lambda t: v_d * t)
    a = np.array([[-params.chi1, 1.0], [-params.chi1 * params.chi2, 0.0]])
    t_end = round(stamps[-1] * NS) / NS
    error = expm(a * t_end) @ np.vstack([np.zeros(2), -v_d])  # e(0): x_hat exact, v_hat = 0
    assert np.allclose(estimator.position() - v_d * t_end, error[0], atol=1e-9)
    assert np.allclose(estimator.raw_velocity() - v_d, error[1], atol=1e-9)


def test_circular_target_has_bounded_lag():
    params = PAPER_3D
    omega, radius = 0.1, 2.0
    def path(t):
        return np.array([6 + radius * math.cos(math.pi + omega * t), 10 + radius * math.sin(math.pi + omega * t), 0])
    def velocity(t):
        return radius * omega * np.array([-math.sin(math.pi + omega * t), math.cos(math.pi + omega * t), 0])
    estimator = TargetVelocityEstimator(params)
    lags = []
    for k in range(0, 3001):
        t = k * 0.02
        estimator.update(int(round(t * NS)), path(t))
        if t > 10:
            lags.append(np.linalg.norm(estimator.velocity() - velocity(t)))
    # Steady lag of a second-order observer on a ramp of the velocity: small and bounded.
    assert max(lags) < 0.02 * radius * omega * 10


def test_estimate_is_clamped_below_zeta_but_state_is_not():
    estimator = TargetVelocityEstimator(PAPER_2D)
    feed(estimator, np.arange(0, 20, 0.05), lambda t: np.array([0.5 * t, 0.0]))
    assert estimator.raw_velocity()[0] == pytest.approx(0.5, abs=1e-3)
    assert estimator.velocity()[0] == pytest.approx(0.95 * 0.2)


def test_duplicate_and_out_of_order_stamps_are_ignored():
    estimator = TargetVelocityEstimator(PAPER_2D)
    assert estimator.update(2 * NS, [0, 0])
    before = estimator.raw_velocity()
    assert not estimator.update(2 * NS, [5, 5])
    assert not estimator.update(1 * NS, [5, 5])
    assert np.array_equal(estimator.raw_velocity(), before)
    assert np.array_equal(estimator.last_position, [0, 0])


def test_known_velocity_overrides_the_observer():
    estimator = TargetVelocityEstimator(PAPER_2D)
    estimator.update(NS, [0, 0], known_velocity=[0.06, 0.0])
    assert np.allclose(estimator.velocity(), [0.06, 0.0])


def test_prediction_moves_the_last_measurement_on():
    estimator = TargetVelocityEstimator(PAPER_2D)
    estimator.update(NS, [1, 1], known_velocity=[0.1, 0.0])
    assert np.allclose(estimator.predicted_target(3 * NS), [1.2, 1.0])


def fed(params, position, duration_s=40.0, rate_hz=50.0):
    """An estimator fed position(t) at rate_hz for duration_s; returns it."""
    estimator = TargetVelocityEstimator(params)
    for k in range(int(duration_s * rate_hz) + 1):
        estimator.update(int(round(k * 1e9 / rate_hz)), position(k / rate_hz))
    return estimator


def test_the_acceleration_state_removes_the_lag_behind_a_constant_acceleration():
    """x(t) = a t^2 / 2: the paper's estimator lags by a / chi2, chi3 > 0 by nothing."""
    a = np.array([0.01, -0.005])
    params = PAPER_2D.replace(input_limit=10.0)
    truth = a * 40.0
    paper = fed(params, lambda t: 0.5 * a * t ** 2)
    assert np.allclose(truth - paper.raw_velocity(), a / params.chi2, rtol=0.02)
    tracking = fed(params.replace(chi3=0.5), lambda t: 0.5 * a * t ** 2)
    assert np.abs(tracking.raw_velocity() - truth).max() < 1e-4
    assert np.allclose(tracking.acceleration(), a, atol=1e-4)


def test_chi3_zero_is_the_papers_estimator():
    path = lambda t: np.array([np.cos(0.3 * t), np.sin(0.3 * t)])  # noqa: E731
    params = PAPER_2D.replace(input_limit=10.0)
    assert np.array_equal(fed(params, path).raw_velocity(), fed(params.replace(chi3=0.0), path).raw_velocity())
    assert np.all(fed(params, path).acceleration() == 0.0)


def test_fast_gains_with_the_acceleration_state_follow_a_turning_target():
    """The paper's 3D circle at omega = 0.5 (a = 0.5 m/s^2): the velocity error."""
    omega, radius = 0.5, 2.0
    path = lambda t: radius * np.array([np.cos(omega * t), np.sin(omega * t), 0.0])  # noqa: E731
    velocity = radius * omega * np.array([-np.sin(omega * 40.0), np.cos(omega * 40.0), 0.0])
    paper = fed(PAPER_3D, path)
    fast = fed(PAPER_3D.replace(chi1=8.0, chi2=4.0, chi3=2.0), path)
    assert np.linalg.norm(paper.raw_velocity() - velocity) > 0.3
    assert np.linalg.norm(fast.raw_velocity() - velocity) < 0.05


def test_an_unstable_acceleration_gain_is_refused():
    from lttconvoy_ros.core.errors import ConvoyParamError
    with pytest.raises(ConvoyParamError, match='chi3'):
        PAPER_2D.replace(chi3=PAPER_2D.chi1)


def test_the_transition_exponential_matches_scipy():
    """The estimator's own matrix exponential (no scipy.linalg at start-up)
    against scipy's, over the step lengths and gains a node meets."""
    for step_s in (1e-4, 0.01, 0.05, 0.2, 1.0):
        for chi1, chi2, chi3 in ((1.0, 1.0, 0.0), (8.0, 4.0, 2.0), (20.0, 10.0, 5.0), (0.5, 0.2, 0.0)):
            gains = np.array([chi1, chi1 * chi2, chi1 * chi2 * chi3])
            augmented = np.zeros((5, 5))
            augmented[:3, 0], augmented[:3, 3] = -gains, gains
            augmented[0, 1] = augmented[1, 2] = augmented[3, 4] = 1.0
            exact = expm(augmented * step_s)
            assert np.allclose(small_expm(augmented * step_s), exact, rtol=1e-12, atol=1e-12 * np.abs(exact).max())


@pytest.mark.parametrize('gains', [(2.0, 1.0, 0.0), (2.0, 1.0, 0.5), (8.0, 6.0, 3.0)])
def test_a_jittered_step_is_discretized_exactly(gains):
    """A real target's stamps jitter: the transition of any step in ns
    equals the matrix exponential of the whole step."""
    from lttconvoy_ros.core.estimator import _augmented, _transition

    for step_ns in (50_000_000, 49_999_123, 50_000_999, 20_000_001, 999_999, 1_234_567_891):
        phi, gamma0, gamma1 = _transition(*gains, step_ns)
        exact = expm(_augmented(*gains) * (step_ns * 1e-9))[:3]
        assert np.allclose(np.column_stack([phi, gamma0, gamma1]), exact, rtol=1e-12,
                           atol=1e-12 * np.abs(exact).max())


@pytest.mark.parametrize('scale', [1.0, 1e3])
def test_a_remainders_exponential_is_the_exact_one_with_small_and_very_large_gains(scale):
    """The cached series of a remainder under a millisecond, and with gains
    so large that the series would not be exact (1e3 / s: its norm over a
    millisecond above the series' bound), the full exponential in its place."""
    from lttconvoy_ros.core.estimator import RemainderExponential

    rng = np.random.default_rng(7)
    rate = rng.normal(size=(2, 5, 5)) * scale
    remainder = RemainderExponential(rate)
    assert (remainder.terms is None) == (scale > 1.0)
    for seconds in (0.0, 1e-9, 3.7e-4, 9.99999e-4):
        exact = np.stack([expm(matrix * seconds) for matrix in rate])
        assert np.allclose(remainder(seconds), exact, rtol=1e-13, atol=1e-13)


def test_an_overflowing_measurement_restarts_the_estimate(recwarn):
    """Two finite positions at opposite ends of the float range: the state
    update overflows; the estimate starts again from the last measurement
    (finite, at rest) without a numpy warning."""
    estimator = TargetVelocityEstimator(PAPER_2D)
    estimator.update(0, [0.0, 0.0])
    estimator.update(NS // 20, [1.5e308, 0.0])
    estimator.update(NS // 10, [-1.5e308, 0.0])
    assert np.all(np.isfinite(estimator.position())) and np.all(np.isfinite(estimator.raw_velocity()))
    assert estimator.position().tolist() == [-1.5e308, 0.0]
    assert estimator.raw_velocity().tolist() == [0.0, 0.0]
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]


def test_the_unguarded_update_is_the_guarded_one_bit_for_bit(monkeypatch):
    """Ordinary magnitudes skip numpy's error-state guard: the same arithmetic,
    so the same states to the last bit as with the guard on every step."""
    import lttconvoy_ros.core.estimator as module

    rng = np.random.default_rng(4)
    stamps = np.cumsum(rng.integers(40_000_000, 60_000_000, 200))
    path = np.cumsum(rng.normal(0.0, 0.05, (200, 3)), axis=0)
    states = []
    for magnitude in (module.UNGUARDED_MAGNITUDE, 0.0):
        monkeypatch.setattr(module, 'UNGUARDED_MAGNITUDE', magnitude)
        estimator = TargetVelocityEstimator(PAPER_3D.replace(chi3=0.3))
        trace = []
        for stamp, position in zip(stamps.tolist(), path, strict=True):
            estimator.update(stamp, position)
            trace.append(np.concatenate([estimator.position(), estimator.raw_velocity(), estimator.acceleration(),
                                         estimator.velocity()]))
        states.append(np.array(trace))
    assert states[0].tobytes() == states[1].tobytes()


@pytest.mark.parametrize('noise_m', [0.0, 0.01])
def test_the_turn_rate_is_the_targets_on_a_circle_and_nought_on_a_line(noise_m):
    """2D at the paper's gains, 20 Hz: a target on a circle (radius 3 m,
    0.05 m/s) gives its turn rate, a line target none; with 1 cm of position
    noise the rate's spread stays below what a Hunter can turn at that speed
    (|v| / R_min = 0.036 rad/s), so the feed-forward is not mostly noise."""
    from lttconvoy_ros.core.vehicles import HUNTER_1
    rng = np.random.default_rng(0)
    radius, speed = 3.0, 0.05
    omega = speed / radius
    for turning, expected in ((True, omega), (False, 0.0)):
        estimator = TargetVelocityEstimator(PAPER_2D)
        rates = []
        for k in range(0, 60 * 20 + 1):
            t = k / 20
            position = (radius * np.array([math.cos(omega * t), math.sin(omega * t)]) if turning
                        else np.array([speed * t, 0.0]))
            estimator.update(int(round(t * NS)), position + rng.normal(0.0, noise_m, 2))
            if t > 20:
                rates.append(estimator.turn_rate())
        assert abs(np.mean(rates) - expected) < 0.1 * omega, (turning, np.mean(rates))
        spread = 0.6 * speed / HUNTER_1.min_turning_radius if noise_m else 0.01 * omega
        assert np.std(rates) < spread, (turning, np.std(rates))
    assert TargetVelocityEstimator(PAPER_3D).turn_rate() == 0.0
    standing = TargetVelocityEstimator(PAPER_2D)
    feed(standing, [k / 20 for k in range(100)], lambda t: np.array([1.0, 2.0]))
    assert standing.turn_rate() == 0.0


# -- the IMM filter over Singer models (core.kalman) ---------------------------------

def _kalman(params):
    from lttconvoy_ros.core.kalman import ImmTargetEstimator
    return ImmTargetEstimator(params)


def test_the_default_estimator_is_the_formulations_own_and_either_can_be_named():
    from lttconvoy_ros.core.kalman import ImmTargetEstimator, make_target_estimator
    assert PAPER_2D.target_estimator == 'auto'
    assert type(make_target_estimator(PAPER_2D)) is TargetVelocityEstimator          # faithful: the paper's
    assert type(make_target_estimator(PAPER_2D.replace(formulation='standoff'))) is ImmTargetEstimator
    assert type(make_target_estimator(PAPER_2D.replace(target_estimator='imm'))) is ImmTargetEstimator
    assert type(make_target_estimator(PAPER_3D.replace(formulation='standoff', target_estimator='observer'))) \
        is TargetVelocityEstimator
    from lttconvoy_ros.core.errors import ConvoyParamError
    with pytest.raises(ConvoyParamError, match="target_estimator must be one of"):
        PAPER_2D.replace(target_estimator='magic')


def test_the_imm_estimator_follows_a_steady_acceleration_without_the_observers_lag():
    """A target speeding up at a: the paper's observer lags by a / chi2, the
    filter (whose model has an acceleration state) does not."""
    params = PAPER_3D.replace(formulation='standoff', target_estimator='imm')
    a = np.array([0.5, -0.2, 0.0])
    kalman, observer = _kalman(params), TargetVelocityEstimator(params)
    for k in range(0, 1501):
        t = k * 0.02
        for estimator in (kalman, observer):
            estimator.update(int(round(t * NS)), 0.5 * a * t ** 2)
    truth = a * 30.0
    assert np.linalg.norm(kalman.raw_velocity() - truth) < 0.01
    assert np.linalg.norm(observer.raw_velocity() - truth) > 0.4   # a / chi2 = 0.54 m/s
    # (the Singer model lets an acceleration decay over tau = 4 s: a steady one reads a few % low)
    assert np.allclose(kalman.acceleration(), a, atol=0.05)


def test_the_imm_estimator_weighs_each_measurement_by_the_variance_the_message_gives():
    """The same noisy stream: told its true variance the filter smooths
    more (a smaller estimate error) than told it is exact to a millimetre."""
    params = PAPER_2D.replace(formulation='standoff', target_estimator='imm')
    errors = {}
    for told in (0.05, 0.001):
        rng, estimator, seen = np.random.default_rng(5), _kalman(params), []
        for k in range(2400):
            t = k * 0.05
            estimator.update(int(round(t * NS)), np.array([0.05 * t, 0.0]) + rng.normal(0, 0.05, 2),
                             position_variance=told ** 2)
            if t > 30:
                seen.append(estimator.raw_velocity() - [0.05, 0.0])
        errors[told] = float(np.sqrt(np.mean(np.square(seen))))
    assert errors[0.05] < 0.5 * errors[0.001]


def test_the_imm_estimator_uses_a_published_velocity_and_survives_an_overflow():
    params = PAPER_2D.replace(formulation='standoff', target_estimator='imm')
    estimator = _kalman(params)
    estimator.update(0, [1.0, 2.0], known_velocity=[0.05, 0.0])
    estimator.update(NS // 10, [1.005, 2.0], known_velocity=[0.05, 0.0])
    assert np.allclose(estimator.velocity(), [0.05, 0.0])
    estimator.update(2 * NS // 10, [1e200, 2.0])
    estimator.update(3 * NS // 10, [1.015, 2.0])
    assert np.all(np.isfinite(estimator.raw_velocity())) and np.all(np.abs(estimator.velocity()) <= 0.19 + 1e-12)


@pytest.mark.parametrize('kind', ['observer', 'imm'])
@pytest.mark.parametrize('params', [PAPER_2D, PAPER_3D], ids=['2D', '3D'])
def test_a_batch_of_estimators_gives_each_target_what_its_own_estimator_gives(kind, params):
    """The simulator's runs side by side: B targets (turning, speeding up,
    noisy, each with its own variance) fed to one batch give every estimate,
    acceleration and turn rate of B estimators fed one target each."""
    from lttconvoy_ros.core.kalman import make_target_estimator
    params = params.replace(formulation='standoff', target_estimator=kind)
    n, count = params.dimension, 4
    rng = np.random.default_rng(11)
    rates, speeds = rng.uniform(-0.3, 0.3, count), rng.uniform(0.02, 0.15, count)
    noises = np.array([0.0, 0.01, 0.05, 0.0])
    batch, singles = make_target_estimator(params, batch=count), [make_target_estimator(params) for _ in range(count)]
    for k in range(200):
        t = k * 0.05
        positions = np.zeros((count, n))
        positions[:, 0] = speeds / rates * np.sin(rates * t)
        positions[:, 1] = speeds / rates * (1 - np.cos(rates * t))
        positions += rng.normal(0.0, 1.0, (count, n)) * noises[:, None]
        stamp = int(round(t * NS)) + int(rng.integers(0, 2_000_000))      # jittered stamps
        assert batch.update(stamp, positions, position_variance=noises ** 2)
        for single, position, noise in zip(singles, positions, noises, strict=True):
            single.update(stamp, position, position_variance=noise ** 2)
        for got, want in ((batch.velocity(), [single.velocity() for single in singles]),
                          (batch.acceleration(), [single.acceleration() for single in singles]),
                          (batch.position(), [single.position() for single in singles]),
                          (batch.turn_rate(), [single.turn_rate() for single in singles])):
            # (to rounding: the batched matmuls round otherwise, and an exact measurement amplifies it)
            assert np.allclose(got, want, rtol=1e-9, atol=1e-9)
    assert n == 3 or np.abs(batch.turn_rate()).max() > 0.01      # the turns were seen


def test_a_batch_of_estimators_refuses_a_wrong_number_of_targets():
    from lttconvoy_ros.core.errors import ConvoyInputError
    from lttconvoy_ros.core.kalman import make_target_estimator
    batch = make_target_estimator(PAPER_2D.replace(formulation='standoff'), batch=3)
    with pytest.raises(ConvoyInputError, match='a batch of 3 estimators takes 3 target positions'):
        batch.update(0, np.zeros((2, 2)))


def test_the_imm_transition_of_a_jittered_step_is_the_exact_one():
    """A step of whole milliseconds plus a remainder, joined from the cached
    grid part and a short series, is Van Loan's exact transition of the
    whole step (F and Q, every model)."""
    from lttconvoy_ros.core.kalman import (
        _from_van_loan,
        _singer_van_loan_matrix,
        model_bounds,
        singer_transitions,
        target_bounds,
    )
    speed, acceleration = target_bounds(PAPER_3D.replace(formulation='standoff'))
    bounds = model_bounds(acceleration)
    for step_ns in (50_000_000, 50_123_457, 49_999_999, 999_999, 20_000_001, 1):
        transitions, noises = singer_transitions(speed, bounds, step_ns)
        van_loan = _singer_van_loan_matrix(speed, bounds) * (step_ns * 1e-9)
        exact_transitions, exact_noises = _from_van_loan(np.stack([expm(matrix) for matrix in van_loan]))
        assert np.allclose(transitions, exact_transitions, rtol=1e-12, atol=0)
        assert np.allclose(noises, exact_noises, rtol=1e-9, atol=1e-18)
