"""Both formulations on every built-in scenario, offline: the table of docs/formulation.md.

    python -m benchmarks.scenarios_table docs/formulation.md

rewrites the table in that file (the lines from its header row to the first
line that is not a table row); without a path the table goes to stdout.

Distances are between the robots' bodies (base_link); the controlled points'
closest approach is beside them.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from lttconvoy_ros.core.scenarios import builtin_names, load_builtin, with_overrides
from lttconvoy_ros.core.simulator import simulate
from lttconvoy_ros.core.vocabulary import Formulation


def rows() -> list[dict[str, Any]]:
    """One row per built-in scenario: both formulations' metrics (seed 0 for random starts)."""
    out = []
    for name in builtin_names():
        row: dict[str, Any] = {'scenario': name}
        for formulation in Formulation:
            evaluation = simulate(with_overrides(load_builtin(name, seed=0), formulation=formulation.value)).evaluate()
            row[formulation.value] = evaluation
        out.append(row)
        print(f'{name} done', file=sys.stderr)
    return out


def markdown(table: list[dict[str, Any]]) -> str:
    def verdicts(evaluation: Any) -> str:
        keys = ('objective_1_convex_hull_convoying', 'objective_2_flexible_ordering',
                'objective_3_collision_overlap_avoidance')
        verdict = ' / '.join('pass' if evaluation.objectives[k].passed else 'FAIL' for k in keys)
        if 'arena' in evaluation.objectives:
            verdict += ', walls ' + ('pass' if evaluation.objectives['arena'].passed else 'FAIL')
        return verdict

    lines = ['| scenario | faithful \\|e\\| (m) | faithful min bodies (m) | faithful 1 / 2 / 3 | standoff \\|e\\| (m) '
             '| standoff hull margin (m) | standoff min bodies / points (m) | standoff 1 / 2 / 3 |',
             '|---|---|---|---|---|---|---|---|']
    for row in table:
        f, s = row['faithful'], row['standoff']
        lines.append(f"| {row['scenario']} | {f.final_error_norm:.3f} | {f.min_inter_robot_distance:.3f} "
                     f"| {verdicts(f)} | {s.final_error_norm:.4f} | {s.final_hull_margin:.3f} "
                     f"| {s.min_inter_robot_distance:.3f} / {s.min_controlled_point_distance:.3f} | {verdicts(s)} |")
    return '\n'.join(lines)


def rewrite(path: Path, table: str) -> None:
    """Replace the table whose header row starts with '| scenario |' in ``path``."""
    lines = path.read_text().splitlines()
    start = next(k for k, line in enumerate(lines) if line.startswith('| scenario |'))
    end = start
    while end < len(lines) and lines[end].startswith('|'):
        end += 1
    path.write_text('\n'.join(lines[:start] + table.splitlines() + lines[end:]) + '\n')


if __name__ == '__main__':
    text = markdown(rows())
    if len(sys.argv) > 1:
        rewrite(Path(sys.argv[1]), text)
    else:
        print(text)
