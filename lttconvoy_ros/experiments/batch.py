"""Success-rate benchmark: seeded random starts, both formulations, many cases.

A case is (dimension, N, robot model, target motion, variant), variant one of
'plain', 'obstacles', 'breakdown'. Each run starts the robots uniformly in a
box of half-width 6 m around the target, pairwise more than 1.6 m apart (the
unicycles' controlled points r + 2 l + 0.1 m apart: inside the barrier's safe
set, where it keeps the bodies r apart).
'breakdown': a third of the robots (leaving at least n + 1) stop for good at
0.5 s, as in the paper, chosen among those standing clear of the target's
path (farther than keep-out + r + 0.3 m from it all run). The opt-in variant
'breakdown-in-the-way' breaks the robot nearest to the path instead: the
target itself then drives within keep-out + r of a robot that cannot move,
leaving no room for an escort between them (docs/batch.md: a limitation, measured).

Success of one run means all of (``SuccessCriteria``, r the collision radius):
  * final |e| <= 0.05 r, the centroid of the working robots on the target;
  * final hull margin >= 0.25 r, the target well inside their hull;
  * no working robot ever closer to the target than the keep-out rho_min(N)
    (the standoff formulation's derived keep-out, the same number for both),
    except while its QP had no answer keeping both the keep-out and its
    collision barriers (the fallback then gives up the keep-out: squeezed
    between the target and an obstacle or a wreck), and until a breach that
    began so has ended (the keep-out's barrier then takes the robot out at
    its own rate: the recovery, not a new breach);
  * no working robot ever within 0.05 m of the target (Objective 3's "no
    overlap");
  * Objective 2 as :func:`..core.metrics.evaluate` judges it (steady
    ordering neighbours, their relative speed and distances);
  * with obstacles: no body ever inside one (to 0.01 r);
  * no two robots ever closer than r - 0.01 r (the metrics' collision tolerance);
  * every input within |u|_inf <= zeta;
  * converged (|e| <= 0.05 r from then on) within 80 % of the run;
  * with walls: every body at least the arena's margin inside (to 0.01 r);
  * with car-like robots: every command they got satisfies |omega| <= |v| / R_min.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from ..core.geometry import Arena, Obstacle, random_positions
from ..core.metrics import (
    COLLISION_TOLERANCE_RATIO,
    Tolerances,
    closest_approach,
    convergence_time,
    convoy_error_series,
    hull_margin,
    target_distances,
)
from ..core.nid import lookahead_point
from ..core.params import PAPER_3D, ConvoyParams, derived_sensing_radius
from ..core.qp import standoff_radii
from ..core.qp.standoff import working_radii
from ..core.scenarios import Breakdown, RobotSpec, Scenario, TargetMotion
from ..core.simulator import SimResult, simulate, simulate_many
from ..core.vehicles import MODEL_LIMITS, reference_offset
from ..core.vocabulary import RobotModel
from .depot import DepotCase, build_depot, depot_duration_s
from .generalization import GeneralCase, run_general
from .paper_fleet import PaperFleetCase, build_paper_fleet, paper_fleet_duration_s
from .suites import load_suite
from .target_paths import PathCase, build_target_path, settled_in_standing_phases
from .wide_fleets import WideCase, build_wide, wide_duration_s

_SUITE = load_suite('benchmark')
VARIANTS = tuple(_SUITE['variants'])
# Opt-in (lttconvoy-batch --blocked): a robot breaks down in the target's way,
# so the target itself drives within keep-out + r of it (docs/batch.md).
BLOCKED = str(_SUITE['opt_in_variant'])
MIN_SEPARATION_M = 1.6
HALF_WIDTH_M = 6.0
# The walls of the arena cases: the start box with 0.5 m to spare, and room
# ahead of the line target's end (5.4 m) for a formation.
ARENA = Arena(((-6.5, -6.5), (8.0, -6.5), (8.0, 6.5), (-6.5, 6.5)), margin=0.3)


@dataclass(frozen=True)
class Case:
    dimension: int
    robots: int
    model: str          # a RobotModel value: holonomic | unicycle
    target: str         # line | circle
    variant: str        # plain | obstacles | breakdown
    cars: int = 0       # of the robots, this many are car-like (Hunter 1.0), the first ones
    arena: bool = False  # inside walls (ARENA)

    @property
    def name(self) -> str:
        model = 'SI' if self.model == RobotModel.HOLONOMIC else 'uni'
        if self.cars:
            model += f'+{self.cars}car'
        return f'{self.dimension}D N={self.robots} {model} {self.target} {self.variant}' + (' arena' if self.arena
                                                                                          else '')

    @property
    def group(self) -> str:
        """The cases summed in one row of the by-group table: fleet sizes and
        the two 2D models together; the fleets with Hunters in one group."""
        if self.cars:
            return 'mixed fleets (1-2 Hunters)'
        return f'{self.dimension}D {self.target} {self.variant}'

    def model_of(self, robot: int) -> str:
        return RobotModel.CAR_LIKE.value if robot < self.cars else self.model

    @property
    def broken_count(self) -> int:
        """Robots that break down in the 'breakdown' variant: a third, leaving
        at least n + 1 working robots (a hull with an interior)."""
        if self.variant not in ('breakdown', BLOCKED):
            return 0
        return max(0, min(self.robots // 3, self.robots - (self.dimension + 1)))


@dataclass(frozen=True)
class SuccessCriteria:
    error_ratio: float = 0.05          # final |e| <= this * r
    hull_ratio: float = 0.25           # final hull margin >= this * r
    collision_ratio: float = COLLISION_TOLERANCE_RATIO  # inter-robot >= r - this * r
    converge_fraction: float = 0.8     # converged within this fraction of the run


def all_cases(blocked: bool = False) -> list[Case]:
    """Every case of the benchmark: 2D N = 3..8 (single integrator and unicycle),
    3D N = 4..8, line and circle targets, plain, obstacles, breakdown; with
    ``blocked`` also the breakdown-in-the-way variant; and the mixed fleets,
    2D N = 3..6 unicycles of which 1 or 2 car-like, line target, with and
    without the arena."""
    cases = []
    variants = VARIANTS + ((BLOCKED,) if blocked else ())
    for family in _SUITE['families']:  # experiments/suites/benchmark.yaml
        for robots in family['robots']:
            for model in family['models']:
                for target in family['targets']:
                    for variant in variants:
                        case = Case(int(family['dimension']), int(robots), str(model), str(target), variant)
                        if variant in ('breakdown', BLOCKED) and case.broken_count == 0:
                            continue  # no robot can break and leave a hull
                        cases.append(case)
    mixed = _SUITE['mixed']
    for robots in mixed['robots']:
        for cars in mixed['cars']:
            for arena in mixed['arena']:
                cases.append(Case(int(mixed['dimension']), int(robots), str(mixed['model']), str(mixed['target']),
                                  str(mixed['variant']), int(cars), bool(arena)))
    return cases


def case_params(case: Case, formulation: str) -> ConvoyParams:
    if case.dimension == 2:
        params = ConvoyParams(formulation=formulation)          # the paper's 2D experiment
        if RobotModel(case.model).planar:
            # Assumption 3 between bodies: R >= r + 2 lookahead + eta2.
            params = params.replace(sensing_radius=derived_sensing_radius(params, params.lookahead))
        return params
    return PAPER_3D.replace(control_rate_hz=50.0, formulation=formulation)


def case_radii(case: Case, params: ConvoyParams) -> tuple[float, float]:
    """(rho, rho_min) m of the case's fleet, as its controllers derive them."""
    return standoff_radii(params, case.robots, reference_offset(case.model, params.lookahead))


