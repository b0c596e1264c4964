"""``lttconvoy-faults``: faults and hostile input, measured on the real nodes over DDS.

    lttconvoy-faults                    # every scenario (~12 min); runs/faults/faults.{json,md}
    lttconvoy-faults --quick            # the subset CI runs (~2 min)
    lttconvoy-faults --hosts            # every robot on a host (network namespace) of its own
    lttconvoy-faults --hosts --discovery-server   # ... discovering each other through a discovery server
    lttconvoy-faults --hosts --discovery-server --wifi   # ... with the WiFi set-up's transport (docs/scale.md)
    lttconvoy-faults --only wifi dies   # scenarios whose name contains one of these words

The scenarios and what is measured: :mod:`lttconvoy_ros.fleet.faults`.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from ..core.errors import ConvoyError
from ..fleet.faults import QUICK, SCENARIOS, markdown, run_fault
from ..fleet.isolation import ensure_isolated
from .common import command


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='lttconvoy-faults', description=__doc__.split('\n')[0])
    parser.add_argument('--quick', action='store_true',
                        help=f'shorter runs, and (without --only) only {", ".join(QUICK)} (CI)')
    parser.add_argument('--hosts', action='store_true', help='each robot in a network namespace of its own, '
                        'joined by veth pairs to a bridge (multi-host test bed)')
    parser.add_argument('--discovery-server', action='store_true',
                        help='with --hosts: DDS discovery through a Fast DDS discovery server on the '
                        "infrastructure host, not static peers (the set-up for WiFi fleets)")
    parser.add_argument('--wifi', action='store_true',
                        help="the convoy nodes with the WiFi set-up's transport (fleet state, its summary, the state "
                        'at 1 Hz; docs/scale.md); the link-relay scenario cannot run with it')
    parser.add_argument('--only', nargs='+', metavar='WORD', help='scenarios whose name contains one of these')
    parser.add_argument('--out', default='runs/faults', metavar='DIR')
    parser.add_argument('--list', action='store_true', help='list the scenarios and exit')
    return parser


def _chosen(args: argparse.Namespace) -> list[Any]:
    """The fault scenarios the arguments select (ConvoyError for arguments that do not go together)."""
    if args.discovery_server and not args.hosts:
        raise ConvoyError('--discovery-server needs --hosts (the multi-host test bed)')
    if args.only:
        chosen = [f for f in SCENARIOS if any(word in f.name for word in args.only)]
    else:
        chosen = [f for f in SCENARIOS if not args.quick or f.name in QUICK]
    # The relay carries odometry: with the WiFi set-up's fleet states it would relay nothing the nodes hear.
    return [f for f in chosen if not (args.wifi and f.relay is not None)]


def _run(args: argparse.Namespace) -> int:
    chosen = _chosen(args)
    if args.list:
        for fault in chosen:
            print(f'{fault.name:24s} {fault.where}')
        return 0
    if not chosen:
        raise ConvoyError('no scenario matches; see --list')
    ensure_isolated()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, Any]] = []
    started = time.monotonic()
    try:
        for k, fault in enumerate(chosen, 1):
            print(f'[{k}/{len(chosen)}] {fault.name} ...', file=sys.stderr, flush=True)
            try:
                rows.append(run_fault(fault, out, args.quick, args.hosts, args.discovery_server, args.wifi))
            except ConvoyError as exc:
                rows.append({'scenario': fault.name, 'error': str(exc)})
                print(f'lttconvoy-faults: {fault.name} failed: {exc}', file=sys.stderr)
                continue
            row = rows[-1]
            print(f"    min inter-robot {row['min_inter_robot_m']:.4f} m, final |e| {row['final_error_m']:.3f} m, "
                  f"{row['commands_out_of_limits']} out-of-limit and {row['nan_commands']} NaN commands: "
                  f"{row['verdict']}", file=sys.stderr)
            for name in row['hung_in_tear_down']:
                print(f'    {name} hung in the ROS tear-down after the run and ended itself', file=sys.stderr)
            for name, code in row['crashed'].items():
                print(f'    {name} exited with code {code} (log: {out / fault.name}_logs/{name}.log)', file=sys.stderr)
    except KeyboardInterrupt:
        print('lttconvoy-faults: interrupted; writing what finished', file=sys.stderr)
    done = [row for row in rows if 'error' not in row]
    header = (f"{len(done)} fault scenarios in {time.monotonic() - started:.0f} s"
              f"{' (quick)' if args.quick else ''}{', multi-host test bed' if args.hosts else ''}"
              f"{', discovery server' if args.discovery_server else ''}{', WiFi set-up' if args.wifi else ''}")
    (out / 'faults.json').write_text(json.dumps({'note': header, 'rows': rows}, indent=1))
    table = markdown(done)
    (out / 'faults.md').write_text(header + '\n\n' + table + '\n')
    print(header)
    print(table)
    print(f'\nresults in {out}/faults.json and {out}/faults.md')
    failed = len(done) < len(rows) or any(row['verdict'] == 'UNSAFE' for row in done)
    return 1 if failed else 0


main = command(build_parser, _run)

if __name__ == '__main__':
    sys.exit(main())
