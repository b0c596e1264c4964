"""``scripts/bench``: the control step and the simulator, measured against baselines in one run.

    scripts/bench                    # everything, ~12 min; JSON + Markdown in runs/bench/
    scripts/bench --quick            # fewer instances and shorter runs, ~4 min
    scripts/bench --digests          # only the simulator's trajectory digests (before/after a change)

What is measured and against what: :mod:`benchmarks.bench_step` (the control
step), :mod:`benchmarks.bench` (the simulator, and the goals' table with the
measured cause of each shortfall), :mod:`benchmarks.bench_sim_parts` (where a
simulator run's time goes), :mod:`benchmarks.node_load` and
:mod:`benchmarks.node_floor` (one convoy node, and its transport floor).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from lttconvoy_ros.cli.common import command, doc_text, publish_results

from .bench import (
    CPU_GOAL_WINDOWS,
    LOAD_CASES,
    LOAD_NEIGHBOURS,
    WIFI_LOAD,
    goal_rows,
    markdown,
    merged_windows,
    simulator_throughput,
    trajectory_digests,
)
from .bench_sim_parts import simulator_parts
from .bench_step import control_step_groups, step_breakdown
from .node_load import node_load
from .node_timing import fleet_timing, import_times, machine_note


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='scripts/bench', description=__doc__.split('\n')[0])
    parser.add_argument('--quick', action='store_true', help='fewer instances and repeats')
    parser.add_argument('--out', default='runs/bench', metavar='DIR')
    parser.add_argument('--no-fleet', action='store_true', help='skip the ROS fleet measurement')
    parser.add_argument('--digests', action='store_true',
                        help="only print a digest of each built-in scenario's simulated trajectories (~1 min): "
                             'a change that keeps the arithmetic keeps them')
    parser.add_argument('--doc', metavar='FILE', help='also write the tables into FILE between its "<!-- '
                        'lttconvoy-bench: begin -->" and "<!-- lttconvoy-bench: end -->" lines')
    return parser


def _run(args: argparse.Namespace) -> int:
    if args.digests:
        for name, digest in trajectory_digests().items():
            print(f'{name:28s} {digest}')
        return 0
    if args.doc:
        doc_text(Path(args.doc), 'lttconvoy-bench')
    if not args.no_fleet:
        from lttconvoy_ros.fleet.isolation import ensure_isolated
        ensure_isolated()  # the fleet part starts DDS
    report = {'machine': machine_note(), 'control_step': control_step_groups(args.quick),
              'step_breakdown': step_breakdown(args.quick), 'imports': import_times(),
              'simulator': simulator_throughput(args.quick), 'simulator_parts': simulator_parts(args.quick),
              'digests': trajectory_digests()}
    if not args.no_fleet:
        seconds = 10.0 if args.quick else 20.0
        report['node_load'] = node_loads(seconds)
        # One more window of the CPU goal's case, every callback timed (benchmarks.node_callbacks).
        report['node_callbacks'] = node_load(LOAD_NEIGHBOURS, seconds, **WIFI_LOAD, callbacks=True)
        report['fleet'] = fleet_timing(10.0 if args.quick else 30.0)
    publish_results(Path(args.out), 'bench', report, markdown(report), args.doc, 'lttconvoy-bench')
    return 0


def node_loads(seconds: float) -> list[dict[str, Any]]:
    """Every node-load row, the CPU goal's in CPU_GOAL_WINDOWS windows taking turns."""
    windows: list[list[dict[str, Any]]] = [[node_load(neighbours, seconds, **how)] for neighbours, how in LOAD_CASES]
    goal = goal_rows(LOAD_CASES)
    for _ in range(CPU_GOAL_WINDOWS - 1):
        for index in goal:
            neighbours, how = LOAD_CASES[index]
            windows[index].append(node_load(neighbours, seconds, **how))
    return [merged_windows(rows) for rows in windows]


main = command(build_parser, _run)

if __name__ == '__main__':
    sys.exit(main())
