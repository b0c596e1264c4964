"""Offline simulator: every robot with its own estimator and QP, at the control rate.

Each step (period dt = 1 / control_rate_hz):
  1. the target is sampled at t (exact path) and fed, stamped, to every
     robot's estimator;
  2. each working robot solves its QP with the controlled points of all other
     robots (broken ones included: they are obstacles standing there);
  3. single integrators move x += u dt; unicycles and car-like robots get
     (v, omega) from the NID, saturated by their vehicle limits, and are
     integrated exactly along the arc for dt.

A broken robot (scenario breakdowns) stops at its time and never moves again.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
from tqdm import tqdm

from .estimator import TargetVelocityEstimator
from .metrics import Evaluation, Tolerances, evaluate
from .nid import (HUNTER_1, SCOUT_MINI, VehicleLimits, integrate_unicycle, limit_command,
                  lookahead_point, unicycle_command)
from .qp import ConvoyController
from .scenarios import Scenario

MODEL_LIMITS: dict[str, VehicleLimits] = {'unicycle': SCOUT_MINI, 'car_like': HUNTER_1}


@dataclass
class SimResult:
    """Time series of one run. Shapes: T steps, N robots, n dimensions."""

    scenario: Scenario
    times: np.ndarray              # (T,) s, from 0
    points: np.ndarray             # (T, N, n) controlled points (NID look-ahead), m
    poses: np.ndarray              # (T, N, n + 1) robot centre and heading (rad; 0 in 3D)
    target: np.ndarray             # (T, n) m
    target_velocity: np.ndarray    # (T, n) true v_d, m/s
    u: np.ndarray                  # (T, N, n) QP output u*, m/s (zero when broken)
    commands: np.ndarray           # (T, N, 2) (v m/s, omega rad/s) for unicycles; zeros otherwise
    velocity_estimates: np.ndarray  # (T, N, n) v_hat, m/s
    slack: np.ndarray              # (T, N)
    min_barrier: np.ndarray        # (T, N) m
    fallback: np.ndarray           # (T, N) bool
    broken: np.ndarray             # (T, N) bool
    solve_times_s: list[float] = field(default_factory=list)
    fallback_reasons: list[str] = field(default_factory=list)
    wall_time_s: float = 0.0

    @property
    def robot_names(self) -> list[str]:
        return self.scenario.robot_names

    def survivors(self) -> list[int]:
        return [i for i in range(self.points.shape[1]) if not self.broken[-1, i]]

    def evaluate(self, tolerances: Tolerances | None = None) -> Evaluation:
        """The paper's objectives; the survivors count for Objectives 1-2."""
        return evaluate(self.times, self.points, self.target, self.scenario.params,
                        inputs=self.u, members=self.survivors(), tolerances=tolerances)

    def summary(self, tolerances: Tolerances | None = None) -> dict[str, Any]:
        """One JSON-ready object: metrics and QP statistics."""
        solve = np.array(self.solve_times_s) * 1e6
        steps = int(self.fallback.size - self.broken.sum())
        return {
            'scenario': self.scenario.name,
            'robots': self.robot_names,
            'dimension': self.scenario.params.dimension,
            'duration_s': float(self.times[-1]),
            'control_rate_hz': self.scenario.params.control_rate_hz,
            'seed': (self.scenario.random_start or {}).get('seed'),
            'broken': [self.robot_names[i] for i in range(len(self.robot_names))
                       if self.broken[-1, i]],
            'metrics': self.evaluate(tolerances).to_dict(self.robot_names),
            'qp': {
                'steps': steps,
                'fallbacks': int(self.fallback.sum()),
                'fallback_reasons': sorted(set(self.fallback_reasons)),
                'solve_time_median_us': float(np.median(solve)) if len(solve) else None,
                'solve_time_p99_us': float(np.percentile(solve, 99)) if len(solve) else None,
            },
            'wall_time_s': self.wall_time_s,
        }


