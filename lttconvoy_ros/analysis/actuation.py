"""A car-like base's actuation measured from its own logs.

The simulator and ``fake_robot`` give a Hunter's speed and steering limited
rates (:class:`~..core.vehicles.SteeringActuator`: ``max_acceleration``,
``max_steering_rate``, ``max_steering_angle``). Their values are the base's,
and only its logs tell them. Drive the base with steps (speed 0 -> 0.5 m/s
-> 0; at a steady 0.3 m/s, yaw-rate steps from one full lock to the other;
each ramp must last longer than ``WINDOW_S``, so a faster base needs larger
steps), record its odometry, and read the limits off the odometry's twist:

* the speed v (twist.linear.x) ramps at the acceleration limit after a
  speed step: ``max_acceleration`` is the largest least-squares slope of v
  over any ``WINDOW_S`` window (a fit, not a per-sample difference:
  odometry is noisy);
* the steering angle is delta = atan(wheelbase omega / v) (the bicycle
  model), wherever |v| >= ``MIN_SPEED_MPS``: ``max_steering_rate`` is the
  largest slope of delta over a window the same way, ``max_steering_angle``
  the largest |delta|.

A high percentile (``PERCENTILE``) stands for "largest", so that a single
glitch in the odometry does not set a limit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.errors import RecordingError

WINDOW_S = 0.3
MIN_SPEED_MPS = 0.05
PERCENTILE = 99.0


@dataclass(frozen=True)
class Actuation:
    max_acceleration: float
    """m/s^2"""
    max_steering_rate: float
    """rad/s"""
    max_steering_angle: float
    """rad"""


def _window_slopes(times: np.ndarray, values: np.ndarray, window_s: float) -> np.ndarray:
    """Least-squares slopes of ``values`` over every window of ``window_s``
    seconds starting at a sample (the windows with at least 3 samples)."""
    slopes = []
    end = 0
    for start in range(len(times)):
        while end < len(times) and times[end] - times[start] <= window_s:
            end += 1
        if end - start >= 3:
            t = times[start:end] - times[start:end].mean()
            slopes.append(float(t @ (values[start:end] - values[start:end].mean()) / (t @ t)))
    return np.array(slopes)


def estimate_actuation(times_s: np.ndarray, speeds_mps: np.ndarray, yaw_rates: np.ndarray,
                       wheelbase_m: float) -> Actuation:
    """The limits (module docstring) from odometry samples: times (s, rising),
    forward speeds (m/s) and yaw rates (rad/s). RecordingError when the log
    holds no acceleration or no steering to measure."""
    times_s, speeds_mps, yaw_rates = (np.asarray(a, dtype=float) for a in (times_s, speeds_mps, yaw_rates))
    if len(times_s) < 10 or not np.all(np.diff(times_s) > 0):
        raise RecordingError(f'{len(times_s)} odometry samples, or stamps that do not rise: need a log of steps')
    accelerations = np.abs(_window_slopes(times_s, speeds_mps, WINDOW_S))
    moving = np.abs(speeds_mps) >= MIN_SPEED_MPS
    if not accelerations.size or moving.sum() < 10:
        raise RecordingError(f'the base never drove at >= {MIN_SPEED_MPS} m/s for 10 samples: drive it with steps')
    angles = np.where(moving, np.arctan(wheelbase_m * yaw_rates / np.where(moving, speeds_mps, 1.0)), 0.0)
    steering = angles[moving]
    # Only the stretches where the base keeps moving: a window must not span a stop.
    indices = np.flatnonzero(moving)
    runs = np.split(indices, np.flatnonzero(np.diff(indices) > 1) + 1)
    rates = np.concatenate([np.abs(_window_slopes(times_s[run], angles[run], WINDOW_S))
                            for run in runs if len(run) >= 3] or [np.zeros(0)])
    if not rates.size:
        raise RecordingError('no stretch of steady motion long enough to measure the steering rate')
    return Actuation(float(np.percentile(accelerations, PERCENTILE)), float(np.percentile(rates, PERCENTILE)),
                     float(np.percentile(np.abs(steering), PERCENTILE)))


__all__ = ['Actuation', 'estimate_actuation']
