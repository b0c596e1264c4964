"""The target estimator against turning targets and measurement noise:
steady centroid error |e| and the estimate's error against the target's
centripetal acceleration a and the noise of its measured position, for the
IMM filter over Singer models (``target_estimator: imm``, its noise from the
target's class and the measurement's variance), the paper's observer, and the best of a set of fixed observer
gains at each point (standoff formulation, offline simulator).

    python -m benchmarks.estimator_sweep docs/estimator.md

rewrites the table between the markers of that file (prints it without a
file); two worker processes; about 10 minutes.
"""

from __future__ import annotations

import dataclasses
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from lttconvoy_ros.core.metrics import Tolerances
from lttconvoy_ros.core.scenarios import Scenario, TargetMotion, load_builtin, scenario_from_dict, with_overrides
from lttconvoy_ros.core.simulator import simulate

# The paper's observer and fixed gains around it (ConvoyParams changes): the
# best of them at each point is what a user tuning by hand could reach.
PAPER = ('paper', {'target_estimator': 'observer'})
FIXED_GAINS = (PAPER,
               ('chi 2, 1, 0.5', {'target_estimator': 'observer', 'chi3': 0.5}),
               ('chi 4, 2, 1', {'target_estimator': 'observer', 'chi1': 4.0, 'chi2': 2.0, 'chi3': 1.0}),
               ('chi 8, 4, 2', {'target_estimator': 'observer', 'chi1': 8.0, 'chi2': 4.0, 'chi3': 2.0}),
               ('chi 16, 8, 4', {'target_estimator': 'observer', 'chi1': 16.0, 'chi2': 8.0, 'chi3': 4.0}))
IMM = ('imm', {'target_estimator': 'imm'})
# (dimension, target speed m/s, accelerations m/s^2): a circle of radius
# speed^2 / a (a line at a = 0); 3D at the paper's zeta = 6 m/s, 2D at 0.2.
SWEEPS = ((3, 1.5, (0.0, 0.3, 0.6, 0.9, 1.2)), (2, 0.1, (0.0, 0.0125, 0.025, 0.0375, 0.05)))
NOISES_M = (0.0, 0.01, 0.02, 0.05)
BEGIN, END = '<!-- estimator sweep: begin -->', '<!-- estimator sweep: end -->'
DURATION_S = 60.0
STEADY_FRACTION = 0.25
# The IMM filter counts as close to the best fixed gains when its steady error
# is at most this many times theirs plus this much (m): a ratio of two
# errors of a millimetre or less measures nothing.
CLOSE_RATIO, CLOSE_SLACK_M = 1.5, 0.001


def base_scenario(dimension: int) -> Scenario:
    if dimension == 3:
        return with_overrides(load_builtin('paper_3d_circle_a'), formulation='standoff', duration_s=DURATION_S)
    return scenario_from_dict({
        'name': 'circle_2d', 'duration_s': DURATION_S, 'robot_model': 'holonomic',
        'params': {'dimension': 2, 'formulation': 'standoff', 'input_limit': 0.2},
        'robots': [{'name': f'robot{k + 1}', 'position': [3.0 * np.cos(angle), 3.0 * np.sin(angle)]}
                   for k, angle in enumerate(np.pi / 2 * np.arange(4) + 0.3)],
        'target': {'motion': 'static', 'start': [0.0, 0.0]}})


def target(dimension: int, speed: float, acceleration: float, start: np.ndarray) -> TargetMotion:
    """A line (a = 0) or a circle of radius speed^2 / a through ``start``."""
    if not acceleration:
        velocity = np.zeros(dimension)
        velocity[0] = speed
        return TargetMotion(motion='line', start=tuple(float(x) for x in start), velocity=tuple(velocity))
    radius = speed ** 2 / acceleration
    centre = np.array(start, dtype=float)
    centre[0] -= radius
    return TargetMotion(motion='circle', center=tuple(float(x) for x in centre), radius=radius,
                        angular_rate=speed / radius, start_angle=0.0)