def case_duration_s(case: Case) -> float:
    return 90.0 if case.dimension == 2 else 25.0


def build_scenario(case: Case, seed: int, formulation: str) -> Scenario:
    """The scenario of one run (deterministic in ``seed``)."""
    n = case.dimension
    params = case_params(case, formulation)
    start = np.zeros(n)
    if case.target == 'line':
        velocity = np.zeros(n)
        velocity[0] = 0.06 if n == 2 else 1.0
        target = TargetMotion(motion='line', start=tuple(start), velocity=tuple(velocity))
    else:
        # 2D: radius 2 m at 0.05 rad/s (0.1 m/s < zeta = 0.2); 3D: the paper's circle.
        rate = 0.05 if n == 2 else 0.1
        center = start.copy()
        center[0] += 2.0
        target = TargetMotion(motion='circle', center=tuple(center), radius=2.0, angular_rate=rate,
                              start_angle=math.pi)
    obstacles: tuple[Obstacle, ...] = ()
    if case.variant == 'obstacles':
        rho, _ = case_radii(case, params)
        if n == 2:
            # Two posts on either side of the path, a formation's width apart.
            offset = rho + params.collision_radius + 0.8
            obstacles = (Obstacle((4.0, offset), 0.8), Obstacle((4.0, -offset), 0.8))
        else:
            # The paper's two balls, relative to the target's start.
            obstacles = (Obstacle((2.0, -2.0, 0.0), 1.2), Obstacle((2.0, 3.0, 0.0), 1.0))
    positions, headings, broken = _draw_start(case, params, target, obstacles, np.random.default_rng(seed))
    robots = tuple(RobotSpec(f'robot{i + 1}', tuple(float(x) for x in p), float(h), case.model_of(i))
                   for i, (p, h) in enumerate(zip(positions, headings, strict=True)))
    breakdowns = tuple(Breakdown(f'robot{i + 1}', 0.5) for i in sorted(broken))
    return Scenario(name=f'{case.name} seed {seed}', params=params, robots=robots, target=target,
                    duration_s=case_duration_s(case), obstacles=obstacles, breakdowns=breakdowns,
                    arena=ARENA if case.arena else None)


