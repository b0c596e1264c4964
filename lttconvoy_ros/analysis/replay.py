"""Rebuild a run's time series from a recording and judge it.

Robots are discovered from ``/<robot>/odom`` (nav_msgs/Odometry) topics unless
named. Every series is ordered by header stamps (not arrival), duplicates
dropped; gaps longer than ``GAP_FACTOR`` times the median period are reported.
For the objectives all robots and the target are resampled onto one grid (the
control period) over the span they all cover, by linear interpolation.

The parameters (r, R, zeta, look-ahead, robot models) come, in order, from the
scenario stored in the recording's metadata (simulator and fleet runner store
it), from a scenario given by the caller, or from the paper's 2D defaults
(then 2D robots are taken as unicycles steered at their NID look-ahead point,
3D robots as holonomic); which one was used is recorded in ``Run.notes``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import yaml

from ..core.errors import ConvoyError, RecordingError
from ..core.fleet_view import WORLD_LIMIT_M
from ..core.geometry import yaw_of_quaternion
from ..core.metrics import Evaluation, Tolerances, evaluate, intervals_below, members_after, pairwise_distances
from ..core.nid import lookahead_point
from ..core.params import PAPER_2D, PAPER_3D
from ..core.scenarios import RobotSpec, Scenario, TargetMotion, scenario_from_dict
from ..core.vocabulary import RobotModel
from ..recording import schema as topics
from ..recording.reader import Recording, read_recording
from ..recording.schema import SCENARIO_KEY, DiagnosticKey, NodeState, diagnostic_robot, stamp_ns

GAP_FACTOR = 5.0

__all__ = ['RecordingError', 'Run', 'evaluate_run', 'load_run', 'safety_events']


@dataclass
class Series:
    """One stamped series: times (K,) s from the run start, values (K, m)."""

    times: np.ndarray
    values: np.ndarray


@dataclass
class Run:
    """A recording rebuilt: raw series per robot and a common resampled grid."""

    path: Path
    scenario: Scenario
    scenario_source: str
    robots: list[str]
    start_ns: int
    times: np.ndarray             # (T,) s, the common grid
    centres: np.ndarray           # (T, N, n) m
    yaw: np.ndarray               # (T, N) rad
    points: np.ndarray            # (T, N, n) controlled points, m
    target: np.ndarray            # (T, n) m
    desired: dict[str, Series] = field(default_factory=dict)    # u*, m/s
    estimates: dict[str, Series] = field(default_factory=dict)  # v_hat, m/s
    commands: dict[str, Series] = field(default_factory=dict)   # (v, omega) or (vx, vy, vz)
    slack: dict[str, Series] = field(default_factory=dict)
    fallbacks: list[dict[str, Any]] = field(default_factory=list)
    watchdog_stops: list[dict[str, Any]] = field(default_factory=list)
    gaps: list[dict[str, Any]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    truncated: bool = False

    @property
    def dimension(self) -> int:
        return self.scenario.params.dimension

    def desired_on_grid(self) -> np.ndarray | None:
        """u* per robot on the grid (zero-order hold), or None if not recorded."""
        if not self.desired or any(name not in self.desired for name in self.robots):
            return None
        out = np.zeros((len(self.times), len(self.robots), self.dimension))
        for i, name in enumerate(self.robots):
            series = self.desired[name]
            index = np.clip(np.searchsorted(series.times, self.times, side='right') - 1, 0, len(series.times) - 1)
            out[:, i] = series.values[index, :self.dimension]
        return out

    def max_input_inf_norm(self) -> float | None:
        if not self.desired:
            return None
        return max(float(np.max(np.abs(s.values[:, :self.dimension]))) for s in self.desired.values())


def _stamp_ns(msg: Any) -> int:
    return stamp_ns(msg.header.stamp)


def _ordered(stamps: list[int], rows: list[Sequence[float]]) -> tuple[np.ndarray, np.ndarray]:
    """Sort by stamp, drop duplicate stamps (first kept)."""
    stamps_arr = np.asarray(stamps, dtype=np.int64)
    order = np.argsort(stamps_arr, kind='stable')
    stamps_arr = stamps_arr[order]
    values = np.asarray(rows, dtype=float)[order]
    keep = np.concatenate([[True], np.diff(stamps_arr) > 0]) if len(stamps_arr) else np.zeros(0, bool)
    return stamps_arr[keep], values[keep]


def _scenario(recording: Recording, given: Scenario | None, robots: list[str],
              dimension: int) -> tuple[Scenario, str]:
    stored = recording.custom_data.get(SCENARIO_KEY)
    if stored:
        try:
            return scenario_from_dict(yaml.safe_load(stored), feasible=False), 'stored in the recording'
        except (ConvoyError, yaml.YAMLError) as exc:
            recording.notes.append(f'the stored scenario could not be read ({exc}); using defaults')
    if given is not None:
        return given, f'given ({given.name})'
    model = RobotModel.UNICYCLE.value if dimension == 2 else RobotModel.HOLONOMIC.value
    params = PAPER_2D if dimension == 2 else PAPER_3D
    return (Scenario(name=recording.path.name, params=params,
                     robots=tuple(RobotSpec(name, (0.0,) * dimension, 0.0, model) for name in robots),
                     target=TargetMotion(start=(0.0,) * dimension), duration_s=1.0),
            f'defaults (paper {dimension}D parameters, {model} robots): pass a scenario for others')


def discover_robots(recording: Recording, odom_pattern: str) -> list[str]:
    prefix, _, suffix = odom_pattern.partition('{robot}')
    names = []
    for entry in recording.of_type(topics.ODOMETRY):
        topic = entry.topic
        if topic.startswith(prefix) and topic.endswith(suffix) and len(topic) > len(prefix) + len(suffix):
            name = topic[len(prefix):len(topic) - len(suffix)]
            if '/' not in name:
                names.append(name)
    return sorted(names)


def _on_grid(recording: Recording, scenario: Scenario, names: list[str],
             raw_odom: dict[str, tuple[np.ndarray, np.ndarray]], target_stamps: np.ndarray,
             target_values: np.ndarray) -> tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Resample robots and target on the control-period grid over the span all
    of them cover: (start ns, times s, centres, yaw, target, controlled points)."""
    n = scenario.params.dimension
    start = max([s[0] for s, _ in raw_odom.values()] + [int(target_stamps[0])])
    end = min([s[-1] for s, _ in raw_odom.values()] + [int(target_stamps[-1])])
    if end <= start:
        raise RecordingError(f'{recording.path}: the robots and the target never overlap in time')
    period_ns = int(round(scenario.params.control_period_s * 1e9))
    grid = np.arange(start, end + 1, period_ns)

    def interp(stamps: np.ndarray, values: np.ndarray) -> np.ndarray:
        return np.stack([np.interp(grid, stamps, values[:, c]) for c in range(values.shape[1])], axis=1)

    centres = np.stack([interp(*raw_odom[name])[:, :n] for name in names], axis=1)
    yaw = np.stack([np.interp(grid, raw_odom[name][0], np.unwrap(raw_odom[name][1][:, 3])) for name in names], axis=1)
    target = interp(target_stamps, target_values)[:, :n]
    models = {robot.name: RobotModel(robot.model) for robot in scenario.robots}
    points = centres.copy()
    for i, name in enumerate(names):
        if models.get(name, RobotModel.HOLONOMIC).planar:
            points[:, i] = lookahead_point(centres[:, i], yaw[:, i], scenario.params.lookahead)
    return int(start), (grid - start) * 1e-9, centres, yaw, target, points


