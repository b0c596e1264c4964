"""The generalization suite: starts, targets and fleets drawn the way real fleets meet them.

A case is (dimension, start layout, variant); everything else is drawn per
seed, so that no two runs share a fleet:

* N: 3..8 robots in 2D (unicycles, the NID look-ahead l), 4..8 in 3D
  (holonomic); the breakdown variant draws at least n + 2;
* r uniform in [1, 2] m; R = r + 2 l + eta2 (Assumption 3 between bodies);
* the target: in 2D, half the seeds a line at |v|_inf up to 0.9 zeta in a
  random direction, half a circle at up to 0.8 zeta whose radius (at least
  3 rho) keeps the outermost escort within 0.9 zeta; in 3D a line at up to 0.9 zeta or a
  circle of radius 2..4 m with centripetal acceleration up to 0.5 m/s^2;
  with the far starts (cluster, line) the 2D line speed is at most 0.5 zeta
  (closing in at zeta - |v| from 12 m away would take the run's length many
  times over);
* start layouts: 'cluster' (robots a few mm beyond their barrier's reach of
  one another, 8-12 m away in 2D, 10-20 m in 3D), 'line' (strung along a
  line, 3-8 m to the side of the target), 'lattice' (a square or cubic
  lattice as tight as the barrier allows, the target in a hole in it),
  'coplanar' (3D: every robot on one plane through the target); the
  controlled points r + 2 l plus 2-10 mm apart (the tightest start inside the
  barrier's safe set), and every one clear of the target's keep-out by what
  the target covers while the estimator learns its velocity (2 / chi2 s);
* variants: 'plain'; 'post' (one obstacle, radius 0.2-0.6 m in 2D and
  0.3-1.0 m in 3D, centred on the target's path); 'breakdown' (1 .. N - n - 1
  robots, any of them, inner ones included, stop for good at random times).
  With a post or a breakdown the target drives a line: on a circle it would
  come back to the post or the wreck every lap, and no run would settle.

A run has three parts: the approach (1.5 times the time to close the start
distance at zeta - |v|_inf), then 30 s (2D) or 5 s (3D) in which the post
is met or the robots break down, then ``SETTLE_S`` to settle; with
breakdowns also the time the target takes to carry the formation past a
wreck left inside it, 2 (rho + R) / |v_d| (at most ``PASS_CAP_S``), and
longer where the run shows a wreck that the target reaches later
(:func:`simulate_general`); with a post (rho + R) / |v_d| after the target
reaches it (the same cap). Every case runs on the node's defaults but for
what a user sets: the fleet, r, zeta (3D: the paper's 6 m/s, at a 50 Hz
control rate), R derived as the node derives it; the estimator is the
standoff formulation's default (the IMM filter, docs/estimator.md).
Success is :func:`.batch.judge`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Sequence

import numpy as np

from ..core.errors import ScenarioError
from ..core.geometry import Obstacle
from ..core.metrics import hull_margin
from ..core.params import PAPER_3D, ConvoyParams, derived_sensing_radius
from ..core.qp import standoff_radii
from ..core.scenarios import Breakdown, RobotSpec, Scenario, TargetMotion
from ..core.simulator import SimResult, simulate
from ..core.vehicles import reference_offset
from ..core.vocabulary import RobotModel
from .suites import load_suite

# The suite's tables and numbers: experiments/suites/generalization.yaml.
_SUITE = load_suite('generalization')
LAYOUTS_2D = tuple(_SUITE['layouts'][2])
LAYOUTS_3D = tuple(_SUITE['layouts'][3])
VARIANTS = tuple(_SUITE['variants'])
# How long a run goes on after the last event (approach, breakdown, post), s.
SETTLE_S = {int(dimension): float(value) for dimension, value in _SUITE['settle_s'].items()}
# With breakdowns, at most this much longer (s): the time the formation
# needs to pass over a wreck left inside it, 2 (rho + R) / |v_d|.
PASS_CAP_S = float(_SUITE['pass_cap_s'])


@dataclass(frozen=True)
class GeneralCase:
    dimension: int
    layout: str
    variant: str

    @property
    def name(self) -> str:
        return f'G {self.dimension}D {self.layout} {self.variant}'

    @property
    def group(self) -> str:
        """The row of the by-group table: the start layouts together."""
        return f'G {self.dimension}D {self.variant}'

    @property
    def model(self) -> str:
        return (RobotModel.UNICYCLE if self.dimension == 2 else RobotModel.HOLONOMIC).value


def general_cases() -> list[GeneralCase]:
    return [GeneralCase(dimension, layout, variant)
            for dimension, layouts in ((2, LAYOUTS_2D), (3, LAYOUTS_3D))
            for layout in layouts for variant in VARIANTS]


def _params(case: GeneralCase, rng: np.random.Generator, formulation: str) -> ConvoyParams:
    """The node's defaults but for what a user sets: r, zeta (the paper's
    3D 6 m/s) and, for aerial robots that fast, a 50 Hz control rate; R
    derived as the node derives it."""
    r = float(rng.uniform(1.0, 2.0))
    if case.dimension == 2:
        base = ConvoyParams(formulation=formulation, collision_radius=r)
        return base.replace(sensing_radius=derived_sensing_radius(base, base.lookahead))
    base = replace(PAPER_3D, control_rate_hz=50.0, formulation=formulation, collision_radius=r)
    return base.replace(sensing_radius=derived_sensing_radius(base, 0.0))


def _direction(rng: np.random.Generator, n: int) -> np.ndarray:
    d = rng.normal(size=n)
    return d / np.linalg.norm(d)


def _target(case: GeneralCase, params: ConvoyParams, rho: float, rng: np.random.Generator) -> TargetMotion:
    n, zeta = case.dimension, params.input_limit
    far = case.layout in ('cluster', 'line')
    if case.variant != 'plain' or rng.uniform() < 0.5:
        top = 0.5 if (far and n == 2) else 0.9
        d = _direction(rng, n)
        velocity = d * (rng.uniform(0.1, top) * zeta / np.max(np.abs(d)))
        return TargetMotion(motion='line', start=(0.0,) * n, velocity=tuple(float(v) for v in velocity))
    if n == 2:
        speed = float(rng.uniform(0.3, 0.8)) * zeta
        # The escort on the outside moves at speed (R + rho) / R: keep it within 0.9 zeta.
        radius = max(3.0 * rho, 1.2 * rho * speed / (0.9 * zeta - speed))
    else:
        radius = float(rng.uniform(2.0, 4.0))
        speed = math.sqrt(float(rng.uniform(0.05, 0.5)) * radius)
    angle = float(rng.uniform(-math.pi, math.pi))
    sense = 1.0 if rng.uniform() < 0.5 else -1.0
    # The circle passes through the origin at t = 0.
    center = np.zeros(n)
    center[:2] = -radius * np.array([math.cos(angle), math.sin(angle)])
    return TargetMotion(motion='circle', center=tuple(float(c) for c in center), radius=radius,
                        angular_rate=sense * speed / radius, start_angle=angle)


def _layout(case: GeneralCase, count: int, spacing: float, clear_m: float,
            rng: np.random.Generator) -> np.ndarray:
    """Start positions (count, n) of the controlled points, the target at the
    origin; every one farther than ``clear_m`` from it."""
    n = case.dimension
    if case.layout == 'lattice':
        side = 2 * math.ceil((clear_m / spacing) + count ** (1 / n)) + 2
        cells = np.array(np.meshgrid(*[np.arange(side)] * n, indexing='ij')).reshape(n, -1).T.astype(float)
        for _ in range(100):
            grid = (cells - cells.mean(axis=0) + rng.uniform(-0.5, 0.5, n)) * spacing
            distance = np.linalg.norm(grid, axis=1)
            # The cells nearest the target outside its keep-out: the target stands in a hole of the lattice.
            chosen = grid[np.argsort(np.where(distance > clear_m, distance, np.inf), kind='stable')[:count]]
            if hull_margin(chosen, np.zeros(n)) > 0.05:  # the target inside, by 5 cm
                break
        return _rotate(chosen, rng)
    if case.layout == 'line':
        along = _direction(rng, n)
        across = _direction(rng, n)
        across -= (across @ along) * along
        across /= np.linalg.norm(across)
        offsets = (np.arange(count) - (count - 1) / 2)[:, None] * along[None, :] * spacing
        return offsets + across * max(rng.uniform(3.0, 8.0), clear_m)
    if case.layout == 'coplanar':
        basis = np.linalg.svd(_direction(rng, 3)[None, :])[2][1:]
        return _spread(count, 2, spacing, rng, half_width=2.0 * clear_m, keepout=clear_m) @ basis
    distance = rng.uniform(8.0, 12.0) if n == 2 else rng.uniform(10.0, 20.0)
    return _spread(count, n, spacing, rng, half_width=0.5 * spacing * count ** (1 / n),
                   keepout=0.0) + _direction(rng, n) * distance


def _rotate(points: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    q, _ = np.linalg.qr(rng.normal(size=(points.shape[1],) * 2))
    return points @ q


def _spread(count: int, n: int, spacing: float, rng: np.random.Generator, half_width: float,
            keepout: float) -> np.ndarray:
    """``count`` points in a box, pairwise at least ``spacing`` apart and
    farther than ``keepout`` from its centre (the box grows by 10 % until
    they fit: started small, the points come out packed)."""
    points: list[np.ndarray] = []
    while len(points) < count:
        points = []
        for _ in range(2000):
            candidate = rng.uniform(-half_width, half_width, size=n)
            if np.linalg.norm(candidate) > keepout and all(np.linalg.norm(candidate - p) >= spacing for p in points):
                points.append(candidate)
                if len(points) == count:
                    break
        half_width *= 1.1
    return np.array(points)


def _post(target: TargetMotion, events_end_s: float, points: np.ndarray, clear_m: float,
          rng: np.random.Generator) -> tuple[Obstacle, float]:
    """One obstacle on the target's path, clear of the starts, and when the
    target reaches it (s): 30-100 % of ``events_end_s`` in, or later when the
    path runs among the starts until then."""
    radius = float(rng.uniform(0.2, 0.6) if points.shape[1] == 2 else rng.uniform(0.3, 1.0))
    for attempt in range(200):
        stretch = 1.0 + attempt // 50        # 1, 2, 3, 4 times the window
        time_s = float(rng.uniform(0.3, stretch)) * events_end_s
        center = target.position(time_s)
        if np.linalg.norm(points - center, axis=1).min() > radius + clear_m:
            return Obstacle(tuple(float(c) for c in center), radius), time_s
    raise ScenarioError('no place on the target path clear of the starts for the post')


def build_general_scenario(case: GeneralCase, seed: int, formulation: str) -> Scenario:
    """The scenario of one run (deterministic in ``seed``)."""
    rng = np.random.default_rng([case.dimension, LAYOUTS_3D.index(case.layout), VARIANTS.index(case.variant), seed])
    n = case.dimension
    params = _params(case, rng, formulation)
    low = max(n + 2 if case.variant == 'breakdown' else n + 1, 3)
    count = int(rng.integers(low, 9))
    offset = reference_offset(case.model, params.lookahead)
    rho, rho_min = standoff_radii(params, count, offset)
    target = _target(case, params, rho, rng)
    # The tightest start inside the barrier's safe set: controlled points r + 2 l + a few mm apart.
    spacing = params.collision_radius + 2 * offset + float(rng.uniform(0.002, 0.010))
    # Clear of the keep-out for as long as the estimator needs to learn the
    # target's velocity (2 / chi2 s): until then a robot cannot know how
    # fast the keep-out comes at it.
    speed = float(np.linalg.norm(target.velocity_at(0.0)))
    clear_m = rho_min + 2 * offset + 0.1 + speed * 2.0 / params.chi2
    points = _layout(case, count, spacing, clear_m, rng)
    closing = max(params.input_limit - target.speed_bound_inf(), 0.05 * params.input_limit)
    far = float(np.max(np.linalg.norm(points, axis=1)))
    events_end = 1.5 * max(far - rho, 0.0) / closing + (30.0 if n == 2 else 5.0)
    obstacles: tuple[Obstacle, ...] = ()
    if case.variant == 'post':
        post, met_s = _post(target, events_end, points, offset + 0.3, rng)
        obstacles, events_end = (post,), max(events_end, met_s)
    settle = SETTLE_S[n]
    if case.variant == 'breakdown':
        # A wreck inside the formation stays there until the target has
        # carried the formation past it: the formation cannot be steady
        # before (at 0.03 m/s that takes minutes).
        settle += min(PASS_CAP_S, 2.0 * (rho + params.sensing_radius) / max(speed, 1e-9))
    elif case.variant == 'post':
        # The same for the post, from when the target reaches it.
        settle += min(PASS_CAP_S, (rho + params.sensing_radius) / max(speed, 1e-9))
    duration = round(events_end + settle, 1)
    headings = rng.uniform(-math.pi, math.pi, count)
    # The layout places the controlled points; a planar robot's body stands l behind its point.
    bodies = points.copy()
    if n == 2:
        bodies -= offset * np.stack([np.cos(headings), np.sin(headings)], axis=1)
    breakdowns: tuple[Breakdown, ...] = ()
    if case.variant == 'breakdown':
        chosen = rng.choice(count, size=int(rng.integers(1, count - n)), replace=False)
        breakdowns = tuple(Breakdown(f'robot{i + 1}', round(float(rng.uniform(0.5, events_end)), 2))
                           for i in sorted(int(c) for c in chosen))
    robots = tuple(RobotSpec(f'robot{i + 1}', tuple(float(x) for x in bodies[i]), float(headings[i]), case.model)
                   for i in range(count))
    return Scenario(name=f'{case.name} seed {seed}', params=params, robots=robots, target=target,
                    duration_s=duration, obstacles=obstacles, breakdowns=breakdowns)


def simulate_general(case: GeneralCase, seed: int, formulation: str) -> SimResult:
    """One run of the case. With breakdowns, a run that ends before the
    target has carried the formation past every wreck near its line, and
    SETTLE_S after that, is run again to that length (at most PASS_CAP_S
    longer): where the robots break is known only from the run, and a wreck
    left far ahead of a slow target is met minutes after the others."""
    scenario = build_general_scenario(case, seed, formulation)
    result = simulate(scenario)
    if case.variant != 'breakdown':
        return result
    wrecks = result.points[-1, result.broken[-1]]
    rho, _ = standoff_radii(scenario.params, len(scenario.robots), reference_offset(case.model,
                                                                                  scenario.params.lookahead))
    clear_s = max((_leaves_s(scenario.target, wreck, rho + scenario.params.sensing_radius) for wreck in wrecks),
                  default=0.0)
    needed_s = round(min(clear_s + SETTLE_S[case.dimension], scenario.duration_s + PASS_CAP_S), 1)
    if needed_s <= scenario.duration_s:
        return result
    return simulate(replace(scenario, duration_s=needed_s))


def _leaves_s(target: TargetMotion, point: np.ndarray, distance_m: float) -> float:
    """When (s) a target on a line is last within ``distance_m`` of ``point`` (0: never)."""
    start, velocity = target.position(0.0), target.velocity_at(0.0)
    # |start + v t - point| = distance: the later root.
    offset = start - point
    a, b, c = float(velocity @ velocity), 2.0 * float(offset @ velocity), float(offset @ offset) - distance_m ** 2
    discriminant = b * b - 4.0 * a * c
    if a <= 0.0 or discriminant < 0.0:
        return 0.0
    return max(0.0, (-b + math.sqrt(discriminant)) / (2.0 * a))


def run_general(case: GeneralCase, seeds: Sequence[int], formulation: str) -> list[dict[str, Any]]:
    """Simulate and judge the runs of one case (each seed its own fleet, so one by one)."""
    from .batch import judge  # batch runs these cases too
    return [judge(case.name, seed, formulation, simulate_general(case, seed, formulation)) for seed in seeds]
