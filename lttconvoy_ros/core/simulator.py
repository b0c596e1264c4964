"""Offline simulator: every robot with its own estimator and QP, at the control rate.

Each step (period dt = 1 / control_rate_hz):
  1. the target is sampled at t (exact path) and fed, stamped, to every
     robot's estimator;
  2. each working robot solves its QP with the controlled points of all other
     robots (broken ones included: they are obstacles standing there; the
     standoff formulation knows they stand, the paper's does not);
  3. single integrators move x += u dt; unicycles and car-like robots get
     (v, omega) from the NID, saturated by their vehicle limits (a car-like
     base's speed and steering angle also follow with limited rates,
     :class:`~.vehicles.SteeringActuator`), and are integrated exactly along
     the arc for dt.

A broken robot (scenario breakdowns) stops at its time and never moves again.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
from tqdm import tqdm

from .errors import ScenarioError
from .fleet_view import cooperating_centroid, neighbour_kinds, top_speed
from .kalman import make_target_estimator
from .metrics import Evaluation, Tolerances, evaluate
from .network import FleetViews
from .nid import integrate_unicycle, limit_command, lookahead_point, unicycle_command
from .profiling import MOVE, RECORD, SEEN, timed
from .qp import FleetController
from .qp.backing_out import Stalls
from .qp.bodies import BodyPoses
from .qp.rows import BodyOffsets
from .qp.steering import Steering, car_like_pair_kinds
from .scenarios import Scenario
from .vehicles import HUNTER_1_ACTUATION, MODEL_LIMITS, SteeringActuator, reference_offset
from .vocabulary import KIND_ABSENT, RobotModel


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
        """The paper's objectives; the survivors count for Objectives 1-2;
        Objective 3 between the robots' bodies."""
        n = self.scenario.params.dimension
        return evaluate(self.times, self.points, self.target, self.scenario.params,
                        inputs=self.u, members=self.survivors(), tolerances=tolerances,
                        bodies=self.poses[..., :n], arena=self.scenario.arena,
                        obstacles=self.scenario.obstacles)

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


def simulate(scenario: Scenario, progress: bool = False) -> SimResult:
    """Run a scenario; ``progress`` shows a bar on stderr for runs over ~2 s."""
    return simulate_many([scenario], progress=progress)[0]


def _compatible(scenarios: Sequence[Scenario]) -> None:
    first = scenarios[0]
    for other in scenarios[1:]:
        same = (other.params == first.params and other.duration_s == first.duration_s
                and (other.network is first.network is None or
                     (first.network is not None and first.network.same_channel(other.network)))
                and [r.model for r in other.robots] == [r.model for r in first.robots])
        if not same:
            raise ScenarioError(f'simulate_many: {other.name!r} differs from {first.name!r} in params, '
                                'duration, network or robot models; run them separately')