def load_run(path: str | Path, scenario: Scenario | None = None, robots: Sequence[str] | None = None,
             odom_pattern: str = '/{robot}/odom', target_topic: str = topics.TARGET_POSE_TOPIC,
             dimension: int | None = None, run: int | None = None) -> Run:
    """Read a recording and rebuild its time series (``run``: of a directory
    holding several runs' recordings, which one, 1 the first; default the latest)."""
    recording = read_recording(path, run)
    names = list(robots) if robots else discover_robots(recording, odom_pattern)
    if not names:
        raise RecordingError(f'{recording.path}: no nav_msgs/Odometry on topics like {odom_pattern} '
                             f'(topics: {", ".join(sorted(recording.topics)) or "none"}); '
                             'name the robots or the pattern')
    odom_topics = {name: odom_pattern.format(robot=name) for name in names}
    missing = [t for t in odom_topics.values() if t not in recording.topics]
    if missing:
        raise RecordingError(f'{recording.path}: no odometry on {missing}')
    target_entry = recording.topics.get(target_topic)
    if target_entry is None or not target_entry.messages:
        raise RecordingError(f'{recording.path}: no target on {target_topic} '
                             f'(topics: {", ".join(sorted(recording.topics))})')

    raw_odom = {name: _odometry_rows(recording.topics[topic]) for name, topic in odom_topics.items()}
    if dimension is None:
        dimension = 3 if any(np.any(np.abs(v[:, 2]) > 1e-9) for _, v in raw_odom.values()) else 2
    scenario, source = _scenario(recording, scenario, names, dimension)
    if target_entry.msgtype == topics.ODOMETRY:
        target_rows = [(m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z)
                       for m in target_entry.messages]
    else:
        target_rows = [(m.pose.position.x, m.pose.position.y, m.pose.position.z) for m in target_entry.messages]
    target_stamps, target_values = _ordered([_stamp_ns(m) for m in target_entry.messages], target_rows)

    notes = list(recording.notes) + [f'parameters: {source}']
    raw_odom = {name: _plausible(name, stamps, values, notes) for name, (stamps, values) in raw_odom.items()}
    target_stamps, target_values = _plausible('target', target_stamps, target_values, notes)
    if any(len(s) < 2 for s, _ in raw_odom.values()) or len(target_stamps) < 2:
        raise RecordingError(f'{recording.path}: fewer than two usable odometry or target messages')

    start, times, centres, yaw, target, points = _on_grid(recording, scenario, names, raw_odom,
                                                          target_stamps, target_values)
    run = Run(path=recording.path, scenario=scenario, scenario_source=source, robots=names, start_ns=start,
              times=times, centres=centres, yaw=yaw, points=points, target=target, notes=notes,
              truncated=recording.truncated)
    for name, (stamps, _) in list(raw_odom.items()) + [('target', (target_stamps, None))]:
        _find_gaps(run, name, stamps)
    _series(run, recording, names, start)
    return run


