"""Near-identity diffeomorphism (NID), Section 4.1 of the paper.

A unicycle at (p, theta) is controlled through its look-ahead point
q = p + l [cos theta, sin theta]. With v the forward speed and omega the yaw
rate, q moves with::

    q_dot = [cos theta, -l sin theta; sin theta, l cos theta] [v, omega]

so a desired look-ahead velocity u is produced exactly by::

    v     =  u_1 cos theta + u_2 sin theta
    omega = (-u_1 sin theta + u_2 cos theta) / l

The controller therefore works on q (the "controlled point") everywhere: the
QP, the neighbours' positions and the metrics. Vehicle limits then turn (v,
omega) into a command the vehicle can execute; a car-like base (Hunter 1.0)
cannot turn on the spot, so |omega| <= |v| / R_min. Holonomic and aerial
robots take u directly (:func:`holonomic_command`).
"""

from __future__ import annotations

import math

import numpy as np

from .vehicles import VehicleLimits
from .vocabulary import RobotModel

_MODELS = frozenset(m.value for m in RobotModel)
_PLANAR = frozenset(m.value for m in RobotModel if m.planar)  # (a RobotModel equals its value)

# The functions below take scalars (one robot: a node) or arrays over robots
# (the simulator), elementwise; heading in radians, positions in metres.

def lookahead_point(position: np.ndarray, heading: float | np.ndarray, lookahead: float) -> np.ndarray:
    """The controlled point q = p + l [cos theta, sin theta] (metres); position (..., >= 2)."""
    if isinstance(heading, float):  # one robot (a node): floats cost less than numpy's calls
        x, y = position[0], position[1]
        return np.array([x + lookahead * math.cos(heading), y + lookahead * math.sin(heading)])
    heading = np.asarray(heading, dtype=float)
    return np.asarray(position, dtype=float)[..., :2] + lookahead * np.stack(
        [np.cos(heading), np.sin(heading)], axis=-1)


def unicycle_command(u: np.ndarray, heading: float | np.ndarray,
                     lookahead: float) -> tuple[float | np.ndarray, float | np.ndarray]:
    """(v m/s, omega rad/s) that move the look-ahead point with velocity u (m/s), u (..., 2)."""
    u = np.asarray(u, dtype=float)
    c, s = np.cos(heading), np.sin(heading)
    v = u[..., 0] * c + u[..., 1] * s
    omega = (-u[..., 0] * s + u[..., 1] * c) / lookahead
    return v, omega


def lookahead_velocity(v: float, omega: float, heading: float, lookahead: float) -> np.ndarray:
    """Inverse of :func:`unicycle_command`: the look-ahead point velocity (m/s)."""
    c, s = math.cos(heading), math.sin(heading)
    return np.array([v * c - lookahead * omega * s, v * s + lookahead * omega * c])


def limit_command(v: float | np.ndarray, omega: float | np.ndarray,
                  limits: VehicleLimits) -> tuple[float | np.ndarray, float | np.ndarray]:
    """Saturate (v, omega) into what the vehicle can execute."""
    v = np.clip(v, -limits.max_speed, limits.max_speed)
    omega_max = limits.max_yaw_rate
    if limits.min_turning_radius > 0:
        omega_max = np.minimum(omega_max, np.abs(v) / limits.min_turning_radius)
    return v, np.clip(omega, -omega_max, omega_max)


def holonomic_command(u: np.ndarray, limits: VehicleLimits) -> np.ndarray:
    """Pass-through for omnidirectional/aerial robots: u scaled into max_speed."""
    u = np.asarray(u, dtype=float)
    norm = float(np.linalg.norm(u))
    if norm > limits.max_speed:
        return u * (limits.max_speed / norm)
    return u.copy()


def integrate_unicycle(position: np.ndarray, heading: float | np.ndarray, v: float | np.ndarray,
                       omega: float | np.ndarray, dt: float) -> tuple[np.ndarray, float | np.ndarray]:
    """Exact unicycle motion for constant (v, omega) over dt seconds; position (..., 2)."""
    heading, v, omega = (np.asarray(x, dtype=float) for x in (heading, v, omega))
    new_heading = heading + omega * dt
    straight = np.abs(omega) < 1e-9
    # On an arc of radius v / omega; a straight line when omega is ~0.
    radius = np.where(straight, 0.0, v / np.where(straight, 1.0, omega))
    step_x = np.where(straight, v * dt * np.cos(heading), radius * (np.sin(new_heading) - np.sin(heading)))
    step_y = np.where(straight, v * dt * np.sin(heading), radius * (np.cos(heading) - np.cos(new_heading)))
    wrapped = np.arctan2(np.sin(new_heading), np.cos(new_heading))
    moved = np.asarray(position, dtype=float) + np.stack([step_x, step_y], axis=-1)
    return moved, (float(wrapped) if wrapped.ndim == 0 else wrapped)


def vehicle_command(model: str, u: np.ndarray, yaw: float, lookahead: float, input_limit: float,
                    limits: VehicleLimits) -> tuple[float, float, float, float]:
    """The base command (vx, vy, vz m/s, yaw rate rad/s) that moves a robot of
    ``model`` (a RobotModel value) with controlled-point velocity u (m/s):
    through the NID and the vehicle limits for planar robots, u scaled into
    max_speed and clipped to the box for holonomic ones. Zero if anything
    comes out non-finite.

    One robot's command (a node's), in Python floats: on a single robot the
    arithmetic of :func:`unicycle_command`, :func:`limit_command` and
    :func:`holonomic_command` costs less than one numpy call (tested equal)."""
    values = (u.ravel() if isinstance(u, np.ndarray) else np.asarray(u, dtype=float).ravel()).tolist()
    if model not in _MODELS:
        RobotModel(model)  # raises ValueError naming it
    if model in _PLANAR:
        c, s = math.cos(yaw), math.sin(yaw)
        v = _clamp(values[0] * c + values[1] * s, limits.max_speed)
        omega_max = limits.max_yaw_rate
        if limits.min_turning_radius > 0:
            omega_max = min(omega_max, abs(v) / limits.min_turning_radius)
        command = (v, 0.0, 0.0, _clamp((-values[0] * s + values[1] * c) / lookahead, omega_max))
    else:
        norm = math.sqrt(sum(x * x for x in values))
        scale = limits.max_speed / norm if norm > limits.max_speed else 1.0
        padded = [_clamp(x * scale, input_limit) for x in values] + [0.0] * (3 - len(values))
        command = (padded[0], padded[1], padded[2], 0.0)
    if not all(math.isfinite(x) for x in command):
        return (0.0, 0.0, 0.0, 0.0)
    return command


def _clamp(value: float, bound: float) -> float:
    """value into [-bound, bound]; NaN stays NaN (the caller refuses it)."""
    return value if math.isnan(value) else min(max(value, -bound), bound)