class _Fleet:
    """The state of every robot of every run side by side: robot g = run * count + i."""

    def __init__(self, scenarios: Sequence[Scenario]) -> None:
        first = scenarios[0]
        self.params = first.params
        self.runs, self.count = len(scenarios), len(first.robots)
        total = self.runs * self.count
        self.run_of = np.repeat(np.arange(self.runs), self.count)
        self.member_of = np.tile(np.arange(self.count), self.runs)
        models = [RobotModel(robot.model) for robot in first.robots] * self.runs
        self.planar = np.array([model.planar for model in models])
        # The controlled points' distances from the bodies (NID look-ahead of planar robots).
        self.offsets = np.array([reference_offset(model, self.params.lookahead) for model in models])
        self.model_groups = {model: np.array([g for g in range(total) if models[g] is model])
                             for model in MODEL_LIMITS if model in models}
        # Car-like robots: what they can execute, and the direction each drives in (+1 forward).
        self.car_like = np.array([model is RobotModel.CAR_LIKE for model in models])
        # A run whose robots are all car-like: its cars take places in their cyclic order (.qp.steering).
        self.cars_only = np.full(total, all(model is RobotModel.CAR_LIKE for model in models))
        car = MODEL_LIMITS[RobotModel.CAR_LIKE]
        self.steering_slope = self.params.lookahead / car.min_turning_radius
        self.can_reverse = car.can_reverse
        self.directions = np.ones(total)
        self.stalls = Stalls.fresh(total)  # each car's backing out of a standstill (.qp.backing_out)
        self.point_velocities = np.zeros((total, self.params.dimension))
        # A car-like base's speed (m/s) and steering angle (rad) lag their commands.
        self.car_speed, self.car_steering = np.zeros(total), np.zeros(total)
        self.breakdown_times = np.array([
            [{b.robot: b.time_s for b in scenario.breakdowns}.get(robot.name, math.inf)
             for robot in scenario.robots] for scenario in scenarios]).reshape(total)
        self.centres = np.array([robot.position for scenario in scenarios for robot in scenario.robots], dtype=float)
        self.headings = np.array([robot.heading for scenario in scenarios for robot in scenario.robots], dtype=float)
        # One estimate per distinct target path and measurement noise (runs that share both share it),
        # all stepped together by one batch of estimators.
        sensed = list(dict.fromkeys((scenario.target, scenario.target_noise_m) for scenario in scenarios))
        self.target_paths = [path for path, _ in sensed]
        self.path_of_run = np.array([sensed.index((scenario.target, scenario.target_noise_m))
                                     for scenario in scenarios])
        self.estimator = make_target_estimator(self.params, batch=len(sensed))
        # The target's measured position: the path plus white noise of this many metres (seeded per path).
        self.target_noise_m = np.array([noise for _, noise in sensed])
        self.noisy = np.flatnonzero(self.target_noise_m)
        self.noise = [np.random.default_rng(index) for index in range(len(sensed))]
        networks = [scenario.network for scenario in scenarios]
        self.views = FleetViews(networks, self.count, self.params.control_period_s,  # type: ignore[arg-type]
                                self.controlled_points()) if first.network is not None else None
        # The runs' obstacles and walls, one group per distinct pair (runs that share them share a group).
        surroundings = list(dict.fromkeys((scenario.obstacles, scenario.arena) for scenario in scenarios))
        self.surroundings = surroundings
        self.group_of = np.array([surroundings.index((scenario.obstacles, scenario.arena))
                                  for scenario in scenarios])[self.run_of]

    def controlled_points(self) -> np.ndarray:
        """(total, n) the points the controllers steer (the NID look-ahead of planar robots), m."""
        points = self.centres.copy()
        if self.planar.any():
            points[self.planar, :2] = lookahead_point(self.centres[self.planar], self.headings[self.planar],
                                                      self.params.lookahead)
        return points

    @timed(MOVE)
    def move(self, velocities: np.ndarray, working: np.ndarray, broken_now: np.ndarray,
             commands: np.ndarray) -> None:
        """Integrate one period: planar robots through the NID and their limits
        (commands (runs, count, 2) filled in), holonomic ones x += u dt."""
        dt = self.params.control_period_s
        for model, group in self.model_groups.items():
            group = group[~broken_now[group]]
            if not len(group):
                continue
            v, omega = unicycle_command(velocities[group], self.headings[group], self.params.lookahead)
            v, omega = limit_command(v, omega, MODEL_LIMITS[model])
            if model is RobotModel.CAR_LIKE:
                actuator = SteeringActuator(**HUNTER_1_ACTUATION, speed=self.car_speed[group],
                                            steering=self.car_steering[group])
                v, omega = actuator.step(v, omega, dt)
                self.car_speed[group], self.car_steering[group] = actuator.speed, actuator.steering
            commands[self.run_of[group], self.member_of[group], 0] = v
            commands[self.run_of[group], self.member_of[group], 1] = omega
            self.centres[group, :2], self.headings[group] = integrate_unicycle(
                self.centres[group, :2], self.headings[group], v, omega, dt)
        holonomic = working[~self.planar[working]]
        self.centres[holonomic] += velocities[holonomic] * dt