def simulate(scenario: Scenario, progress: bool = False,
             on_step: Callable[[int, float], None] | None = None) -> SimResult:
    """Run a scenario; ``progress`` shows a bar on stderr for runs over ~2 s."""
    params = scenario.params
    n = params.dimension
    dt = params.control_period_s
    steps = int(round(scenario.duration_s / dt))
    count = len(scenario.robots)
    models = [robot.model for robot in scenario.robots]
    planar = [model != 'single_integrator' for model in models]
    breakdown_time = {b.robot: b.time_s for b in scenario.breakdowns}

    centres = np.array([robot.position for robot in scenario.robots], dtype=float)
    headings = np.array([robot.heading for robot in scenario.robots], dtype=float)
    controllers = [ConvoyController(params, scenario.obstacles, neighbour_capacity=max(1, count - 1),
                                    fleet_size=count) for _ in range(count)]
    # The standoff formulation knows which robots are broken (in a fleet: they
    # fall silent) and treats them as static; the paper's controller does not.
    knows_broken = params.formulation == 'standoff'
    estimators = [TargetVelocityEstimator(params) for _ in range(count)]

    shape = (steps + 1, count)
    out = SimResult(
        scenario=scenario, times=np.arange(steps + 1) * dt,
        points=np.zeros(shape + (n,)), poses=np.zeros(shape + (n + 1,)),
        target=np.zeros((steps + 1, n)), target_velocity=np.zeros((steps + 1, n)),
        u=np.zeros(shape + (n,)), commands=np.zeros(shape + (2,)),
        velocity_estimates=np.zeros(shape + (n,)), slack=np.zeros(shape),
        min_barrier=np.full(shape, math.inf), fallback=np.zeros(shape, dtype=bool),
        broken=np.zeros(shape, dtype=bool))

    def controlled_points() -> np.ndarray:
        points = centres.copy()
        for i in range(count):
            if planar[i]:
                points[i] = lookahead_point(centres[i], headings[i], params.lookahead)
        return points

    started = time.perf_counter()
    bar = tqdm(total=steps, desc=scenario.name, unit='step', disable=not progress,
               delay=2.0, leave=False)
    try:
        for k in range(steps + 1):
            t = k * dt
            stamp_ns = int(round(t * 1e9))
            x_d = scenario.target.position(t)
            points = controlled_points()
            out.target[k] = x_d
            out.target_velocity[k] = scenario.target.velocity_at(t)
            out.points[k] = points
            out.poses[k, :, :n] = centres
            out.poses[k, :, n] = headings
            broken_now = np.array([t >= breakdown_time.get(robot.name, math.inf) for robot in scenario.robots])
            out.broken[k] = broken_now
            alive = ~broken_now
            centroid = points[alive].mean(axis=0) if alive.any() else None
            for i, robot in enumerate(scenario.robots):
                estimators[i].update(stamp_ns, x_d)
                if broken_now[i]:
                    continue
                v_hat = estimators[i].velocity()
                if knows_broken:
                    moving = alive.copy()
                    moving[i] = False
                    result = controllers[i].step(points[i], points[moving], x_d, v_hat,
                                                 static_neighbours=points[broken_now], centroid=centroid)
                else:
                    result = controllers[i].step(points[i], np.delete(points, i, axis=0), x_d, v_hat)
                out.u[k, i] = result.u
                out.velocity_estimates[k, i] = v_hat
                out.slack[k, i] = result.slack
                out.min_barrier[k, i] = result.min_barrier
                out.fallback[k, i] = result.fallback
                out.solve_times_s.append(result.solve_time_s)
                if result.fallback:
                    out.fallback_reasons.append(result.reason)
                if k == steps:
                    continue
                if planar[i]:
                    v, omega = unicycle_command(result.u, headings[i], params.lookahead)
                    v, omega = limit_command(v, omega, MODEL_LIMITS[models[i]])
                    out.commands[k, i] = (v, omega)
                    centres[i, :2], headings[i] = integrate_unicycle(
                        centres[i, :2], headings[i], v, omega, dt)
                else:
                    centres[i] += result.u * dt
            if k < steps:
                bar.update(1)
                if on_step is not None:
                    on_step(k, t)
    finally:
        bar.close()
    out.wall_time_s = time.perf_counter() - started
    return out
