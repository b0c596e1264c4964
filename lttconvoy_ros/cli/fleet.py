"""``lttconvoy-fleet``: run a simulated fleet on the real ROS nodes over real DDS.

Starts the nodes as separate processes (:mod:`lttconvoy_ros.fleet.runner`),
shows progress, stops them cleanly after the duration (or on Ctrl-C), then
replays the recording, prints the paper's objectives and writes a plot.
Always runs network-isolated (:mod:`lttconvoy_ros.fleet.isolation`).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from ..core.scenarios import scenario_warnings
from ..core.vocabulary import Formulation
from ..fleet import status
from ..fleet.isolation import ensure_isolated
from ..fleet.runner import RECORDINGS, run_fleet
from .common import command
from .sim import add_target_arguments, load_scenario


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='lttconvoy-fleet', description=__doc__.split('\n')[0])
    source = parser.add_mutually_exclusive_group()
    source.add_argument('--scenario', default='demo_2d', metavar='NAME', help='built-in scenario (default demo_2d)')
    source.add_argument('--scenario-file', metavar='FILE')
    parser.add_argument('--seed', type=int)
    parser.add_argument('--duration', type=float, metavar='S')
    parser.add_argument('--formulation', choices=[f.value for f in Formulation], help='override the QP formulation')
    parser.add_argument('--neighbour-transport', choices=['odometry', 'fleet_state'], default='odometry',
                        help="how the convoy nodes hear each other (their parameter neighbour_transport; "
                        "default odometry)")
    parser.add_argument('--fleet-state-rate', type=float, default=10.0, metavar='HZ',
                        help='with --neighbour-transport fleet_state: how often each node sends its state '
                        '(default 10)')
    parser.add_argument('--fleet-summary-rate', type=float, default=0.0, metavar='HZ',
                        help='with --neighbour-transport fleet_state: above 0, each node hears a robot at the full '
                        'rate only while it is near, in its summary at this rate otherwise (default 0: every robot '
                        'at the full rate)')
    parser.add_argument('--recording', choices=list(RECORDINGS), default='central',
                        help="central: one recorder of every topic (default); per_robot: one recorder per robot of "
                        "its own topics (on a fleet over WiFi they then stay on the robot) and one of the target's")
    parser.add_argument('--out', metavar='DIR', help='recording directory (default runs/<scenario>)')
    parser.add_argument('--overwrite', action='store_true')
    parser.add_argument('--no-progress', action='store_true')
    parser.add_argument('--no-report', action='store_true', help='skip the replay summary and plot')
    parser.add_argument('--json', action='store_true', help='print the run summary as JSON')
    add_target_arguments(parser)
    return parser


def _run(args: argparse.Namespace) -> int:
    ensure_isolated()
    scenario = load_scenario(args)
    for warning in scenario_warnings(scenario):  # the nodes log their parameters' own; the path is known here
        print(f'lttconvoy-fleet: warning: {warning}', file=sys.stderr)
    output = Path(args.out or f'runs/{scenario.name}')
    transport = {'neighbour_transport': args.neighbour_transport, 'fleet_state_rate_hz': args.fleet_state_rate,
                 'fleet_summary_rate_hz': args.fleet_summary_rate}
    overrides = {f'convoy_{name}': transport for name in scenario.robot_names}
    result = run_fleet(scenario, output, overwrite=args.overwrite, progress=not args.no_progress,
                       overrides=overrides, recording=args.recording)
    if not args.no_report:
        result.update(_report(result['recording'], output))
    if args.json:
        print(json.dumps(result))
    else:
        _print(result)
    return exit_status(result['exit_codes'])


def exit_status(exit_codes: dict[str, int]) -> int:
    """The command's exit status: 0 when every node ended cleanly
    (:func:`..fleet.status.clean_end`), else 1."""
    return 0 if all(status.clean_end(code) for code in exit_codes.values()) else 1


def _report(recording: str, output: Path) -> dict[str, Any]:
    from ..analysis.replay import load_run
    from ..analysis.report import analyze
    analysis = Path(f'{output.as_posix().rstrip("/")}_analysis')
    report = analyze(load_run(recording), analysis)
    return {'metrics': report['metrics'], 'analysis': str(analysis), 'plot': report['figures']['trajectories'],
            'summary_text': (analysis / 'report.md').read_text().split('## Figures')[0].rstrip()}


def _print(result: dict[str, Any]) -> None:
    if result['interrupted']:
        print('interrupted: the fleet was stopped early and the recording finalized')
    bad = {k: v for k, v in result['exit_codes'].items() if not status.clean_end(v)}
    print(f"recording: {result['recording']}  (node logs: {result['logs']})")
    if bad:
        print(f'processes that did not exit cleanly: {bad}')
    if 'summary_text' in result:
        print(result['summary_text'])
        print(f"report: {result['analysis']}/report.md  plot: {result['plot']}")


main = command(build_parser, _run)

if __name__ == '__main__':
    sys.exit(main())