@dataclass
class _Series:
    """The recorded time series of every run, (steps + 1, runs, count, ...)."""

    points: np.ndarray
    poses: np.ndarray
    u: np.ndarray
    commands: np.ndarray
    estimates: np.ndarray
    slack: np.ndarray
    barrier: np.ndarray
    fallback: np.ndarray
    broken: np.ndarray
    target: np.ndarray
    target_velocity: np.ndarray
    solve_times: list[list[float]]
    reasons: list[list[str]]

    @classmethod
    def empty(cls, steps: int, runs: int, count: int, n: int) -> '_Series':
        shape = (steps + 1, runs, count)
        return cls(np.zeros(shape + (n,)), np.zeros(shape + (n + 1,)), np.zeros(shape + (n,)),
                   np.zeros(shape + (2,)), np.zeros(shape + (n,)), np.zeros(shape), np.full(shape, math.inf),
                   np.zeros(shape, dtype=bool), np.zeros(shape, dtype=bool), np.zeros((steps + 1, runs, n)),
                   np.zeros((steps + 1, runs, n)), [[] for _ in range(runs)], [[] for _ in range(runs)])

    def result(self, run: int, scenario: Scenario, times: np.ndarray, wall_time_s: float) -> SimResult:
        return SimResult(
            scenario=scenario, times=times, points=self.points[:, run].copy(), poses=self.poses[:, run].copy(),
            target=self.target[:, run].copy(), target_velocity=self.target_velocity[:, run].copy(),
            u=self.u[:, run].copy(), commands=self.commands[:, run].copy(),
            velocity_estimates=self.estimates[:, run].copy(), slack=self.slack[:, run].copy(),
            min_barrier=self.barrier[:, run].copy(), fallback=self.fallback[:, run].copy(),
            broken=self.broken[:, run].copy(), solve_times_s=self.solve_times[run],
            fallback_reasons=self.reasons[run], wall_time_s=wall_time_s)


def simulate_many(scenarios: Sequence[Scenario], progress: bool = False) -> list[SimResult]:
    """Run several independent scenarios side by side, one result each.

    They must share params, duration, network model and robot models (e.g.
    the seeds of one benchmark case); starts, targets, breakdowns, obstacles
    and walls may differ (each robot's rows have its own run's obstacles and
    walls, :mod:`.qp.surroundings`).
    Each step solves every working robot's QP of every run in one batched
    call: the QPs stay independent (a robot sees only the robots of its own
    run), only the array work is shared. A run's estimator is shared by its
    robots: they receive the same stamped target measurements here, so their
    estimators would hold identical states. Independent, not bit for bit:
    runs of different targets share the estimators' batched arithmetic,
    whose last bits depend on the batch's shape, and the difference can
    grow (past 1e-6 m in 1 of 10 runs of 261 s measured): a run simulated
    alone may part from the same run among others.
    """
    _compatible(scenarios)
    first = scenarios[0]
    params = first.params
    steps = int(round(first.duration_s / params.control_period_s))
    fleet = _Fleet(scenarios)
    series = _Series.empty(steps, fleet.runs, fleet.count, params.dimension)
    controller = FleetController(params, fleet_size=fleet.count, body_offset=float(fleet.offsets.max(initial=0.0)),
                                 groups=fleet.surroundings)
    started = time.perf_counter()
    bar = tqdm(total=steps, desc=first.name if fleet.runs == 1 else f'{first.name} x{fleet.runs}', unit='step',
               disable=not progress, delay=2.0, leave=False)
    try:
        for k in range(steps + 1):
            _step(fleet, controller, series, k, last=k == steps)
            bar.update(1)
    finally:
        bar.close()
    wall_time_s = time.perf_counter() - started
    times = np.arange(steps + 1) * params.control_period_s
    return [series.result(run, scenario, times, wall_time_s / fleet.runs) for run, scenario in enumerate(scenarios)]


