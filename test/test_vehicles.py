"""Robot models, their limits, and the base command a convoy node publishes (no ROS)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lttconvoy_ros.core.nid import vehicle_command
from lttconvoy_ros.core.vehicles import HUNTER_1, MODEL_LIMITS, SCOUT_MINI, model_limits
from lttconvoy_ros.core.vocabulary import RobotModel


def test_each_planar_model_has_the_limits_of_its_base():
    assert MODEL_LIMITS[RobotModel.UNICYCLE] is SCOUT_MINI and MODEL_LIMITS[RobotModel.CAR_LIKE] is HUNTER_1
    assert model_limits('car_like', 0.2, 2).min_turning_radius == pytest.approx(0.65 / math.tan(0.444))
    # A holonomic robot moves as fast as the box |u|_inf <= zeta allows: zeta sqrt(n).
    assert model_limits('holonomic', 6.0, 3).max_speed == pytest.approx(6.0 * math.sqrt(3))


@pytest.mark.parametrize('model', [m.value for m in RobotModel])
def test_commands_are_finite_and_within_the_limits_for_any_input(model):
    rng = np.random.default_rng(5)
    limits = model_limits(model, 0.2, 2)
    for _ in range(500):
        u = rng.normal(scale=3.0, size=2)
        u[rng.random(2) < 0.05] = rng.choice([math.nan, math.inf, -math.inf, 1e308])
        vx, vy, vz, yaw_rate = vehicle_command(model, u, float(rng.uniform(-4, 4)), 0.2, 0.2, limits)
        values = (vx, vy, vz, yaw_rate)
        assert all(math.isfinite(x) for x in values)
        if RobotModel(model).planar:
            assert abs(vx) <= limits.max_speed and vy == vz == 0.0 and abs(yaw_rate) <= limits.max_yaw_rate
            if limits.min_turning_radius:
                assert abs(yaw_rate) <= abs(vx) / limits.min_turning_radius + 1e-12
        else:
            assert max(abs(vx), abs(vy), abs(vz)) <= 0.2 and yaw_rate == 0.0


def test_a_non_finite_command_becomes_a_stop():
    assert vehicle_command('unicycle', np.array([math.nan, 0.0]), 0.0, 0.2, 0.2, SCOUT_MINI) == (0.0,) * 4


@pytest.mark.parametrize('model', [m.value for m in RobotModel])
def test_one_robots_command_is_the_simulators_vectorized_nid(model):
    from lttconvoy_ros.core.nid import holonomic_command, limit_command, unicycle_command

    rng = np.random.default_rng(11)
    dimension = 2 if RobotModel(model).planar else 3
    limits = model_limits(model, 0.2, dimension)
    for _ in range(300):
        u, yaw = rng.uniform(-0.2, 0.2, dimension), float(rng.uniform(-4, 4))
        if RobotModel(model).planar:
            v, omega = limit_command(*unicycle_command(u, yaw, 0.1), limits)
            expected = (float(v), 0.0, 0.0, float(omega))
        else:
            expected = (*np.clip(holonomic_command(u, limits), -0.2, 0.2).tolist(), 0.0)
        assert vehicle_command(model, u, yaw, 0.1, 0.2, limits) == pytest.approx(expected, abs=1e-15)