def _plausible(name: str, stamps: np.ndarray, values: np.ndarray, notes: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """Leave out positions that are NaN/inf or absurdly far (a node drops them too)."""
    ok = np.all(np.isfinite(values), axis=1) & (np.max(np.abs(values[:, :3]), axis=1) <= WORLD_LIMIT_M)
    if not ok.all():
        notes.append(f'{name}: {int((~ok).sum())} messages with NaN/inf or implausible positions ignored')
    return stamps[ok], values[ok]


def _odometry_rows(entry: Any) -> tuple[np.ndarray, np.ndarray]:
    """Stamps (ns) and rows (x, y, z, yaw) of one odometry topic, by stamp."""
    rows = [(m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z,
             yaw_of_quaternion(m.pose.pose.orientation)) for m in entry.messages]
    return _ordered([_stamp_ns(m) for m in entry.messages], rows)


def _find_gaps(run: Run, name: str, stamps: np.ndarray) -> None:
    steps = np.diff(stamps) * 1e-9
    if not len(steps):
        return
    limit = GAP_FACTOR * float(np.median(steps))
    for k in np.flatnonzero(steps > limit):
        run.gaps.append({'source': name, 'start_s': float((stamps[k] - run.start_ns) * 1e-9),
                         'duration_s': float(steps[k])})


def _series(run: Run, recording: Recording, names: list[str], start: int) -> None:
    """u*, v_hat and commands per robot, and what the diagnostics say."""
    def build(topic: str, row: Any) -> Series | None:
        entry = recording.topics.get(topic)
        if entry is None or not entry.messages:
            return None
        if entry.msgtype in (topics.TWIST,):  # no header: use the receive (log) time
            stamps = entry.log_times_ns
        else:
            stamps = [_stamp_ns(m) for m in entry.messages]
        s, v = _ordered(stamps, [row(m) for m in entry.messages])
        return Series((s - start) * 1e-9, v)

    def vector(m: Any) -> tuple[float, float, float]:
        return (m.vector.x, m.vector.y, m.vector.z)

    models = {robot.name: RobotModel(robot.model) for robot in run.scenario.robots}
    for name in names:
        for target, topic in ((run.desired, topics.desired_velocity_topic(name)),
                              (run.estimates, topics.velocity_estimate_topic(name))):
            series = build(topic, vector)
            if series is not None:
                target[name] = series
        command = recording.topics.get(topics.cmd_vel_topic(name))
        if command is not None:
            planar = run.dimension == 2 and models.get(name, RobotModel.HOLONOMIC).planar
            series = build(topics.cmd_vel_topic(name), _command_row(command.msgtype == topics.TWIST_STAMPED, planar))
            if series is not None:
                run.commands[name] = series
    _diagnostics(run, recording, start)


def _command_row(stamped: bool, planar: bool) -> Any:
    """The (v, omega) or (vx, vy, vz) of a Twist or TwistStamped."""
    def twist(m: Any) -> Any:
        return m.twist if stamped else m

    if planar:
        return lambda m: (twist(m).linear.x, twist(m).angular.z)
    return lambda m: (twist(m).linear.x, twist(m).linear.y, twist(m).linear.z)


def _diagnostics(run: Run, recording: Recording, start: int) -> None:
    """Fallbacks, watchdog stops (by the node's reported state) and the slack."""
    slack: dict[str, list[tuple[int, float]]] = {}
    stops: dict[tuple[str, str], list[float]] = {}
    unreadable = 0
    states = topics.controller_state_topics(recording.topics, run.robots)
    for message in (m for topic in states for m in recording.topics[topic].messages):
        stamp = _stamp_ns(message)
        for status in message.status:
            robot = diagnostic_robot(status.name)
            if robot is None:
                continue
            values = {kv.key: kv.value for kv in status.values}
            t = (stamp - start) * 1e-9
            if values.get(DiagnosticKey.FALLBACK) == 'true':
                run.fallbacks.append({'time_s': t, 'robot': robot, 'reason': status.message})
            state = values.get(DiagnosticKey.STATE)
            if state in _STOPPED_STATES:
                stops.setdefault((robot, status.message), []).append(t)
            if DiagnosticKey.SLACK in values:
                try:
                    slack.setdefault(robot, []).append((stamp, float(values[DiagnosticKey.SLACK])))
                except ValueError:
                    unreadable += 1
    if unreadable:
        run.notes.append(f'{unreadable} diagnostics with an unreadable slack value ignored')
    run.watchdog_stops = _stop_intervals(stops, run.scenario.params.control_period_s)
    for robot, rows in slack.items():
        s, v = _ordered([r[0] for r in rows], [[r[1]] for r in rows])
        run.slack[robot] = Series((s - start) * 1e-9, v)


# Simulated breakdowns are not watchdog stops.
_STOPPED_STATES = {state.value for state in NodeState if state.stopped and state is not NodeState.BROKEN}


def _stop_intervals(stops: dict[tuple[str, str], list[float]], period_s: float) -> list[dict[str, Any]]:
    """Watchdog stops as intervals: one per run of consecutive stopped ticks."""
    intervals = []
    for (robot, reason), times in stops.items():
        times = sorted(times)
        begin = times[0]
        for previous, current in zip(times, times[1:] + [math.inf], strict=True):
            if current - previous > 3 * period_s:
                intervals.append({'robot': robot, 'reason': reason, 'start_s': begin, 'end_s': previous})
                begin = current
    return sorted(intervals, key=lambda stop: stop['start_s'])


def evaluate_run(run: Run, tolerances: Tolerances | None = None) -> Evaluation:
    """The paper's objectives with the core's metrics (survivors count for 1-2)."""
    members = members_after(run.robots, [b.robot for b in run.scenario.breakdowns])
    evaluation = evaluate(run.times, run.points, run.target, run.scenario.params,
                          inputs=run.desired_on_grid(), members=members, tolerances=tolerances, bodies=run.centres,
                          arena=run.scenario.arena, obstacles=run.scenario.obstacles)
    maximum = run.max_input_inf_norm()
    if maximum is not None and 'input_bound' in evaluation.objectives:
        # Judge every recorded u*, not only the resampled ones.
        objective = evaluation.objectives['input_bound']
        objective.value = maximum
        objective.passed = maximum <= run.scenario.params.input_limit + evaluation.tolerances.input_tolerance_mps
        evaluation.max_input_inf_norm = maximum
    return evaluation


def safety_events(run: Run, tolerance_m: float) -> list[dict[str, Any]]:
    """Every interval in which two robots' bodies are closer than r - tolerance
    ('too close'), or a body is more than the tolerance beyond the arena's
    margin ('left the arena'; min_distance_m is then its clearance, negative)."""
    threshold = run.scenario.params.collision_radius - tolerance_m
    events = []
    count = len(run.robots)
    distances = pairwise_distances(run.centres)  # (T, N, N)
    for i in range(count):
        for j in range(i + 1, count):
            for start_s, end_s, closest in intervals_below(run.times, distances[:, i, j], threshold):
                events.append({'what': 'too close', 'robots': [run.robots[i], run.robots[j]], 'start_s': start_s,
                               'end_s': end_s, 'min_distance_m': closest})
    arena = run.scenario.arena
    if arena is not None:
        clearance = arena.clearance(run.centres)  # (T, N)
        for i in range(count):
            for start_s, end_s, deepest in intervals_below(run.times, clearance[:, i], -tolerance_m):
                events.append({'what': 'left the arena', 'robots': [run.robots[i]], 'start_s': start_s,
                               'end_s': end_s, 'min_distance_m': deepest})
    return sorted(events, key=lambda e: e['start_s'])