def _step(fleet: _Fleet, controller: FleetController, series: _Series, k: int, last: bool) -> None:
    """Record step k of every run, solve every working robot's QP, and (unless
    ``last``) move the robots on by one period."""
    params = fleet.params
    runs, count, n = fleet.runs, fleet.count, params.dimension
    t = k * params.control_period_s
    path_positions = np.array([path.position(t) for path in fleet.target_paths])
    x_d = path_positions[fleet.path_of_run]                              # (runs, n)
    series.target[k] = x_d
    series.target_velocity[k] = np.array([path.velocity_at(t) for path in fleet.target_paths])[fleet.path_of_run]
    points = fleet.controlled_points()
    broken_now = t >= fleet.breakdown_times
    if k:  # the controlled points' velocities over the last period (what odometry measures)
        fleet.point_velocities = (points - series.points[k - 1].reshape(-1, n)) / params.control_period_s
        fleet.point_velocities[broken_now] = 0.0  # a broken robot stands from the moment it breaks
    series.points[k] = points.reshape(runs, count, n)
    series.poses[k, :, :, :n] = fleet.centres.reshape(runs, count, n)
    series.poses[k, :, :, n] = fleet.headings.reshape(runs, count)
    series.broken[k] = broken_now.reshape(runs, count)
    # The simulated sensor reports its variance (0: exact), as a PoseWithCovarianceStamped does.
    measured = path_positions.copy()
    for index in fleet.noisy:
        measured[index] += fleet.noise[index].normal(0.0, fleet.target_noise_m[index], n)
    fleet.estimator.update(int(round(t * 1e9)), measured, position_variance=fleet.target_noise_m ** 2)
    working = np.flatnonzero(~broken_now)
    if not len(working):
        return
    run_w = fleet.run_of[working]
    v_hats = fleet.estimator.velocity()[fleet.path_of_run[run_w]]
    others, kinds, centroid, body = _seen(fleet, k, working, points, broken_now, controller.body_offset > 0)
    velocities = None
    if params.standoff:
        # Every robot's measured controlled-point velocity: standing robots'
        # barriers and the squeezed fallback use it.
        velocities = fleet.point_velocities
        if others.ndim == 3:
            velocities = velocities.reshape(runs, count, n)[run_w]
    steering = _steering(fleet, working) if params.standoff else None  # the paper's QP steers no car
    if steering is not None:
        turn_rates = np.asarray(fleet.estimator.turn_rate())[fleet.path_of_run[run_w]]
        steering.turn_rates = turn_rates[steering.robots]
    result = controller.step(points[working], others, kinds, x_d[run_w], v_hats,
                             centroid=centroid, slots=working, body=body, steering=steering,
                             other_velocities=velocities, bodies=_body_poses(fleet, working, others, body),
                             groups=fleet.group_of[working])
    if steering is not None:
        fleet.directions[working[steering.robots]] = steering.directions
        if steering.stalls is not None:
            fleet.stalls.put(working[steering.robots], steering.stalls)
    _record(series, k, fleet, working, result, v_hats)
    if last:
        return
    velocities = np.zeros((runs * count, n))
    velocities[working] = result.u
    fleet.move(velocities, working, broken_now, series.commands[k])


