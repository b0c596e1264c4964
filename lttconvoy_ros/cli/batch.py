"""``lttconvoy-batch``: the success-rate benchmark, both formulations side by side.

    lttconvoy-batch --seeds 20 --out runs/batch            # every case
    lttconvoy-batch --seeds 5 --cases "2D N=3"             # cases whose name has these words
    lttconvoy-batch --suite generalization --seeds 100 --formulations standoff \
        --doc docs/generalization.md                       # the generalization suite, into its doc
    lttconvoy-batch --suite wide --seeds 100 --formulations standoff --cases N=30 \
        --doc docs/scale.md                                # 30 robots over a lossy, range-limited network
    lttconvoy-batch --seeds 1000 --scheduler tcp://10.0.0.5:8786   # on a Dask cluster

Writes ``results.json`` (every run, and the summary) and ``table.md`` in
``--out`` and prints the table. Success criteria: :mod:`lttconvoy_ros.experiments.batch`.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from ..core.errors import ConvoyError
from ..core.vocabulary import Formulation
from ..experiments.batch import all_cases, run_batch, select
from ..experiments.batch_table import group_table, markdown_table, summarize
from ..experiments.depot import depot_cases
from ..experiments.generalization import general_cases
from ..experiments.paper_fleet import paper_fleet_cases
from ..experiments.target_paths import target_path_cases
from ..experiments.wide_fleets import wide_cases
from .common import EXIT_INTERRUPTED, command, doc_text, write_doc

FORMULATIONS = [f.value for f in Formulation]
SUITES = ('paper', 'generalization', 'wide', 'depot', 'paper_fleet', 'target_paths')


# The suites built for the standoff formulation alone (their cases need its liveness parts).
STANDOFF_SUITES = ('wide', 'depot', 'paper_fleet', 'target_paths')


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='lttconvoy-batch', description=__doc__.split('\n')[0])
    parser.add_argument('--seeds', type=int, default=20, help='random starts per case (default 20)')
    parser.add_argument('--first-seed', type=int, default=0)
    parser.add_argument('--cases', metavar='WORDS', help='only cases whose name contains these words, '
                        'e.g. "3D", "2D N=5 uni", "breakdown"')
    parser.add_argument('--formulations', help='comma-separated (default: both; standoff, the default '
                        f'formulation, alone for the suites that are its own: {", ".join(STANDOFF_SUITES)})')
    parser.add_argument('--workers', type=int, default=os.cpu_count() or 1, help='local worker processes '
                        '(default: one per core)')
    parser.add_argument('--scheduler', metavar='ADDRESS', help='run on the Dask cluster whose scheduler is at '
                        'ADDRESS (e.g. tcp://10.0.0.5:8786; every worker with this lttconvoy_ros) instead of '
                        'local processes: the same records as a local run of the same seeds')
    parser.add_argument('--chunk', type=int, default=25, metavar='K',
                        help='seeds of one case simulated side by side in one job (default 25)')
    parser.add_argument('--out', default='runs/batch', metavar='DIR')
    parser.add_argument('--blocked', action='store_true',
                        help="add the 'breakdown-in-the-way' cases (a robot breaks down in the target's path)")
    parser.add_argument('--suite', choices=SUITES, default='paper',
                        help="'paper': the fixed-fleet cases (default); 'generalization': fleets, "
                        'starts and targets drawn per seed (lttconvoy_ros.experiments.generalization); '
                        "'wide': 30 and 100 robots, range-limited and lossy (lttconvoy_ros.experiments.wide_fleets; "
                        "standoff only); 'depot': fleets leaving where they were parked, bodies just over r apart "
                        "(lttconvoy_ros.experiments.depot; standoff only); 'paper_fleet': Hunters and Scouts, "
                        'all-car fleets, line, standing and circle targets, breakdowns, posts, walls '
                        "(lttconvoy_ros.experiments.paper_fleet; standoff only); 'target_paths': stop-and-go, turns, "
                        'speed ramps, zigzags, figure-eights in 2D and 3D (lttconvoy_ros.experiments.target_paths; '
                        'standoff only)')
    parser.add_argument('--doc', metavar='FILE', help='also write the table into FILE between its '
                        '"<!-- lttconvoy-batch: begin -->" and "<!-- lttconvoy-batch: end -->" lines')
    parser.add_argument('--list', action='store_true', help='list the cases and exit')
    parser.add_argument('--no-progress', action='store_true')
    return parser


def _suite(args: argparse.Namespace) -> list:
    if args.suite == 'wide':
        return wide_cases()
    if args.suite == 'depot':
        return depot_cases()
    if args.suite == 'paper_fleet':
        return paper_fleet_cases()
    if args.suite == 'target_paths':
        return target_path_cases()
    return general_cases() if args.suite == 'generalization' else all_cases(blocked=args.blocked)


def _run(args: argparse.Namespace) -> int:
    cases = select(_suite(args), args.cases)
    if args.list:
        print('\n'.join(case.name for case in cases))
        return 0
    standoff_only = args.suite in STANDOFF_SUITES
    given = args.formulations if args.formulations is not None else ('standoff' if standoff_only
                                                                     else ','.join(FORMULATIONS))
    formulations = [f for f in given.split(',') if f]
    if standoff_only and formulations != ['standoff']:
        raise ConvoyError(f'--suite {args.suite} is the standoff formulation\'s: give --formulations standoff '
                          '(or leave it out)')
    unknown = [f for f in formulations if f not in FORMULATIONS]
    if unknown or not cases or args.seeds < 1:
        raise ConvoyError(f'nothing to run (unknown formulations {unknown}, '
                          f'{len(cases)} matching cases, {args.seeds} seeds)')
    if args.doc:
        doc_text(Path(args.doc), 'lttconvoy-batch')
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    total_runs = len(cases) * len(seeds) * len(formulations)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    records = run_batch(cases, seeds, formulations, args.workers, max(1, args.chunk), not args.no_progress,
                        args.scheduler)
    if len(records) < total_runs:
        print(f'lttconvoy-batch: interrupted after {len(records)} of {total_runs} runs; '
              'writing what finished', file=sys.stderr)
    rows = summarize(records)
    table = (f'By group:\n\n{group_table(records)}\n\n<details><summary>By case</summary>\n\n'
             f'{markdown_table(rows)}\n\n</details>')
    elapsed = time.perf_counter() - started
    header = (f'{len(records)} runs ({len(cases)} cases x {args.seeds} seeds x {len(formulations)} '
              f'formulations) in {elapsed:.0f} s ' + (f'on the Dask cluster at {args.scheduler}' if args.scheduler
                                                       else f'with {args.workers} workers'))
    (out / 'results.json').write_text(json.dumps({'summary': rows, 'runs': records, 'note': header}, indent=1))
    (out / 'table.md').write_text(header + '\n\n' + table + '\n')
    if args.doc and len(records) == total_runs:
        write_doc(Path(args.doc), 'lttconvoy-batch', f'{header}\n\n{table}')
    print(header)
    print(table)
    print(f'\nresults in {out}/results.json and {out}/table.md')
    return 0 if len(records) == total_runs else EXIT_INTERRUPTED


main = command(build_parser, _run)

if __name__ == '__main__':
    sys.exit(main())
