"""The batch's table: one row per (case, formulation) of the runs' records."""

from __future__ import annotations

from typing import Any, Iterable

import numpy as np

from .batch import all_cases
from .depot import depot_cases
from .generalization import general_cases
from .paper_fleet import paper_fleet_cases
from .target_paths import target_path_cases


def summarize(records: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (case, formulation): success rate and worst figures."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for record in records:
        groups.setdefault((record['case'], record['formulation']), []).append(record)
    rows = []
    for (case, formulation), runs in groups.items():
        times = [r['convergence_time_s'] for r in runs if r['convergence_time_s'] is not None]
        failures = _failed_checks(runs)
        rows.append({
            'case': case, 'formulation': formulation, 'runs': len(runs),
            'success_rate': sum(r['success'] for r in runs) / len(runs),
            'convergence_median_s': float(np.median(times)) if times else None,
            'convergence_p95_s': float(np.percentile(times, 95)) if times else None,
            'worst_final_error_m': max(r['final_error_m'] for r in runs),
            'worst_hull_margin_m': min(r['hull_margin_m'] for r in runs),
            'worst_min_inter_robot_m': min(r['min_inter_robot_m'] for r in runs),
            'worst_min_target_m': min(r['min_target_distance_m'] for r in runs),
            'fallbacks': sum(r['fallbacks'] for r in runs),
            'failed_checks': failures,
        })
    order = {case.name: k for k, case in enumerate(_ordered_cases())}
    return sorted(rows, key=lambda row: (order.get(row['case'], 1 << 30), row['formulation']))


def _failed_checks(runs: list[dict[str, Any]]) -> dict[str, int]:
    """How many of ``runs`` failed each check (the checks some run failed, in the checks' order)."""
    failures: dict[str, int] = {}
    for run in runs:
        for check, ok in run['checks'].items():
            failures[check] = failures.get(check, 0) + (not ok)
    return {check: count for check, count in failures.items() if count}


def _ordered_cases() -> list[Any]:
    return [*all_cases(blocked=True), *general_cases(), *depot_cases(), *paper_fleet_cases(), *target_path_cases()]


def group_table(records: Iterable[dict[str, Any]]) -> str:
    """The runs summed by the cases' groups (e.g. every 2D circle with
    obstacles, whatever the fleet), one row per (group, formulation)."""
    group_of = {case.name: case.group for case in _ordered_cases()}
    order = {group: k for k, group in enumerate(dict.fromkeys(group_of.values()))}
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for record in records:
        groups.setdefault((group_of.get(record['case'], record['case']), record['formulation']), []).append(record)
    lines = ['| group | formulation | runs | success | failed checks |', '|---|---|---|---|---|']
    for (group, formulation), runs in sorted(groups.items(), key=lambda item: (order.get(item[0][0], 1 << 30),
                                                                               item[0][1])):
        failures = _failed_checks(runs)
        failed = ', '.join(f'{k} {v}' for k, v in sorted(failures.items(), key=lambda kv: -kv[1])) or '-'
        rate = 100 * sum(r['success'] for r in runs) / len(runs)
        lines.append(f'| {group} | {formulation} | {len(runs)} | {rate:.1f} % | {failed} |')
    return '\n'.join(lines)


def markdown_table(rows: list[dict[str, Any]]) -> str:
    def num(value: float | None, digits: int = 3) -> str:
        return '-' if value is None else f'{value:.{digits}f}'

    lines = ['| case | formulation | runs | success | conv. median / p95 (s) | worst final \\|e\\| (m) '
             '| worst hull margin (m) | worst min inter-robot (m) | worst min robot-target (m) | failed checks |',
             '|---|---|---|---|---|---|---|---|---|---|']
    for row in rows:
        failed = ', '.join(f'{k} {v}' for k, v in row['failed_checks'].items()) or '-'
        lines.append(
            f"| {row['case']} | {row['formulation']} | {row['runs']} | {100 * row['success_rate']:.0f} % "
            f"| {num(row['convergence_median_s'], 1)} / {num(row['convergence_p95_s'], 1)} "
            f"| {num(row['worst_final_error_m'])} | {num(row['worst_hull_margin_m'])} "
            f"| {num(row['worst_min_inter_robot_m'], 4)} | {num(row['worst_min_target_m'])} | {failed} |")
    return '\n'.join(lines)