@timed(SEEN)
def _seen(fleet: _Fleet, k: int, working: np.ndarray, points: np.ndarray, broken_now: np.ndarray,
          offsets: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, BodyOffsets | None]:
    """What each working robot's QP gets of the others: (their points (B,
    count, n), or (count, n) shared by all in one run without a network
    model, kinds (B, count), the centroid (B, n) of the standoff
    formulation, the body offsets). Without a network model, the other
    robots of its own run where they are; a broken robot falls silent, and
    the same rule as the node's decides whether it counts as standing. With
    one, what it has heard of them (:class:`.network.FleetViews`)."""
    params = fleet.params
    runs, count, n = fleet.runs, fleet.count, params.dimension
    run_w = fleet.run_of[working]
    silent = broken_now.reshape(runs, count)[run_w]
    if fleet.views is None and runs == 1 and len(working) > 1:  # one array of the others for all (not N copies)
        others, body_others = points, fleet.offsets
    else:
        others, body_others = points.reshape(runs, count, n)[run_w], fleet.offsets.reshape(runs, count)[run_w]
    if fleet.views is not None:  # what each robot has heard, not where the others are
        fleet.views.update(k, points, fleet.point_velocities, ~broken_now)
        others, silent, travel, carried = fleet.views.observed(k, working, points, top_speed(params.input_limit, n),
                                                      np.linalg.norm(fleet.point_velocities, axis=-1))
        body_others = body_others + travel
    kinds = neighbour_kinds(params, silent)
    kinds[np.arange(len(working)), fleet.member_of[working]] = KIND_ABSENT
    if params.standoff and fleet.car_like.any():
        kinds[:] = car_like_pair_kinds(kinds, fleet.car_like[working], fleet.car_like.reshape(runs, count)[run_w])
    centroid = None
    if params.standoff and fleet.views is not None:
        centroid = cooperating_centroid(carried, ~silent)  # of whom it sees cooperate, where they are by now
    elif params.standoff:
        centroid = cooperating_centroid(points.reshape(runs, count, n), (~broken_now).reshape(runs, count))[run_w]
    body = BodyOffsets(fleet.offsets[working], body_others) if offsets or fleet.views is not None else None
    return others, kinds, centroid, body


def _body_poses(fleet: _Fleet, working: np.ndarray, others: np.ndarray,
                body: BodyOffsets | None) -> BodyPoses | None:
    """Where the bodies are, for the planar robots' body rows (2D): the
    working robots' own, and the others' as each one knows them: where they
    are, or, heard over a network model, their heard controlled points with
    r grown by their offset and their travel since (a body is within its
    offset of its point)."""
    if body is None or fleet.params.dimension != 2 or not fleet.planar.any():
        return None
    own, headings = fleet.centres[working], fleet.headings[working]
    if fleet.views is not None:
        return BodyPoses(own, headings, others, body.others)
    if others.ndim == 2:  # one run, one array of the others for all
        return BodyPoses(own, headings, fleet.centres, other_headings=fleet.headings)
    runs, count, n = fleet.runs, fleet.count, fleet.params.dimension
    run_w = fleet.run_of[working]
    return BodyPoses(own, headings, fleet.centres.reshape(runs, count, n)[run_w],
                     other_headings=fleet.headings.reshape(runs, count)[run_w])


@timed(RECORD)
def _record(series: _Series, k: int, fleet: _Fleet, working: np.ndarray, result: Any, v_hats: np.ndarray) -> None:
    """Store step k's answers of the working robots."""
    run_w = fleet.run_of[working]
    flat = (k, run_w, fleet.member_of[working])
    series.u[flat] = result.u
    series.estimates[flat] = v_hats
    series.slack[flat] = result.slack
    series.barrier[flat] = result.min_barrier
    series.fallback[flat] = result.fallback
    per_robot_s = result.solve_time_s / len(working)
    for run in np.unique(run_w):
        series.solve_times[run].extend([per_robot_s] * int(np.count_nonzero(run_w == run)))
    for position, reason in enumerate(result.reasons):
        if reason:
            series.reasons[run_w[position]].append(reason)


def _steering(fleet: _Fleet, working: np.ndarray) -> Steering | None:
    """The working car-like robots of the batch, or None."""
    cars = np.flatnonzero(fleet.car_like[working])
    if not len(cars):
        return None
    return Steering(cars, fleet.headings[working[cars]], np.full(len(cars), fleet.steering_slope),
                    np.full(len(cars), fleet.can_reverse), fleet.directions[working[cars]].copy(),
                    cars_only=fleet.cars_only[working[cars]], stalls=fleet.stalls.take(working[cars]))
