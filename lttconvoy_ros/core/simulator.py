"""Offline simulator: every robot with its own estimator and QP, at the control rate.

Each step (period dt = 1 / control_rate_hz):
  1. the target is sampled at t (exact path) and fed, stamped, to every
     robot's estimator;
  2. each working robot solves its QP with the controlled points of all other
     robots (broken ones included: they are obstacles standing there; the
     standoff formulation knows they stand, the paper's does not);
  3. single integrators move x += u dt; unicycles and car-like robots get
     (v, omega) from the NID, saturated by their vehicle limits, and are
     integrated exactly along the arc for dt.

A broken robot (scenario breakdowns) stops at its time and never moves again.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np
from tqdm import tqdm

from .estimator import TargetVelocityEstimator
from .metrics import Evaluation, Tolerances, evaluate
from .nid import (HUNTER_1, SCOUT_MINI, VehicleLimits, integrate_unicycle, limit_command,
                  lookahead_point, unicycle_command)
from .qp import ABSENT, MOVING, STANDING, FleetController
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
    return simulate_many([scenario], progress=progress, on_step=on_step)[0]


def _compatible(scenarios: Sequence[Scenario]) -> None:
    first = scenarios[0]
    for other in scenarios[1:]:
        same = (other.params == first.params and other.duration_s == first.duration_s
                and other.obstacles == first.obstacles
                and [r.model for r in other.robots] == [r.model for r in first.robots])
        if not same:
            raise ValueError(f'simulate_many: {other.name!r} differs from {first.name!r} in params, '
                             'duration, obstacles or robot models; run them separately')


def simulate_many(scenarios: Sequence[Scenario], progress: bool = False,
                  on_step: Callable[[int, float], None] | None = None) -> list[SimResult]:
    """Run several independent scenarios side by side, one result each.

    They must share params, duration, obstacles and robot models (e.g. the
    seeds of one benchmark case); starts, targets and breakdowns may differ.
    Each step solves every working robot's QP of every run in one batched
    call: the QPs stay independent (a robot sees only the robots of its own
    run), only the array work is shared. A run's estimator is shared by its
    robots: they receive the same stamped target measurements here, so their
    estimators would hold identical states.
    """
    _compatible(scenarios)
    first = scenarios[0]
    params = first.params
    n = params.dimension
    dt = params.control_period_s
    steps = int(round(first.duration_s / dt))
    runs, count = len(scenarios), len(first.robots)
    total = runs * count                      # robot g = run * count + i
    run_of = np.repeat(np.arange(runs), count)
    member_of = np.tile(np.arange(count), runs)
    models = [robot.model for robot in first.robots] * runs
    planar = np.array([model != 'single_integrator' for model in models])
    model_groups = {model: np.array([g for g in range(total) if models[g] == model])
                    for model in MODEL_LIMITS if model in models}
    breakdown_times = np.array([
        [{b.robot: b.time_s for b in scenario.breakdowns}.get(robot.name, math.inf) for robot in scenario.robots]
        for scenario in scenarios]).reshape(total)

    centres = np.array([robot.position for scenario in scenarios for robot in scenario.robots], dtype=float)
    headings = np.array([robot.heading for scenario in scenarios for robot in scenario.robots], dtype=float)
    controller = FleetController(params, first.obstacles, fleet_size=count)
    # The standoff formulation knows which robots are broken (in a fleet: they
    # fall silent) and treats them as standing; the paper's controller does not.
    knows_broken = params.formulation == 'standoff'
    # One estimator per distinct target path (runs with the same target share it).
    target_paths = list(dict.fromkeys(scenario.target for scenario in scenarios))
    path_of_run = np.array([target_paths.index(scenario.target) for scenario in scenarios])
    estimators = [TargetVelocityEstimator(params) for _ in target_paths]

    shape = (steps + 1, runs, count)
    points_all = np.zeros(shape + (n,))
    poses_all = np.zeros(shape + (n + 1,))
    u_all = np.zeros(shape + (n,))
    commands_all = np.zeros(shape + (2,))
    estimates_all = np.zeros(shape + (n,))
    slack_all = np.zeros(shape)
    barrier_all = np.full(shape, math.inf)
    fallback_all = np.zeros(shape, dtype=bool)
    broken_all = np.zeros(shape, dtype=bool)
    target_all = np.zeros((steps + 1, runs, n))
    target_velocity_all = np.zeros((steps + 1, runs, n))
    solve_times: list[list[float]] = [[] for _ in range(runs)]
    reasons: list[list[str]] = [[] for _ in range(runs)]

    started = time.perf_counter()
    bar = tqdm(total=steps, desc=first.name if runs == 1 else f'{first.name} x{runs}', unit='step',
               disable=not progress, delay=2.0, leave=False)
    try:
        for k in range(steps + 1):
            t = k * dt
            path_positions = np.array([path.position(t) for path in target_paths])
            x_d = path_positions[path_of_run]                              # (runs, n)
            target_all[k] = x_d
            target_velocity_all[k] = np.array([path.velocity_at(t) for path in target_paths])[path_of_run]
            points = centres.copy()
            if planar.any():
                points[planar, :2] = lookahead_point(centres[planar], headings[planar], params.lookahead)
            points_all[k] = points.reshape(runs, count, n)
            poses_all[k, :, :, :n] = centres.reshape(runs, count, n)
            poses_all[k, :, :, n] = headings.reshape(runs, count)
            broken_now = t >= breakdown_times
            broken_all[k] = broken_now.reshape(runs, count)
            stamp_ns = int(round(t * 1e9))
            for estimator, position in zip(estimators, path_positions):
                estimator.update(stamp_ns, position)
            working = np.flatnonzero(~broken_now)
            if not len(working):
                continue
            run_w = run_of[working]
            v_hats = np.array([estimator.velocity() for estimator in estimators])[path_of_run[run_w]]
            # Who each working robot sees: the other robots of its own run.
            by_run = points.reshape(runs, count, n)
            seen = np.where(broken_now & knows_broken, STANDING, MOVING).astype(np.int8).reshape(runs, count)
            kinds = seen[run_w]
            kinds[np.arange(len(working)), member_of[working]] = ABSENT
            centroid = None
            if knows_broken:
                alive = (~broken_now).reshape(runs, count)
                centroid = ((by_run * alive[:, :, None]).sum(axis=1)
                            / np.maximum(alive.sum(axis=1), 1)[:, None])[run_w]
            result = controller.step(points[working], by_run[run_w], kinds, x_d[run_w], v_hats,
                                     centroid=centroid, slots=working)
            flat = (k, run_w, member_of[working])
            u_all[flat] = result.u
            estimates_all[flat] = v_hats
            slack_all[flat] = result.slack
            barrier_all[flat] = result.min_barrier
            fallback_all[flat] = result.fallback
            per_robot_s = result.solve_time_s / len(working)
            for run in np.unique(run_w):
                solve_times[run].extend([per_robot_s] * int(np.count_nonzero(run_w == run)))
            for position, reason in enumerate(result.reasons):
                if reason:
                    reasons[run_w[position]].append(reason)
            if k == steps:
                continue
            velocities = np.zeros((total, n))
            velocities[working] = result.u
            for model, group in model_groups.items():
                group = group[~broken_now[group]]
                if not len(group):
                    continue
                v, omega = unicycle_command(velocities[group], headings[group], params.lookahead)
                v, omega = limit_command(v, omega, MODEL_LIMITS[model])
                commands_all[k, run_of[group], member_of[group], 0] = v
                commands_all[k, run_of[group], member_of[group], 1] = omega
                centres[group, :2], headings[group] = integrate_unicycle(
                    centres[group, :2], headings[group], v, omega, dt)
            holonomic = working[~planar[working]]
            centres[holonomic] += velocities[holonomic] * dt
            bar.update(1)
            if on_step is not None:
                on_step(k, t)
    finally:
        bar.close()
    wall_time_s = time.perf_counter() - started
    times = np.arange(steps + 1) * dt
    return [SimResult(
        scenario=scenario, times=times, points=points_all[:, run].copy(), poses=poses_all[:, run].copy(),
        target=target_all[:, run].copy(), target_velocity=target_velocity_all[:, run].copy(),
        u=u_all[:, run].copy(), commands=commands_all[:, run].copy(),
        velocity_estimates=estimates_all[:, run].copy(), slack=slack_all[:, run].copy(),
        min_barrier=barrier_all[:, run].copy(), fallback=fallback_all[:, run].copy(),
        broken=broken_all[:, run].copy(), solve_times_s=solve_times[run], fallback_reasons=reasons[run],
        wall_time_s=wall_time_s / runs) for run, scenario in enumerate(scenarios)]
