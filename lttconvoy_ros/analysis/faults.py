"""What a fault did to a recorded run: safety, convoy error, recovery, commands.

Positions come from the simulated bases' ground truth (``/<robot>/ground_truth``,
``/target/ground_truth``), not from the odometry the nodes received: a frozen
or corrupted odometry must not hide a collision. ROS-free (reads the recording).
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from ..core.metrics import closest_approach, convoy_error_series, pairwise_distances, recovery_time, target_distances
from ..core.vehicles import VehicleLimits
from ..recording import schema
from ..recording.reader import read_recording
from ..recording.schema import DiagnosticKey, DiagnosticLevel, diagnostic_robot
from .replay import Run

__all__ = ['command_checks', 'diagnostic_summary', 'fault_metrics', 'recovery_time']


def command_checks(run: Run, limits: dict[str, VehicleLimits], input_limit: float) -> dict[str, int]:
    """Counts over every recorded cmd_vel: non-finite ones and those beyond
    the robot's limits (unicycles: |v|, |omega| and the turning radius;
    holonomic: each component within zeta)."""
    nan = out_of_limits = total = 0
    for name, series in run.commands.items():
        values = series.values
        total += len(values)
        finite = np.all(np.isfinite(values), axis=1)
        nan += int(np.count_nonzero(~finite))
        values = values[finite]
        if name in limits and values.shape[1] == 2:
            limit = limits[name]
            v, omega = np.abs(values[:, 0]), np.abs(values[:, 1])
            bad = (v > limit.max_speed * (1 + 1e-9)) | (omega > limit.max_yaw_rate * (1 + 1e-9))
            if limit.min_turning_radius > 0:
                bad |= omega > v / limit.min_turning_radius * (1 + 1e-9) + 1e-12
        else:
            bad = np.any(np.abs(values) > input_limit * (1 + 1e-9), axis=1)
        out_of_limits += int(np.count_nonzero(bad))
    return {'commands': total, 'nan_commands': nan, 'commands_out_of_limits': out_of_limits}


def fault_metrics(run: Run, onset_s: float, gone: Sequence[str] = (), tolerance_ratio: float = 0.05,
                  limits: dict[str, VehicleLimits] | None = None) -> dict[str, Any]:
    """The row of the faults table for one run.

    onset_s: when the fault starts (s from the run start); gone: robots that
    stop for good at the onset (a breakdown), excluded from the convoy error
    and the robot-target distance from then on.
    """
    params = run.scenario.params
    r = params.collision_radius
    # Distances between bodies (base_link) from the ground truth, the
    # controlled points' beside them; the convoy error on the controlled points.
    points, target, times = run.centres, run.target, run.times
    count = points.shape[1]
    closest, k, (i, j) = closest_approach(points)
    working = np.ones((len(times), count), dtype=bool)
    for name in gone:
        working[times >= onset_s, run.robots.index(name)] = False
    to_target = target_distances(points, target)
    error = np.linalg.norm(convoy_error_series(run.points, target, working), axis=1)
    recovered = recovery_time(times, error, onset_s, tolerance_ratio * r)
    return {
        'min_inter_robot_m': closest,
        'min_inter_robot_at_s': float(times[k]),
        'min_inter_robot_pair': [run.robots[i], run.robots[j]],
        'final_min_inter_robot_m': float(pairwise_distances(points[-1]).min()),
        'min_controlled_point_m': closest_approach(run.points)[0],
        'min_robot_target_m': float(np.min(np.where(working, to_target, math.inf))),
        'final_error_m': float(error[-1]),
        'error_before_onset_m': float(error[times < onset_s][-1]) if np.any(times < onset_s) else None,
        'recovery_s': recovered,
        **command_checks(run, limits or {}, params.input_limit),
        # Stops while the fleet starts up (before the target's first pose) are not the fault's.
        'watchdog_stops': [f"{s['robot']}: {s['reason']} {s['start_s']:.1f}-{s['end_s']:.1f} s"
                           for s in run.watchdog_stops if s['end_s'] >= max(onset_s, 1.0)],
        # A stop that lasts to the end of the recording: the node did not resume.
        'stopped_at_end': sorted({s['robot'] for s in run.watchdog_stops if s['end_s'] >= times[-1] - 1.0}),
        'fallbacks': len([f for f in run.fallbacks if f['time_s'] >= onset_s]),
        **diagnostic_summary(run),
    }


def diagnostic_summary(run: Run) -> dict[str, Any]:
    """From the convoy nodes' per-tick states: messages dropped per robot (the
    node's counter at its last report) and every distinct ERROR message."""
    dropped: dict[str, int] = {}
    errors: set[str] = set()
    recording = read_recording(run.path)
    states = schema.controller_state_topics(recording.topics, run.robots)
    for message in (m for topic in states for m in recording.topics[topic].messages):
        for status in message.status:
            robot = diagnostic_robot(status.name)
            if robot is None:
                continue
            values = {kv.key: kv.value for kv in status.values}
            count = values.get(DiagnosticKey.DROPPED_MESSAGES, '')
            if count.isdigit():
                dropped[robot] = max(dropped.get(robot, 0), int(count))
            if status.level == DiagnosticLevel.ERROR:
                errors.add(f'{robot}: {status.message}')
    return {'dropped_messages': {k: v for k, v in sorted(dropped.items()) if v}, 'errors': sorted(errors)}
