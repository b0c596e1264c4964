"""Scenarios: a fleet, a target motion, obstacles, breakdowns and parameters.

Built-in scenarios are YAML files in ``lttconvoy_ros/scenarios/`` and go
through the same parser as user files (:func:`load_scenario_file`). Schema::

    name: my_fleet
    description: free text
    duration_s: 60
    params: {collision_radius: 1.5, input_limit: 0.2, dimension: 2, ...}  # ConvoyParams fields
    robot_model: unicycle            # default for robots: holonomic (alias single_integrator) | unicycle | car_like
    robots:                          # or random_start (below)
      - {name: hunter, position: [0.5, 0.5], heading: 0.0, model: car_like}
    random_start: {count: 3, seed: 0, half_width: 6.0, min_separation: 1.6}
    target:
      motion: line                   # static | line | circle | waypoints | recorded
      start: [1.0, 2.5]              # static, line: initial position (m)
      velocity: [0.06, 0.0]          # line (m/s)
      center: [6, 10, 0]             # circle: centre (m)
      radius: 2.0                    # circle: radius (m)
      angular_rate: 0.1              # circle: omega (rad/s), speed = radius * omega
      start_angle: 3.14159           # circle: initial angle (rad)
      waypoints: [[0, 0], [4, 0]]    # waypoints: two or more (m), driven straight from one to the next
      speeds: 0.05                   # waypoints: m/s, one for all legs or one per leg (default 0.05)
      dwell_s: [10, 0]               # waypoints: s standing at each (the first: the start), or one for all
      times_s: [0.0, 0.1, ...]       # recorded: sample times from the start (s), increasing
      positions: [[0, 0], ...]       # recorded: sample positions (m); lttconvoy-sim --target-recording
                                     # reads them from a rosbag2 recording (..recording.target_path)
    obstacles: [{center: [2, 8, 0], radius: 1.2}]
    arena: {vertices: [[0, 0], [5, 0], [5, 5], [0, 5]], margin: 0.3}   # convex polygon (x, y; m)
    breakdowns: [{robot: robot4, time_s: 0.5}]
    network: {range_m: 4.4, fast_rate_hz: 10, summary_rate_hz: 1, loss: 0.1, delay_s: 0.05}   # simulator (.network)
    target_noise_m: 0.01             # simulator: white noise (m) on the target's measured position

With an arena, every robot's start (base_link) and the target's whole path
must lie at least ``margin`` inside it; random starts are drawn inside it.
Refused, with one sentence naming the key and the fix
(:mod:`.scenario_checks`): an unknown key at any level (the target's by its
motion), fewer than n + 1 robots, two starts closer than r, a start inside an
obstacle, a robot broken twice or outside the run, breakdowns that leave
fewer than n + 1 working robots. :func:`with_overrides` reads its result
back through the same checks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property
from importlib import resources
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import yaml

from . import scenario_checks as checks
from .errors import ConvoyError, ScenarioError
from .geometry import Arena, Obstacle, random_positions
from .network import NetworkModel, network_from_dict
from .params import ConvoyParams, body_problems, check_target_speed, derived_sensing_radius, from_mapping
from .target_paths import SUSTAINED_SPEED_WINDOW_S, Track, per_item, recorded_track, waypoint_track
from .vehicles import reference_offset
from .vocabulary import RobotModel, choice

TARGET_MOTIONS = ('static', 'line', 'circle', 'waypoints', 'recorded')
# A waypoint path's leg speed (m/s) when a file gives none: the paper's slow 2D targets.
DEFAULT_WAYPOINT_SPEED_MPS = 0.05
# The paper's name of the holonomic model, accepted in scenario files.
MODEL_ALIASES = {'single_integrator': RobotModel.HOLONOMIC.value}


@dataclass(frozen=True)
class RobotSpec:
    """One robot: name, initial position (m), heading (rad, 2D) and motion model."""

    name: str
    position: tuple[float, ...]
    heading: float = 0.0
    model: str = RobotModel.HOLONOMIC.value


@dataclass(frozen=True)
class TargetMotion:
    """The escorted target's path: 'static', 'line', 'circle', 'waypoints'
    (driven at ``speeds``, standing ``dwell_s`` at each) or 'recorded'
    (samples ``times_s``, ``positions`` of a real target's path)."""

    motion: str = 'static'
    start: tuple[float, ...] = (0.0, 0.0)
    velocity: tuple[float, ...] = (0.0, 0.0)
    center: tuple[float, ...] = (0.0, 0.0)
    radius: float = 1.0
    angular_rate: float = 0.0
    start_angle: float = 0.0
    waypoints: tuple[tuple[float, ...], ...] = ()
    speeds: tuple[float, ...] = ()
    """m/s, one per leg."""
    dwell_s: tuple[float, ...] = ()
    """s, one per waypoint."""
    times_s: tuple[float, ...] = ()
    positions: tuple[tuple[float, ...], ...] = ()

    @cached_property
    def track(self) -> Track | None:
        """The knots of a waypoint or recorded path (.target_paths); None for the others."""
        if self.motion == 'waypoints':
            return waypoint_track(self.waypoints, self.speeds, self.dwell_s)
        if self.motion == 'recorded':
            return recorded_track(self.times_s, self.positions)
        return None

    def position(self, t: float) -> np.ndarray:
        """Target position at time t (s), metres."""
        if self.track is not None:
            return self.track.position(t)
        if self.motion == 'circle':
            angle = self.start_angle + self.angular_rate * t
            offset = np.zeros(len(self.center))
            offset[0], offset[1] = math.cos(angle), math.sin(angle)
            return np.asarray(self.center, dtype=float) + self.radius * offset
        start = np.asarray(self.start, dtype=float)
        if self.motion == 'line':
            return start + np.asarray(self.velocity, dtype=float) * t
        return start

    def velocity_at(self, t: float) -> np.ndarray:
        """Target velocity at time t (s), m/s: for the circle the paper's
        v_d = radius * omega [cos(theta + pi/2), sin(theta + pi/2), 0]."""
        if self.track is not None:
            return self.track.velocity(t)
        if self.motion == 'circle':
            angle = self.start_angle + self.angular_rate * t
            out = np.zeros(len(self.center))
            out[0] = self.radius * self.angular_rate * math.cos(angle + math.pi / 2)
            out[1] = self.radius * self.angular_rate * math.sin(angle + math.pi / 2)
            return out
        if self.motion == 'line':
            return np.asarray(self.velocity, dtype=float)
        return np.zeros(len(self.start))

    def speed_bound_inf(self) -> float:
        """Upper bound of |v_d|_inf over the whole path, m/s (a recorded
        path's sustained speed: .target_paths.SUSTAINED_SPEED_WINDOW_S)."""
        if self.track is not None:
            return self.track.speed_bound_inf(SUSTAINED_SPEED_WINDOW_S if self.motion == 'recorded' else 0.0)
        if self.motion == 'circle':
            return abs(self.radius * self.angular_rate)
        if self.motion == 'line':
            return float(np.max(np.abs(self.velocity)))
        return 0.0


@dataclass(frozen=True)
class Breakdown:
    """Robot ``robot`` stops for good at ``time_s`` seconds (stays where it is)."""

    robot: str
    time_s: float


@dataclass(frozen=True)
class Scenario:
    name: str
    params: ConvoyParams
    robots: tuple[RobotSpec, ...]
    target: TargetMotion
    duration_s: float
    obstacles: tuple[Obstacle, ...] = ()
    breakdowns: tuple[Breakdown, ...] = ()
    description: str = ''
    arena: Arena | None = None
    network: NetworkModel | None = None
    """What each robot hears of the others (the simulator; None: every position, at once)."""
    target_noise_m: float = 0.0
    """The simulator's target measurements: white noise of this standard deviation (m) on each axis."""
    random_start: Mapping[str, Any] | None = field(default=None, compare=False)

    @property
    def robot_names(self) -> list[str]:
        return [robot.name for robot in self.robots]


def _vector(value: Any, dimension: int, what: str) -> tuple[float, ...]:
    try:
        vector = tuple(float(x) for x in value)
    except (TypeError, ValueError):
        raise ScenarioError(f'{what}: expected a list of {dimension} numbers, got {value!r}') from None
    if len(vector) != dimension or not all(math.isfinite(x) for x in vector):
        raise ScenarioError(f'{what}: expected {dimension} finite numbers, got {value!r}')
    return vector


def _non_negative(value: Any, what: str) -> float:
    number = _number(value, what)
    if number < 0:
        raise ScenarioError(f'{what}: expected a finite number >= 0, got {value!r}')
    return number


def _number(value: Any, what: str, positive: bool = False) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ScenarioError(f'{what}: expected a number, got {value!r}') from None
    if not math.isfinite(number) or (positive and number <= 0):
        raise ScenarioError(f'{what}: expected a {"positive " if positive else ""}finite number, '
                            f'got {value!r}')
    return number


KNOWN_KEYS = {'name', 'description', 'duration_s', 'params', 'robot_model', 'robots',
              'random_start', 'target', 'obstacles', 'breakdowns', 'arena', 'network', 'target_noise_m'}


def scenario_from_dict(data: Mapping[str, Any], seed: int | None = None, feasible: bool = True) -> Scenario:
    """Parse and validate a scenario mapping; ``seed`` overrides random_start.seed.
    ``feasible=False`` skips the checks that a fleet can convoy (a recording's
    scenario is what ran, a fault's infeasible start included)."""
    if not isinstance(data, Mapping):
        raise ScenarioError('a scenario must be a mapping (YAML dictionary)')
    unknown = sorted(set(data) - KNOWN_KEYS)
    if unknown:
        raise ScenarioError(f'unknown scenario keys {unknown}; known: {sorted(KNOWN_KEYS)}')
    name = str(data.get('name', 'unnamed'))
    try:
        params = from_mapping(data.get('params') or {})
    except ConvoyError as exc:
        raise ScenarioError(f'scenario {name}: {exc}') from None
    n = params.dimension
    duration = _number(data.get('duration_s', 60.0), 'duration_s', positive=True)
    target = target_motion(data.get('target') or {'motion': 'static', 'start': [0.0] * n}, n)
    speed_problems = check_target_speed(params, target.speed_bound_inf())
    if speed_problems:
        raise ScenarioError(f'scenario {name}: {speed_problems[0]}')
    arena = _arena(data.get('arena'))
    robots, random_start = _robots(data, target, n, seed, arena)
    offset = max(reference_offset(robot.model, params.lookahead) for robot in robots)
    if 'sensing_radius' not in (data.get('params') or {}):  # derived for the fleet's bodies, as the node does
        params = params.replace(sensing_radius=derived_sensing_radius(params, offset))
    body = body_problems(params, offset)
    if body:
        raise ScenarioError(f'scenario {name}: {body[0]}')
    names = [robot.name for robot in robots]
    listed = checks.entries(data.get('obstacles'), 'obstacles', checks.OBSTACLE_KEYS)
    obstacles = [Obstacle(_vector(entry.get('center'), n, f'obstacles[{index}].center'),
                          _number(entry.get('radius'), f'obstacles[{index}].radius', positive=True))
                 for index, entry in enumerate(listed)]
    if feasible:
        checks.check_fleet(names, np.array([robot.position for robot in robots]), n, params.collision_radius,
                           obstacles)
    breakdowns = _breakdowns(data.get('breakdowns'), names)
    if feasible:
        checks.check_breakdowns(names, [(b.robot, b.time_s) for b in breakdowns], duration, n)
    if arena is not None:
        _check_inside(arena, robots, target, duration, params.control_period_s)
    return Scenario(name=name, params=params, robots=tuple(robots), target=target,
                    duration_s=duration, obstacles=tuple(obstacles), breakdowns=tuple(breakdowns),
                    description=str(data.get('description', '')), random_start=random_start, arena=arena,
                    network=network_from_dict(data.get('network')),
                    target_noise_m=_non_negative(data.get('target_noise_m', 0.0), 'target_noise_m'))


def _breakdowns(data: Any, names: Sequence[str]) -> list[Breakdown]:
    breakdowns = []
    for index, entry in enumerate(checks.entries(data, 'breakdowns', checks.BREAKDOWN_KEYS)):
        robot = str(entry.get('robot'))
        if robot not in names:
            raise ScenarioError(f'breakdowns[{index}]: unknown robot {robot!r}; robots: {list(names)}')
        breakdowns.append(Breakdown(robot, _number(entry.get('time_s'), f'breakdowns[{index}].time_s')))
    return breakdowns


def _arena(data: Any) -> Arena | None:
    if data is None:
        return None
    if not isinstance(data, Mapping) or set(data) - {'vertices', 'margin'}:
        raise ScenarioError(f'arena must be a mapping with vertices [[x, y], ...] and an optional margin (m), '
                            f'got {data!r}')
    vertices = [_vector(vertex, 2, f'arena.vertices[{k}]') for k, vertex in enumerate(data.get('vertices') or [])]
    try:
        return Arena(tuple(vertices), _number(data.get('margin', 0.0), 'arena.margin'))  # type: ignore[arg-type]
    except ConvoyError as exc:
        raise ScenarioError(f'arena: {exc}') from None


def scenario_warnings(scenario: Scenario) -> list[str]:
    """What a convoy node would warn of at start-up for the scenario's
    parameters (:func:`.params.check`), and, the target's path being known
    here, where it leaves the standoff ring too little room inside the walls
    (:func:`.qp.standoff.path_room_problem`; a node, not knowing the path,
    says so in its diagnostics once the target is there)."""
    from .params import check
    from .qp.standoff import path_room_problem, standoff_radii
    warnings = list(check(scenario.params, len(scenario.obstacles)).warnings)
    if scenario.arena is not None and scenario.params.standoff and scenario.params.dimension == 2:
        offset = max(reference_offset(robot.model, scenario.params.lookahead) for robot in scenario.robots)
        rho = standoff_radii(scenario.params, len(scenario.robots), offset)[0]
        period_s = scenario.params.control_period_s
        times = np.arange(0.0, scenario.duration_s + period_s / 2, period_s)
        problem = path_room_problem(scenario.arena, rho, offset, scenario.params.barrier_gain, times,
                                    np.array([scenario.target.position(t) for t in times]))
        warnings += [] if problem is None else [problem]
    return warnings


def _check_inside(arena: Arena, robots: Sequence[RobotSpec], target: TargetMotion, duration_s: float,
                  period_s: float) -> None:
    """Every start and the target's path at least the margin inside the arena."""
    for robot in robots:
        room = float(arena.clearance(np.array(robot.position)))
        if room < 0:
            raise ScenarioError(f'robot {robot.name} starts at {list(robot.position)}, {-room:.3f} m outside '
                                f'the arena (with its margin {arena.margin} m): move it or the walls')
    times = np.arange(0.0, duration_s + period_s / 2, period_s)
    path = np.array([target.position(t) for t in times])
    outside = np.flatnonzero(arena.clearance(path) < 0)
    if len(outside):
        worst = int(outside[0])
        raise ScenarioError(f'the target leaves the arena (with its margin {arena.margin} m) '
                            f'at t = {times[worst]:.1f} s, '
                            f'at {path[worst].round(3).tolist()}: shorten duration_s or change its path or the walls')


def target_motion(given: Any, n: int) -> TargetMotion:
    """A target path from its mapping (the scenario file's ``target``), validated."""
    motion = given.get('motion', 'static') if isinstance(given, Mapping) else None
    if motion not in TARGET_MOTIONS:
        raise ScenarioError(f'target.motion must be one of {TARGET_MOTIONS}, got {motion!r}')
    target_data = checks.mapping(given, f'target (motion {motion})', checks.TARGET_KEYS[motion])
    if motion == 'circle':
        return TargetMotion(
            motion='circle', center=_vector(target_data.get('center'), n, 'target.center'),
            radius=_number(target_data.get('radius', 2.0), 'target.radius', positive=True),
            angular_rate=_number(target_data.get('angular_rate', 0.1), 'target.angular_rate'),
            start_angle=_number(target_data.get('start_angle', 0.0), 'target.start_angle'))
    if motion == 'waypoints':
        raw = target_data.get('waypoints')
        points = tuple(_vector(point, n, f'target.waypoints[{index}]')
                       for index, point in enumerate(raw if isinstance(raw, (list, tuple)) else [raw]))
        if len(points) < 2:
            raise ScenarioError(f'target.waypoints: expected two or more points, got {raw!r}')
        speeds = per_item(target_data.get('speeds', DEFAULT_WAYPOINT_SPEED_MPS), len(points) - 1, 'target.speeds',
                          positive=True)
        dwell = per_item(target_data.get('dwell_s', 0.0), len(points), 'target.dwell_s', positive=False)
        waypoint_track(points, speeds, dwell)  # validated here (a waypoint repeated)
        return TargetMotion(motion='waypoints', start=points[0], waypoints=points, speeds=tuple(speeds),
                            dwell_s=tuple(dwell))
    if motion == 'recorded':
        raw_positions = target_data.get('positions')
        positions = tuple(_vector(point, n, f'target.positions[{index}]')
                          for index, point in enumerate(raw_positions if isinstance(raw_positions, (list, tuple))
                                                        else [raw_positions]))
        times = tuple(_number(t, f'target.times_s[{index}]')
                      for index, t in enumerate(target_data.get('times_s') or []))
        recorded_track(times, positions)  # validated here, with the file's names
        return TargetMotion(motion='recorded', start=positions[0], times_s=times, positions=positions)
    velocity = target_data.get('velocity', [0.0] * n) if motion == 'line' else [0.0] * n
    return TargetMotion(motion=motion,
                        start=_vector(target_data.get('start', [0.0] * n), n, 'target.start'),
                        velocity=_vector(velocity, n, 'target.velocity'))


def _model(value: Any, what: str, n: int) -> str:
    model = MODEL_ALIASES.get(str(value), str(value))
    problem = choice(RobotModel, model, what)
    if problem:
        raise ScenarioError(problem)
    if RobotModel(model).planar and n != 2:
        raise ScenarioError(f'{what}: {model} robots need dimension 2')
    return model


def _robots(data: Mapping[str, Any], target: TargetMotion, n: int,
            seed: int | None, arena: Arena | None = None) -> tuple[list[RobotSpec], dict[str, Any] | None]:
    """The robots, listed or drawn from random_start (then with its resolved seed)."""
    default_model = data.get('robot_model', RobotModel.HOLONOMIC.value)
    random_start = data.get('random_start')
    robots: list[RobotSpec] = []
    if random_start is not None:
        if data.get('robots'):
            raise ScenarioError('give either robots or random_start, not both')
        random_start = checks.mapping(random_start, 'random_start', checks.RANDOM_START_KEYS)
        count = checks.integer(random_start.get('count', 3), 'random_start.count', 1)
        start_seed = checks.integer(seed if seed is not None else random_start.get('seed', 0), 'random_start.seed', 0)
        positions = random_positions(
            count, target.position(0.0), _number(random_start.get('half_width', 6.0),
                                                 'random_start.half_width', positive=True),
            _number(random_start.get('min_separation', 1.6), 'random_start.min_separation'),
            seed=start_seed,
            keepout=_number(random_start.get('target_keepout', 0.5), 'random_start.target_keepout'), arena=arena)
        headings = np.random.default_rng(start_seed + 1).uniform(-math.pi, math.pi, count)
        model = _model(default_model, 'robot_model', n)
        robots = [RobotSpec(f'robot{i + 1}', tuple(float(x) for x in p), float(h), model)
                  for i, (p, h) in enumerate(zip(positions, headings, strict=True))]
        random_start = dict(random_start, seed=start_seed)
    else:
        for index, entry in enumerate(checks.entries(data.get('robots'), 'robots', checks.ROBOT_KEYS)):
            name = str(entry.get('name', f'robot{index + 1}'))
            robots.append(RobotSpec(
                name=name, position=_vector(entry.get('position'), n, f'robots[{index}].position'),
                heading=_number(entry.get('heading', 0.0), f'robots[{index}].heading'),
                model=_model(entry.get('model', default_model), f'robot {name}: model', n)))
    if len(robots) < 1:
        raise ScenarioError('a scenario needs at least one robot (the paper: N >= 3)')
    names = [robot.name for robot in robots]
    if len(set(names)) != len(names):
        raise ScenarioError(f'robot names must be unique, got {names}')
    return robots, random_start


def load_scenario_file(path: str | Path, seed: int | None = None) -> Scenario:
    """Read a scenario YAML file (see the module docstring for the schema)."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ScenarioError(f'cannot read scenario file {path}: {exc.strerror}') from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ScenarioError(f'{path} is not valid YAML: {exc}') from None
    return scenario_from_dict(data, seed=seed)


def builtin_names() -> list[str]:
    """Names of the built-in scenarios."""
    folder = resources.files('lttconvoy_ros') / 'scenarios'
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith('.yaml'))


def load_builtin(name: str, seed: int | None = None) -> Scenario:
    """A built-in scenario by name (:func:`builtin_names`)."""
    names = builtin_names()
    if name not in names:
        raise ScenarioError(f'unknown scenario {name!r}; built-in scenarios: {", ".join(names)}')
    resource = resources.files('lttconvoy_ros') / 'scenarios' / f'{name}.yaml'
    return scenario_from_dict(yaml.safe_load(resource.read_text()), seed=seed)


def with_overrides(scenario: Scenario, duration_s: float | None = None,
                   control_rate_hz: float | None = None, formulation: str | None = None) -> Scenario:
    """The scenario with a different duration (s), control rate (Hz) or formulation."""
    params = scenario.params
    if control_rate_hz is not None:
        params = params.replace(control_rate_hz=float(control_rate_hz))
    if formulation is not None:
        params = params.replace(formulation=formulation)
    changed = replace(scenario, params=params,
                      duration_s=scenario.duration_s if duration_s is None else float(duration_s))
    # Read back through the parser: a new duration meets every check a file does (walls, breakdown times).
    return replace(scenario_from_dict(scenario_to_dict(changed)), random_start=scenario.random_start)


def with_target(scenario: Scenario, target: TargetMotion, at_start: bool = True) -> Scenario:
    """The scenario with another target path (a waypoint or recorded path),
    moved so that it starts where the scenario's own target starts
    (``at_start``; else as given), meeting every check a file does."""
    if at_start:
        shift = np.asarray(scenario.target.position(0.0)) - target.position(0.0)
        target = moved(target, shift)
    changed = replace(scenario, target=target)
    return replace(scenario_from_dict(scenario_to_dict(changed)), random_start=scenario.random_start)


def moved(target: TargetMotion, shift: np.ndarray) -> TargetMotion:
    """The same path translated by ``shift`` (n,) m."""
    def add(point: Sequence[float]) -> tuple[float, ...]:
        return tuple(float(x) for x in np.asarray(point, dtype=float) + shift)
    return replace(target, start=add(target.start), center=add(target.center),
                   waypoints=tuple(add(p) for p in target.waypoints),
                   positions=tuple(add(p) for p in target.positions))


def describe(scenarios: Sequence[str]) -> str:
    return '\n'.join(f'{name:28s} {load_builtin(name).description}' for name in scenarios)


def scenario_to_dict(scenario: Scenario) -> dict[str, Any]:
    """The scenario as a mapping :func:`scenario_from_dict` reads back (random
    starts resolved to the robots they produced). Stored in recordings."""
    target = scenario.target
    if target.motion == 'circle':
        target_data: dict[str, Any] = {'motion': 'circle', 'center': list(target.center),
                                       'radius': target.radius, 'angular_rate': target.angular_rate,
                                       'start_angle': target.start_angle}
    elif target.motion == 'waypoints':
        target_data = {'motion': 'waypoints', 'waypoints': [list(p) for p in target.waypoints],
                       'speeds': list(target.speeds), 'dwell_s': list(target.dwell_s)}
    elif target.motion == 'recorded':
        target_data = {'motion': 'recorded', 'times_s': list(target.times_s),
                       'positions': [list(p) for p in target.positions]}
    else:
        target_data = {'motion': target.motion, 'start': list(target.start),
                       **({'velocity': list(target.velocity)} if target.motion == 'line' else {})}
    return {
        'name': scenario.name,
        'description': scenario.description,
        'duration_s': scenario.duration_s,
        'params': scenario.params.to_dict(),
        'robots': [{'name': r.name, 'position': list(r.position), 'heading': r.heading, 'model': r.model}
                   for r in scenario.robots],
        'target': target_data,
        'obstacles': [{'center': list(o.center), 'radius': o.radius} for o in scenario.obstacles],
        'breakdowns': [{'robot': b.robot, 'time_s': b.time_s} for b in scenario.breakdowns],
        **({'arena': {'vertices': [list(v) for v in scenario.arena.vertices], 'margin': scenario.arena.margin}}
           if scenario.arena is not None else {}),
        **({'network': scenario.network.to_dict()} if scenario.network is not None else {}),
        **({'target_noise_m': scenario.target_noise_m} if scenario.target_noise_m else {}),
    }
