"""Replay a recording (rosbag2 MCAP) into time series and judge it.

Reads with :mod:`rosbags` only (no rclpy). Robots are discovered from
``/<robot>/odom`` topics; messages are ordered by their header stamps; all
series are resampled onto one time grid (the control period) over the span
every robot and the target cover, by linear interpolation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.rosbag2 import Reader

from ..core.errors import ConvoyError
from ..core.metrics import Evaluation, evaluate
from ..core.nid import lookahead_point
from ..core.scenarios import Scenario
from ..recording import topics
from ..recording.bag import TYPESTORE


class RecordingError(ConvoyError):
    """A recording cannot be read or lacks what the analysis needs."""


@dataclass
class Run:
    """Resampled time series of a recording (T steps, N robots, n dims)."""

    robots: list[str]
    times: np.ndarray           # (T,) s from the first common stamp
    centres: np.ndarray         # (T, N, n) m
    yaw: np.ndarray             # (T, N) rad
    target: np.ndarray          # (T, n) m
    desired_velocity: np.ndarray | None  # (T, N, n) m/s (zero-order hold), when recorded
    max_input_inf_norm: float | None     # over every recorded u*, m/s
    fallbacks: int = 0
    notes: list[str] = field(default_factory=list)


def _stamp(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def _yaw(q: Any) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def read_run(path: Path, dimension: int, period_s: float) -> Run:
    """Read and resample a recording."""
    path = Path(path)
    if not path.exists():
        raise RecordingError(f'{path}: no such recording')
    odom: dict[str, list[tuple[int, float, float, float, float]]] = {}
    target: list[tuple[int, float, float, float]] = []
    desired: dict[str, list[tuple[int, float, float, float]]] = {}
    fallbacks = 0
    try:
        with Reader(path) as reader:
            wanted = []
            for c in reader.connections:
                if c.msgtype == topics.ODOMETRY and c.topic.endswith('/odom'):
                    wanted.append(c)
                elif c.topic == topics.TARGET_POSE_TOPIC or c.topic.endswith('/convoy/desired_velocity') \
                        or c.topic == topics.DIAGNOSTICS_TOPIC:
                    wanted.append(c)
            for connection, _, raw in reader.messages(connections=wanted):
                msg = TYPESTORE.deserialize_cdr(raw, connection.msgtype)
                if connection.msgtype == topics.ODOMETRY:
                    robot = connection.topic.strip('/').split('/')[0]
                    p = msg.pose.pose.position
                    odom.setdefault(robot, []).append((_stamp(msg), p.x, p.y, p.z, _yaw(msg.pose.pose.orientation)))
                elif connection.topic == topics.TARGET_POSE_TOPIC:
                    p = msg.pose.position
                    target.append((_stamp(msg), p.x, p.y, p.z))
                elif connection.msgtype == topics.DIAGNOSTIC_ARRAY:
                    for status in msg.status:
                        fallbacks += any(kv.key == 'fallback' and kv.value == 'true' for kv in status.values)
                else:
                    robot = connection.topic.strip('/').split('/')[0]
                    v = msg.vector
                    desired.setdefault(robot, []).append((_stamp(msg), v.x, v.y, v.z))
    except ConvoyError:
        raise
    except Exception as exc:  # rosbags raises several types for broken files
        raise RecordingError(f'{path}: cannot read the recording ({type(exc).__name__}: {exc})') from None
    if not odom:
        raise RecordingError(f'{path}: no nav_msgs/Odometry on /<robot>/odom topics')
    if not target:
        raise RecordingError(f'{path}: no target pose on {topics.TARGET_POSE_TOPIC}')
    robots = sorted(odom)
    series = {name: np.array(sorted(rows)) for name, rows in odom.items()}
    target_rows = np.array(sorted(target))
    start = max([s[0, 0] for s in series.values()] + [target_rows[0, 0]])
    end = min([s[-1, 0] for s in series.values()] + [target_rows[-1, 0]])
    if end <= start:
        raise RecordingError(f'{path}: the robots and the target never overlap in time')
    grid_ns = np.arange(start, end + 1, int(period_s * 1e9))
    times = (grid_ns - start) * 1e-9

    def resample(rows: np.ndarray, columns: slice) -> np.ndarray:
        return np.stack([np.interp(grid_ns, rows[:, 0], rows[:, c]) for c in range(*columns.indices(rows.shape[1]))], axis=1)

    centres = np.stack([resample(series[name], slice(1, 1 + dimension)) for name in robots], axis=1)
    yaw = np.stack([np.interp(grid_ns, series[name][:, 0], np.unwrap(series[name][:, 4])) for name in robots], axis=1)
    target_xyz = resample(target_rows, slice(1, 1 + dimension))
    u = None
    max_u = None
    notes = []
    if desired and all(name in desired for name in robots):
        u = np.zeros((len(grid_ns), len(robots), dimension))
        for i, name in enumerate(robots):
            rows = np.array(sorted(desired[name]))
            index = np.clip(np.searchsorted(rows[:, 0], grid_ns, side='right') - 1, 0, len(rows) - 1)
            u[:, i] = rows[index, 1:1 + dimension]
        max_u = max(float(np.max(np.abs(np.array(desired[name])[:, 1:1 + dimension]))) for name in robots)
    for name in robots:
        gaps = np.diff(series[name][:, 0]) * 1e-9
        if len(gaps) and gaps.max() > 5 * max(period_s, float(np.median(gaps))):
            notes.append(f'{name}: odometry gap of {gaps.max():.2f} s')
    return Run(robots, times, centres, yaw, target_xyz, u, max_u, fallbacks, notes)


def controlled_points(run: Run, scenario: Scenario) -> np.ndarray:
    """NID look-ahead points for unicycles, centres for holonomic robots."""
    models = {robot.name: robot.model for robot in scenario.robots}
    points = run.centres.copy()
    for i, name in enumerate(run.robots):
        if models.get(name, 'single_integrator') != 'single_integrator':
            for k in range(len(run.times)):
                points[k, i] = lookahead_point(run.centres[k, i], run.yaw[k, i], scenario.params.lookahead)
    return points


def evaluate_run(run: Run, scenario: Scenario) -> Evaluation:
    broken = {b.robot for b in scenario.breakdowns}
    members = [i for i, name in enumerate(run.robots) if name not in broken]
    return evaluate(run.times, controlled_points(run, scenario), run.target, scenario.params,
                    inputs=run.desired_velocity, members=members)


def plot_run(run: Run, scenario: Scenario, path: Path) -> Path:
    """Trajectories, convoy error and distances in one PNG."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    points = controlled_points(run, scenario)
    r = scenario.params.collision_radius
    fig, axes = plt.subplots(1, 3, figsize=(16, 5))
    ax = axes[0]
    ax.plot(run.target[:, 0], run.target[:, 1], 'k--', label='target path')
    ax.plot(*run.target[-1, :2], 'k*', markersize=14)
    for i, name in enumerate(run.robots):
        line, = ax.plot(points[:, i, 0], points[:, i, 1], label=name)
        ax.plot(*points[0, i, :2], 'o', color=line.get_color(), mfc='none', markersize=9)
        ax.plot(*points[-1, i, :2], 's', color=line.get_color(), markersize=9)
        ax.add_patch(plt.Circle(points[-1, i, :2], r / 2, color=line.get_color(), alpha=0.15))
    ax.set_aspect('equal')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.set_title('trajectories (o start, s end, shaded: r/2 around each robot)')
    ax.legend(fontsize=8)
    error = points.mean(axis=1) - run.target
    for axis in range(error.shape[1]):
        axes[1].plot(run.times, error[:, axis], label=f'e_{"xyz"[axis]}')
    axes[1].axhline(0, color='grey', lw=0.5)
    axes[1].set_xlabel('time [s]')
    axes[1].set_ylabel('convoy error [m]')
    axes[1].set_title('e(t) = centroid - target')
    axes[1].legend()
    for i, name in enumerate(run.robots):
        for j in range(i + 1, len(run.robots)):
            axes[2].plot(run.times, np.linalg.norm(points[:, i] - points[:, j], axis=1), label=f'{name}-{run.robots[j]}')
    axes[2].axhline(r, color='r', ls='--', label=f'r = {r} m')
    axes[2].set_xlabel('time [s]')
    axes[2].set_ylabel('inter-robot distance [m]')
    axes[2].set_title('inter-robot distances')
    axes[2].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def report_run(recording: Path, scenario: Scenario) -> dict[str, Any]:
    """Evaluate a fleet recording; writes ``<recording>_report.json`` and ``_plot.png``."""
    from ..cli.sim import format_summary

    run = read_run(recording, scenario.params.dimension, scenario.params.control_period_s)
    evaluation = evaluate_run(run, scenario)
    metrics = evaluation.to_dict(run.robots)
    plot = plot_run(run, scenario, recording.parent / f'{recording.name}_plot.png')
    summary = {'scenario': scenario.name, 'robots': run.robots, 'dimension': scenario.params.dimension,
               'duration_s': float(run.times[-1]), 'control_rate_hz': scenario.params.control_rate_hz,
               'broken': [b.robot for b in scenario.breakdowns], 'metrics': metrics,
               'notes': run.notes, 'fallbacks': run.fallbacks}
    report = recording.parent / f'{recording.name}_report.json'
    import json
    report.write_text(json.dumps(summary, indent=2))
    text = format_summary(dict(summary, qp=None))
    return {'metrics': metrics, 'plot': str(plot), 'report': str(report), 'summary_text': text}