def _draw_start(case: Case, params: ConvoyParams, target: TargetMotion, obstacles: tuple[Obstacle, ...],
                rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """Start positions (N, n) m, headings (N,) rad and the robots that break down."""
    start = np.zeros(case.dimension)
    # Start outside the keep-out (plus the NID look-ahead): a run must not
    # begin in violation of what it is judged on.
    _, keepout = case_radii(case, params)
    path = np.array([target.position(t) for t in np.arange(0.0, case_duration_s(case), 0.25)])
    # A robot standing nearer the target's path than this leaves no room for
    # an escort between the target's keep-out and itself (0.3 m: how far a
    # robot moves before it breaks at 0.5 s).
    in_the_way_m = keepout + params.collision_radius + 0.3
    broken: list[int] = []
    for _ in range(1000):
        positions = random_positions(case.robots, start, HALF_WIDTH_M, MIN_SEPARATION_M,
                                     seed=int(rng.integers(2**31)), keepout=keepout + params.lookahead + 0.1)
        clear = all(np.linalg.norm(positions - np.array(o.center), axis=1).min() > o.radius + 0.3
                    for o in obstacles)
        clearance = np.linalg.norm(positions[:, None, :] - path[None, :, :], axis=2).min(axis=1)
        off_path = [i for i in range(case.robots) if clearance[i] >= in_the_way_m]
        if case.variant == 'breakdown':
            broken = off_path[:case.broken_count]
        elif case.variant == BLOCKED:
            # The nearest robot to the path and the next ones by index.
            nearest = int(np.argmin(clearance))
            broken = [nearest] + [i for i in range(case.robots) if i != nearest][:case.broken_count - 1]
            clear = clear and clearance[nearest] < in_the_way_m
        headings = rng.uniform(-math.pi, math.pi, case.robots)
        if RobotModel(case.model).planar:
            # Inside the barrier's safe set: the controlled points (look-ahead)
            # r + 2 l apart (with 0.1 m to spare), which keeps the bodies r apart.
            points = lookahead_point(positions, headings, params.lookahead)
            gaps = np.linalg.norm(points[:, None] - points[None], axis=2) + np.eye(case.robots) * 1e9
            clear = clear and gaps.min() > params.collision_radius + 2 * params.lookahead + 0.1
        if clear and len(broken) == case.broken_count:
            break
    return positions, headings, broken


def run_one(case: Case, seed: int, formulation: str,
            criteria: SuccessCriteria = SuccessCriteria()) -> dict[str, Any]:
    """Simulate one run and judge it; a JSON-ready record."""
    return run_many(case, [seed], formulation, criteria)[0]


def run_many(case: Case | GeneralCase | WideCase | DepotCase | PaperFleetCase | PathCase, seeds: Sequence[int],
             formulation: str,
             criteria: SuccessCriteria = SuccessCriteria()) -> list[dict[str, Any]]:
    """Simulate the runs of one case side by side (:func:`simulate_many`; each
    run is independent) and judge each; JSON-ready records in seed order.
    A generalization case draws a fleet per seed: its runs go one by one.
    A large fleet's case is the standoff formulation's only."""
    if isinstance(case, GeneralCase):
        return run_general(case, seeds, formulation)
    if isinstance(case, WideCase):
        scenarios = [build_wide(case, seed) for seed in seeds]
    elif isinstance(case, DepotCase):
        scenarios = [build_depot(case, seed) for seed in seeds]
    elif isinstance(case, PaperFleetCase):
        scenarios = [build_paper_fleet(case, seed) for seed in seeds]
    elif isinstance(case, PathCase):
        scenarios = [build_target_path(case, seed) for seed in seeds]
    else:
        scenarios = [build_scenario(case, seed, formulation) for seed in seeds]
    if isinstance(case, PathCase):
        results = [simulate(scenario) for scenario in scenarios]  # a path, and its duration, of each seed's own
    else:
        results = simulate_many(scenarios)
    return [judge(case.name, seed, formulation, result, criteria) for seed, result in zip(seeds, results, strict=True)]


def fleet_radii(scenario: Scenario, working_counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(rho, rho_min) m of a scenario's fleet with this many robots working,
    as its controllers derive them (:func:`..core.qp.standoff.working_radii`)."""
    offset = max(reference_offset(robot.model, scenario.params.lookahead) for robot in scenario.robots)
    return working_radii(scenario.params, working_counts, offset)


def breaches_not_squeezed(breached: np.ndarray, squeezed: np.ndarray) -> np.ndarray:
    """(T, W) bool: the keep-out breaches that count. ``breached`` and
    ``squeezed`` (T, W) per step and robot; a spell of consecutive breached
    steps that begins while the robot is squeezed (or the step after) does
    not count, however long it lasts: it ends as the keep-out's barrier
    takes the robot out."""
    starts = breached & ~np.vstack([np.zeros((1, breached.shape[1]), dtype=bool), breached[:-1]])
    spell = np.cumsum(starts, axis=0)                       # spell number per robot (0: before the first)
    counted = np.zeros_like(breached)
    for robot in range(breached.shape[1]):
        forgiven = np.zeros(int(spell[-1, robot]) + 1, dtype=bool)
        forgiven[spell[starts[:, robot] & squeezed[:, robot], robot]] = True
        counted[:, robot] = breached[:, robot] & ~forgiven[spell[:, robot]]
    return counted


def judge(case_name: str, seed: int, formulation: str, result: SimResult,
          criteria: SuccessCriteria = SuccessCriteria()) -> dict[str, Any]:
    """The success criteria (module docstring) of one simulated run."""
    scenario = result.scenario
    params = scenario.params
    r = params.collision_radius
    working = result.survivors()
    points = result.points
    bodies = result.poses[..., :params.dimension]
    errors = np.linalg.norm(convoy_error_series(points[:, working], result.target), axis=1)
    margin = hull_margin(points[-1, working], result.target[-1])
    _, keepout = fleet_radii(scenario, (~result.broken).sum(axis=1))        # (T,)
    to_target = target_distances(bodies[:, working], result.target)          # (T, W)
    min_target = float(np.min(to_target))
    # A robot squeezed between the target and an obstacle or a wreck keeps
    # its collision barriers and gives up the keep-out (.core.qp.fallback):
    # a breach during such a fallback is the designed reaction, not a failure.
    squeezed = result.fallback[:, working]
    squeezed = squeezed | np.roll(squeezed, 1, axis=0)
    breached = breaches_not_squeezed(to_target < keepout[:, None] - criteria.collision_ratio * r, squeezed)
    min_pair, _, _ = closest_approach(bodies)
    min_points, _, _ = closest_approach(points)
    max_input = float(np.max(np.abs(result.u)))
    converged = convergence_time(result.times, errors, criteria.error_ratio * r)
    objectives = result.evaluate().objectives
    checks = {
        'error': bool(errors[-1] <= criteria.error_ratio * r),
        'hull': bool(margin >= criteria.hull_ratio * r),
        'ordering': objectives['objective_2_flexible_ordering'].passed,
        'keepout': not bool(np.any(breached)),
        'overlap': bool(min_target > Tolerances().target_keepout_m),
        'collision': bool(min_pair >= r - criteria.collision_ratio * r),
        'input': bool(max_input <= params.input_limit + 1e-9),
        'converged': converged is not None and converged <= criteria.converge_fraction * scenario.duration_s,
    }
    for extra in ('arena', 'obstacles'):
        if extra in objectives:
            checks[extra] = objectives[extra].passed
    if scenario.target.motion == 'waypoints':
        # Where the target stands (its stops, the end), the formation has settled (.target_paths).
        checks['standing'] = settled_in_standing_phases(result.times, errors, scenario.target, scenario.duration_s,
                                                        criteria.error_ratio * r)
    cars = [i for i, robot in enumerate(scenario.robots) if robot.model == RobotModel.CAR_LIKE.value]
    if cars:
        # Every car-like base got commands it can execute: |omega| <= |v| / R_min.
        commands = result.commands[:-1, cars]
        radius = MODEL_LIMITS[RobotModel.CAR_LIKE].min_turning_radius
        checks['steering'] = bool(np.all(np.abs(commands[..., 1]) <= np.abs(commands[..., 0]) / radius + 1e-9))
    return {
        'case': case_name, 'seed': seed, 'formulation': formulation, 'success': all(checks.values()),
        'checks': checks, 'final_error_m': float(errors[-1]), 'hull_margin_m': float(margin),
        'min_target_distance_m': min_target, 'keepout_m': float(keepout.min()), 'min_inter_robot_m': min_pair,
        'min_controlled_point_m': min_points,
        'max_input_mps': max_input, 'convergence_time_s': converged,
        'fallbacks': int(result.fallback.sum()),
    }


def run_batch(cases: Sequence[Case | GeneralCase], seeds: Sequence[int], formulations: Sequence[str], workers: int,
              chunk: int, progress: bool, scheduler: str | None = None) -> list[dict[str, Any]]:
    """Every (case, seed, formulation) run on ``workers`` local processes, or
    on the Dask cluster whose scheduler is at ``scheduler`` (:mod:`.cluster`),
    ``chunk`` seeds of one case side by side per job; the records of the runs
    that finished (fewer than all after Ctrl-C, which stops the batch), in
    the order of the jobs, whichever finished first."""
    from concurrent.futures import ProcessPoolExecutor, as_completed

    from tqdm import tqdm

    seeds = list(seeds)
    # Longest jobs first (more robots, more steps) so the workers finish together.
    jobs = sorted(((case, seeds[k:k + chunk], formulation) for case in cases for formulation in formulations
                   for k in range(0, len(seeds), chunk)), key=lambda job: -_cost(job[0], job[2]))
    finished: dict[int, list[dict[str, Any]]] = {}
    if scheduler:
        from .cluster import cluster_executor
        pool = cluster_executor(scheduler)
    else:
        pool = ProcessPoolExecutor(max_workers=max(1, workers))
    try:
        with pool as executor:
            futures = {executor.submit(run_many, *job): index for index, job in enumerate(jobs)}
            with tqdm(total=len(cases) * len(seeds) * len(formulations), unit='run', file=sys.stderr,
                      disable=not progress, desc='batch') as bar:
                for future in as_completed(futures):
                    finished[futures[future]] = future.result()
                    bar.update(len(jobs[futures[future]][1]))
    except KeyboardInterrupt:
        pass
    return [record for index in sorted(finished) for record in finished[index]]


def _cost(case: Case | GeneralCase | WideCase | DepotCase | PaperFleetCase | PathCase, formulation: str) -> float:
    """Robot-steps of one run, roughly (the generalization cases draw theirs)."""
    if isinstance(case, WideCase):
        return case.robots * wide_duration_s(case) * 20.0
    if isinstance(case, DepotCase):
        return case.robots * depot_duration_s(case) * 20.0
    if isinstance(case, PaperFleetCase):
        return case.robots * paper_fleet_duration_s(case) * 20.0
    if isinstance(case, PathCase):
        return 6 * (400 * 20 if case.dimension == 2 else 60 * 50)
    if isinstance(case, GeneralCase):
        return 6 * (200 * 20 if case.dimension == 2 else 30 * 50)
    return case.robots * case_duration_s(case) * case_params(case, formulation).control_rate_hz


def select(cases: Sequence[Case | GeneralCase], spec: str | None) -> list[Case | GeneralCase]:
    """Cases whose name contains every space-separated word of ``spec``."""
    if not spec:
        return list(cases)
    words = spec.split()
    return [case for case in cases if all(word in case.name.split() for word in words)]


__all__ = ['Case', 'SuccessCriteria', 'all_cases', 'build_scenario', 'run_one', 'run_many', 'run_batch', 'judge',
           'select']
