"""The target estimator against turning targets: steady centroid error |e|
against the target's centripetal acceleration a = v^2 / R, for the paper's
estimator and the acceleration-tracking settings, in 2D and 3D (standoff
formulation, offline simulator).

    python -m benchmarks.estimator_sweep docs/estimator.md

rewrites the table between the markers of that file (prints it without a file).
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path
from typing import Any

import numpy as np

from lttconvoy_ros.core.scenarios import Scenario, load_builtin, scenario_from_dict, with_overrides
from lttconvoy_ros.core.simulator import simulate

# Estimator settings compared: (label, ConvoyParams changes).
SETTINGS = (('paper (chi 2, 1, 0)', {}),
            ('paper gains + chi3 0.5', {'chi3': 0.5}),
            ('fast (chi 8, 4, 0)', {'chi1': 8.0, 'chi2': 4.0}),
            ('fast + chi3 (chi 8, 4, 2)', {'chi1': 8.0, 'chi2': 4.0, 'chi3': 2.0}))
# (dimension, circle radius m, angular rates rad/s): 3D is the paper's circle
# (zeta = 6 m/s); 2D stays below its zeta = 0.2 m/s.
SWEEPS = ((3, 2.0, (0.1, 0.2, 0.3, 0.4, 0.5, 0.75)), (2, 1.0, (0.05, 0.1, 0.15, 0.18)))
BEGIN, END = '<!-- estimator sweep: begin -->', '<!-- estimator sweep: end -->'
DURATION_S = 60.0
STEADY_FRACTION = 0.25


def base_scenario(dimension: int) -> Scenario:
    if dimension == 3:
        return with_overrides(load_builtin('paper_3d_circle_a'), formulation='standoff', duration_s=DURATION_S)
    return scenario_from_dict({
        'name': 'circle_2d', 'duration_s': DURATION_S,
        'params': {'dimension': 2, 'formulation': 'standoff', 'input_limit': 0.2},
        'robots': [{'name': f'robot{k + 1}', 'position': [3.0 * np.cos(angle), 3.0 * np.sin(angle)]}
                   for k, angle in enumerate(np.pi / 2 * np.arange(4) + 0.3)],
        'target': {'motion': 'circle', 'center': [0.0, 0.0], 'radius': 1.0, 'angular_rate': 0.1,
                   'start_angle': 0.0}})


def steady_error(scenario: Scenario) -> float:
    """The largest centroid error |e| (m) over the last quarter of the run."""
    result = simulate(scenario)
    error = np.linalg.norm(result.points.mean(axis=1) - result.target, axis=1)
    return float(error[int(len(error) * (1 - STEADY_FRACTION)):].max())


def sweep() -> list[dict[str, Any]]:
    rows = []
    for dimension, radius, rates in SWEEPS:
        base = base_scenario(dimension)
        for rate in rates:
            target = dataclasses.replace(base.target, radius=radius, angular_rate=rate)
            row: dict[str, Any] = {'dimension': dimension, 'speed': radius * rate, 'a': radius * rate ** 2}
            for label, changes in SETTINGS:
                scenario = dataclasses.replace(base, target=target, params=base.params.replace(**changes))
                row[label] = steady_error(scenario)
            rows.append(row)
            print(f'{dimension}D a = {row["a"]:.3f} m/s^2 done', file=sys.stderr)
    return rows


def markdown(rows: list[dict[str, Any]]) -> str:
    labels = [label for label, _ in SETTINGS]
    header = ' | '.join(f'{label}: steady \\|e\\| (m)' for label in labels)
    lines = [f'| dim | target speed (m/s) | a (m/s^2) | {header} |', '|---|---|---|' + '---|' * len(labels)]
    for row in rows:
        lines.append(f"| {row['dimension']}D | {row['speed']:.2f} | {row['a']:.4f} | "
                     + ' | '.join(f'{row[label]:.4f}' for label in labels) + ' |')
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
