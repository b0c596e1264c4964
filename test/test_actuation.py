"""A Hunter's actuation read off its odometry: the limits of a simulated base
(known) come back from a log of step commands, with odometry noise."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lttconvoy_ros.analysis.actuation import estimate_actuation
from lttconvoy_ros.core.errors import RecordingError
from lttconvoy_ros.core.vehicles import SteeringActuator

WHEELBASE = 0.65


def step_log(acceleration: float, steering_rate: float, steering_angle: float, noise: float, step_mps: float,
             seed: int = 0):
    """50 Hz odometry of a base driven by speed steps of ``step_mps``, then
    full-lock yaw-rate steps at 0.3 m/s."""
    base = SteeringActuator(WHEELBASE, steering_angle, acceleration, steering_rate)
    rng = np.random.default_rng(seed)
    times, speeds, rates = [], [], []
    dt = 0.02
    for k in range(int(30 / dt)):
        t = k * dt
        if t < 8:
            v_command, omega_command = (step_mps if 1 <= t < 5 else 0.0), 0.0
        else:
            v_command = 0.3
            lock = 1.0 if int((t - 8) / 3) % 2 == 0 else -1.0
            omega_command = lock * v_command * math.tan(steering_angle) / WHEELBASE
        v, omega = base.step(v_command, omega_command, dt)
        times.append(t)
        speeds.append(float(v) + rng.normal(0.0, noise))
        rates.append(float(omega) + rng.normal(0.0, noise))
    return np.array(times), np.array(speeds), np.array(rates)


# A step must ramp for longer than the fit's window (0.3 s): 1 m/s at 2 m/s^2 does.
@pytest.mark.parametrize('limits,step_mps', [((1.0, 1.0, 0.444), 0.5), ((0.4, 0.5, 0.35), 0.5),
                                             ((2.0, 2.5, 0.444), 1.0)])
def test_the_limits_of_a_simulated_base_come_back_from_its_log(limits, step_mps):
    estimated = estimate_actuation(*step_log(*limits, noise=0.002, step_mps=step_mps), WHEELBASE)
    acceleration, steering_rate, steering_angle = limits
    assert estimated.max_acceleration == pytest.approx(acceleration, rel=0.1)
    assert estimated.max_steering_rate == pytest.approx(steering_rate, rel=0.1)
    assert estimated.max_steering_angle == pytest.approx(steering_angle, rel=0.1)


def test_a_log_without_motion_is_refused_with_what_to_do():
    times = np.arange(0, 10, 0.02)
    with pytest.raises(RecordingError, match='drive it with steps'):
        estimate_actuation(times, np.zeros_like(times), np.zeros_like(times), WHEELBASE)


def test_lttconvoy_analyze_reads_the_limits_off_a_recording(tmp_path):
    import json
    import subprocess
    import sys
    from pathlib import Path

    from lttconvoy_ros.recording import bag
    from lttconvoy_ros.recording import schema as topics

    writer = bag.BagWriter(tmp_path / 'steps')
    for t, v, omega in zip(*step_log(1.0, 1.0, 0.444, noise=0.002, step_mps=0.5), strict=True):
        stamp = 1_000_000_000 + int(round(t * 1e9))
        writer.write(topics.odom_topic('hunter1'), topics.ODOMETRY, stamp,
                     bag.odometry(stamp, 'map', 'hunter1', [0.0, 0.0], 0.0, [v, 0.0, 0.0], omega))
    writer.close()
    done = subprocess.run([str(Path(sys.executable).parent / 'lttconvoy-analyze'), str(tmp_path / 'steps'),
                           '--actuation', 'hunter1', '--json'], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    limits = json.loads(done.stdout)
    assert limits['max_acceleration'] == pytest.approx(1.0, rel=0.1)
    assert limits['max_steering_rate'] == pytest.approx(1.0, rel=0.1)
    missing = subprocess.run([str(Path(sys.executable).parent / 'lttconvoy-analyze'), str(tmp_path / 'steps'),
                              '--actuation', 'scout2'], capture_output=True, text=True, timeout=120)
    assert missing.returncode == 2 and 'no odometry on /scout2/odom' in missing.stderr