def measure(job: tuple[int, float, float, float, str, dict[str, Any]]) -> tuple[tuple, str, float, float]:
    """One run: (point, label, steady |e| m, RMS of v_hat - v_d over the steady part m/s)."""
    dimension, speed, acceleration, noise, label, changes = job
    base = base_scenario(dimension)
    scenario = dataclasses.replace(base, target=target(dimension, speed, acceleration, base.target.position(0.0)),
                                   params=base.params.replace(**changes), target_noise_m=noise)
    result = simulate(scenario, progress=False)
    steady = int(len(result.times) * (1 - STEADY_FRACTION))
    error = np.linalg.norm(result.points.mean(axis=1) - result.target, axis=1)
    estimate = result.velocity_estimates[steady:, 0] - result.target_velocity[steady:]
    return ((dimension, speed, acceleration, noise), label, float(error[steady:].max()),
            float(np.sqrt(np.mean(np.sum(estimate ** 2, axis=1)))))


def sweep(workers: int = 2) -> list[dict[str, Any]]:
    jobs = [(dimension, speed, acceleration, noise, label, changes)
            for dimension, speed, accelerations in SWEEPS for acceleration in accelerations for noise in NOISES_M
            for label, changes in (IMM, *FIXED_GAINS)]
    points: dict[tuple, dict[str, tuple[float, float]]] = {}
    with ProcessPoolExecutor(workers) as pool:
        for point, label, error, estimate in tqdm(pool.map(measure, jobs), total=len(jobs), desc='estimator sweep',
                                                  unit='run', file=sys.stderr):
            points.setdefault(point, {})[label] = (error, estimate)
    rows = []
    for (dimension, speed, acceleration, noise), measured in points.items():
        best = min((label for label, _ in FIXED_GAINS), key=lambda label: measured[label][0])
        rows.append({'dimension': dimension, 'speed': speed, 'a': acceleration, 'noise': noise,
                     'imm': measured['imm'], 'paper': measured['paper'], 'best': best,
                     'best_measured': measured[best]})
    return rows


def verdicts(row: dict[str, Any]) -> tuple[bool, bool]:
    """(the IMM filter within CLOSE_RATIO of the best fixed gains, Objective 1
    met by it wherever the best fixed gains meet it)."""
    objective_1 = Tolerances().resolved(base_scenario(row['dimension']).params, DURATION_S).convoy_error_m
    imm, best = row['imm'][0], row['best_measured'][0]
    return imm <= CLOSE_RATIO * best + CLOSE_SLACK_M, imm <= objective_1 or best > objective_1


def markdown(rows: list[dict[str, Any]]) -> str:
    lines = ['| dim | speed (m/s) | a (m/s^2) | noise (cm) | imm: \\|e\\| (m) / v_hat error (m/s) | '
             'paper: \\|e\\| / v_hat error | best fixed gains | their \\|e\\| / v_hat error | imm close | '
             'Objective 1 where the best meet it |', '|---|---|---|---|---|---|---|---|---|---|']
    for row in rows:
        close, objective = verdicts(row)
        lines.append(f"| {row['dimension']}D | {row['speed']:.2f} | {row['a']:.4f} | {100 * row['noise']:.0f} | "
                     f"{row['imm'][0]:.4f} / {row['imm'][1]:.4f} | {row['paper'][0]:.4f} / "
                     f"{row['paper'][1]:.4f} | {row['best']} | {row['best_measured'][0]:.4f} / "
                     f"{row['best_measured'][1]:.4f} | {'yes' if close else '**no**'} | "
                     f"{'yes' if objective else '**no**'} |")
    close_all = sum(verdicts(row)[0] for row in rows)
    objective_all = sum(verdicts(row)[1] for row in rows)
    lines += ['', f'The IMM filter within {CLOSE_RATIO:g}x (+ {1000 * CLOSE_SLACK_M:g} mm) of the best fixed gains at '
              f'{close_all} of {len(rows)} points; Objective 1 met wherever the best fixed gains meet it at '
              f'{objective_all} of {len(rows)}.']
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    table = markdown(sweep())
    if not args:
        print(table)
        return 0
    path = Path(args[0])
    text = path.read_text()
    start, end = text.index(BEGIN) + len(BEGIN), text.index(END)
    path.write_text(text[:start] + '\n' + table + '\n' + text[end:])
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
