"""``scripts/bench scale``: a fleet's network load on the multi-host test bed, and its model for larger fleets.

    scripts/bench scale                           # N = 3, 6, 9, 12, both configurations (~8 min here)
    scripts/bench scale --counts 3 6 9 --quick    # shorter runs
    scripts/bench scale --doc docs/scale.md       # also the tables into the doc

What is measured and the model: :mod:`benchmarks.scale`.
Runs network-isolated, as root (the test bed makes network namespaces).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from lttconvoy_ros.cli.common import command, doc_text, publish_results
from lttconvoy_ros.core.errors import ConvoyError

from .scale import CONFIGURATIONS, markdown, run_all


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='scripts/bench scale', description=__doc__.split('\n')[0])
    parser.add_argument('--counts', nargs='+', type=int, default=[3, 6, 9, 12], metavar='N',
                        help='fleet sizes (default 3 6 9 12)')
    parser.add_argument('--configurations', nargs='+', choices=list(CONFIGURATIONS), default=list(CONFIGURATIONS))
    parser.add_argument('--quick', action='store_true', help='20 s runs instead of 30 s')
    parser.add_argument('--out', default='runs/scale', metavar='DIR')
    parser.add_argument('--doc', metavar='FILE', help='also write the tables into FILE between its "<!-- '
                        'lttconvoy-scale: begin -->" and "<!-- lttconvoy-scale: end -->" lines')
    return parser


def _run(args: argparse.Namespace) -> int:
    from lttconvoy_ros.fleet.isolation import ensure_isolated

    if any(count < 2 for count in args.counts) or len(set(args.counts)) < 3:
        raise ConvoyError('--counts: at least three different fleet sizes of 2 robots or more (the WiFi '
                          "configuration's model has three coefficients)")
    if args.doc:
        doc_text(Path(args.doc), 'lttconvoy-scale')
    ensure_isolated()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = run_all(sorted(args.counts), args.configurations, 20.0 if args.quick else 30.0, out)
    publish_results(out, 'scale', rows, markdown(rows), args.doc, 'lttconvoy-scale')
    return 0


main = command(build_parser, _run)

if __name__ == '__main__':
    sys.exit(main())
