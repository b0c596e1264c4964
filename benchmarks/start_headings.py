"""The paper's fleet from every start heading of its car: offline and on the real nodes over DDS.

    scripts/isolated .venv/bin/python -m benchmarks.start_headings --doc docs/start_headings.md   # ~20 min
    .venv/bin/python -m benchmarks.start_headings --offline-only                                  # ~1 min

Each built-in scenario of the paper's experiment (paper_2d_case1 and
paper_2d_case2: one Hunter, two Scouts, inside the 5 m x 5 m walls) is run
with every car-like robot's start heading set in turn to each of ``--headings``
directions evenly spaced round the circle, everything else as the scenario
has it, on the node's defaults (the standoff formulation). Each run is judged by the package's
checks of the paper's three objectives, the input bound and the walls
(:func:`lttconvoy_ros.core.metrics.evaluate`), offline from the simulator's
series and over DDS from the recording (``analysis.replay``), so that the
two can be set side by side.
"""

from __future__ import annotations

import argparse
import copy
import math
import sys
import time
from pathlib import Path
from typing import Any

from lttconvoy_ros.cli.common import doc_text, publish_results
from lttconvoy_ros.core.scenarios import Scenario, load_builtin, scenario_from_dict, scenario_to_dict
from lttconvoy_ros.core.vocabulary import RobotModel

CASES = ('paper_2d_case1', 'paper_2d_case2')
OBJECTIVES = {'objective_1_convex_hull_convoying': 'O1', 'objective_2_flexible_ordering': 'O2',
              'objective_3_collision_overlap_avoidance': 'O3', 'input_bound': 'input', 'arena': 'walls'}


def heading_variants(scenario: Scenario, count: int) -> list[tuple[float, Scenario]]:
    """(heading rad, scenario) for ``count`` start headings -pi + 2 pi k / count
    of every car-like robot, the rest of the scenario unchanged."""
    if count < 1:
        raise ValueError(f'--headings must be at least 1, got {count}')
    data = scenario_to_dict(scenario)
    cars = [i for i, robot in enumerate(data['robots']) if robot.get('model') == RobotModel.CAR_LIKE.value]
    if not cars:
        raise ValueError(f'scenario {scenario.name} has no car-like robot whose heading to vary')
    variants = []
    for k in range(count):
        heading = -math.pi + 2.0 * math.pi * k / count
        changed = copy.deepcopy(data)
        for i in cars:
            changed['robots'][i]['heading'] = heading
        changed['name'] = f'{scenario.name}_heading_{round(math.degrees(heading)):+04d}'
        variants.append((heading, scenario_from_dict(changed)))
    return variants


def verdict(metrics: dict[str, Any]) -> dict[str, Any]:
    """The row of one run: passed, the checks that failed, and the figures behind Objective 2 and 3."""
    failed = [short for name, short in OBJECTIVES.items()
              if name in metrics['objectives'] and not metrics['objectives'][name]['passed']]
    return {'passed': bool(metrics['passed']), 'failed': failed,
            'final_error_m': metrics['final_error_norm_m'],
            'relative_speed_mps': metrics['max_relative_speed_mps'],
            'min_bodies_m': metrics['min_inter_robot_distance_m'],
            'min_target_m': metrics['min_target_distance_m']}


def offline(scenario: Scenario) -> dict[str, Any]:
    from lttconvoy_ros.core.simulator import simulate
    return verdict(simulate(scenario).summary()['metrics'])


def over_dds(scenario: Scenario, out: Path) -> dict[str, Any]:
    from lttconvoy_ros.analysis.replay import load_run
    from lttconvoy_ros.analysis.report import analyze
    from lttconvoy_ros.fleet import status
    from lttconvoy_ros.fleet.runner import run_fleet
    result = run_fleet(scenario, out / scenario.name, overwrite=True, progress=False)
    report = analyze(load_run(result['recording']), out / f'{scenario.name}_analysis')
    row = verdict(report['metrics'])
    row['clean_end'] = all(status.clean_end(code) for code in result['exit_codes'].values())
    row['recording'] = result['recording']
    return row


def _cell(row: dict[str, Any] | None) -> str:
    if row is None:
        return 'not run'
    mark = 'pass' if row['passed'] and row.get('clean_end', True) else 'FAIL ' + ', '.join(
        row['failed'] + ([] if row.get('clean_end', True) else ['a node did not end cleanly']))
    return (f"{mark} | {row['final_error_m']:.3f} | {row['relative_speed_mps']:.4f} | "
            f"{row['min_bodies_m']:.3f} | {row['min_target_m']:.3f}")


def markdown(rows: list[dict[str, Any]], elapsed_s: float) -> str:
    passed = {where: sum(1 for r in rows if r[where] is not None and r[where]['passed']
                         and r[where].get('clean_end', True)) for where in ('offline', 'dds')}
    ran = {where: sum(1 for r in rows if r[where] is not None) for where in ('offline', 'dds')}
    lines = [f"{len(rows)} start headings in {elapsed_s:.0f} s: offline {passed['offline']}/{ran['offline']} "
             f"passed every check, over DDS {passed['dds']}/{ran['dds']}", '',
             '| scenario | car heading (deg) | offline | \\|e\\| (m) | rel. speed (m/s) | bodies (m) | target (m) '
             '| DDS | \\|e\\| (m) | rel. speed (m/s) | bodies (m) | target (m) |',
             '|---|---|---|---|---|---|---|---|---|---|---|---|']
    for row in rows:
        lines.append(f"| {row['case']} | {row['heading_deg']:+.0f} | {_cell(row['offline'])} | "
                     f"{_cell(row['dds'])} |")
    return '\n'.join(lines)


TOOL = 'start_headings'


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='start_headings', description=__doc__.split('\n')[0])
    parser.add_argument('--headings', type=int, default=8, help='start headings per scenario (default 8)')
    parser.add_argument('--cases', nargs='+', default=list(CASES), help=f'scenarios (default {" ".join(CASES)})')
    parser.add_argument('--offline-only', action='store_true', help='no DDS runs')
    parser.add_argument('--out', default='runs/start_headings', help='recordings and analyses (DDS runs)')
    parser.add_argument('--doc', type=Path, help=f'write the table into this markdown file, between its '
                        f'"<!-- {TOOL}: begin -->" and "<!-- {TOOL}: end -->" lines')
    args = parser.parse_args(argv)
    if args.doc:
        doc_text(args.doc, TOOL)  # its begin and end lines there, before the long run
    if not args.offline_only:
        from lttconvoy_ros.fleet.isolation import ensure_isolated
        ensure_isolated()
    started = time.monotonic()
    rows = []
    variants = [(case, heading, scenario) for case in args.cases
                for heading, scenario in heading_variants(load_builtin(case), args.headings)]
    for done, (case, heading, scenario) in enumerate(variants, 1):
        row = {'case': case, 'heading_deg': math.degrees(heading), 'offline': offline(scenario),
               'dds': None if args.offline_only else over_dds(scenario, Path(args.out))}
        rows.append(row)
        print(f'[{done}/{len(variants)}] {scenario.name}: offline {_cell(row["offline"])}; DDS {_cell(row["dds"])}',
              file=sys.stderr, flush=True)
    publish_results(Path(args.out), TOOL, rows, markdown(rows, time.monotonic() - started),
                    None if args.doc is None else str(args.doc), TOOL)
    return 0


if __name__ == '__main__':
    sys.exit(main())
