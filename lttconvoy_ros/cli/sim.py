"""``lttconvoy-sim``: run a scenario offline, print its summary, optionally record it."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from ..core.errors import ConvoyError
from ..core.scenarios import (
    Scenario,
    builtin_names,
    describe,
    load_builtin,
    load_scenario_file,
    scenario_warnings,
    with_overrides,
    with_target,
)
from ..core.simulator import simulate
from ..core.vocabulary import Formulation
from ..recording.target_path import POSITION_OF, recorded_target
from .common import command


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='lttconvoy-sim',
        description='Simulate an ordering-flexible convoy (the paper\'s controller) offline.')
    source = parser.add_mutually_exclusive_group()
    source.add_argument('--list', action='store_true', help='list the built-in scenarios')
    source.add_argument('--scenario', metavar='NAME', help='a built-in scenario (see --list)')
    source.add_argument('--scenario-file', metavar='FILE', help='a scenario YAML file')
    parser.add_argument('--seed', type=int, help='seed for scenarios with random starts')
    parser.add_argument('--duration', type=float, metavar='S', help='override the duration (s)')
    parser.add_argument('--rate', type=float, metavar='HZ', help='override the control rate (Hz)')
    parser.add_argument('--formulation', choices=[f.value for f in Formulation],
                        help="override the QP formulation ('standoff': docs/formulation.md)")
    parser.add_argument('--out', metavar='DIR',
                        help='write the run as a rosbag2 MCAP directory (same topics as the ROS fleet)')
    parser.add_argument('--overwrite', action='store_true', help='replace an existing --out')
    parser.add_argument('--json', action='store_true', help='print one JSON summary object on stdout')
    parser.add_argument('--no-progress', action='store_true', help='no progress bar on stderr')
    add_target_arguments(parser)
    return parser


def _num(value: float | None, digits: int = 4) -> str:
    return 'n/a' if value is None else f'{value:.{digits}f}'


def format_summary(summary: dict[str, Any]) -> str:
    """Human-readable summary of :meth:`SimResult.summary`."""
    metrics = summary['metrics']
    lines = [f"scenario {summary['scenario']}: {len(summary['robots'])} robots, "
             f"{summary['dimension']}D, {summary['duration_s']:.1f} s at "
             f"{summary['control_rate_hz']:g} Hz"]
    if summary['broken']:
        lines.append(f"broken down: {', '.join(summary['broken'])}")
    for name, objective in metrics['objectives'].items():
        mark = 'PASS' if objective['passed'] else 'FAIL'
        lines.append(f"  [{mark}] {name}: {objective['description']} ({objective['threshold']})")
    conv = metrics['convergence_time_s']
    lines += [
        f"  final convoy error |e| = {metrics['final_error_norm_m']:.4f} m, "
        f"hull margin = {_num(metrics['final_hull_margin_m'])} m, "
        f"converged at {'never' if conv is None else f'{conv:.1f} s'}",
        f"  final ordering {metrics['final_ordering']} (steady: {metrics['ordering_steady']}), "
        f"neighbour distances {[round(d, 3) for d in metrics['final_ordering_distances_m']]} m",
        f"  min inter-robot distance {_num(metrics['min_inter_robot_distance_m'])} m between bodies "
        f"({' & '.join(metrics['min_inter_robot_pair'])} at {metrics['min_inter_robot_time_s']:.2f} s; "
        f"controlled points {_num(metrics['min_controlled_point_distance_m'])} m), "
        f"min robot-target distance {_num(metrics['min_target_distance_m'])} m, "
        f"max |u|_inf {_num(metrics['max_input_inf_norm_mps'])} m/s",
    ]
    qp = summary.get('qp')
    if qp:
        lines.append(f"  QP: {qp['steps']} solves, {qp['fallbacks']} fallbacks, solve time median "
                     f"{qp['solve_time_median_us']:.0f} us, p99 {qp['solve_time_p99_us']:.0f} us")
    return '\n'.join(lines)


def add_target_arguments(parser: argparse.ArgumentParser) -> None:
    """--target-recording and its companions: the scenario's target replaced
    by a real target's path from a recording (lttconvoy-sim, lttconvoy-fleet)."""
    group = parser.add_argument_group('a target replayed from a recording')
    group.add_argument('--target-recording', metavar='BAG',
                       help="any rosbag2 recording (a directory or an .mcap file) holding the target's poses")
    group.add_argument('--target-topic', metavar='TOPIC', help='the pose topic in it (with --target-recording)')
    group.add_argument('--target-type', metavar='TYPE', choices=sorted(POSITION_OF),
                       help="the topic's message type, checked against the recording's (default: the recorded one)")
    group.add_argument('--target-start', type=float, default=0.0, metavar='S',
                       help='replay from this many seconds into the pose stream (default 0)')
    group.add_argument('--target-as-recorded', action='store_true',
                       help="keep the recorded coordinates (default: the path moved to start where the scenario's "
                            'target starts)')


def load_scenario(args: argparse.Namespace, default: str = 'paper_2d_case1') -> Scenario:
    """The scenario named by --scenario / --scenario-file, with --seed,
    --duration, --formulation (and --rate, where the tool has it) applied,
    and its target replaced by --target-recording's where given."""
    if args.scenario_file:
        scenario = load_scenario_file(args.scenario_file, seed=args.seed)
    else:
        scenario = load_builtin(args.scenario or default, seed=args.seed)
    if getattr(args, 'target_recording', None):
        if not args.target_topic:
            raise ConvoyError('--target-recording needs --target-topic (the pose topic to replay)')
        target = recorded_target(args.target_recording, args.target_topic, args.target_type,
                                 scenario.params.dimension, args.target_start)
        scenario = with_target(scenario, target, at_start=not args.target_as_recorded)
    return with_overrides(scenario, duration_s=args.duration, control_rate_hz=getattr(args, 'rate', None),
                          formulation=args.formulation)


def _run(args: argparse.Namespace) -> int:
    if args.list:
        print(describe(builtin_names()))
        return 0
    scenario = load_scenario(args)
    # The warnings a convoy node logs at start-up for the same parameters.
    for warning in scenario_warnings(scenario):
        print(f'lttconvoy-sim: warning: {warning}', file=sys.stderr)
    if args.out:
        from ..recording.bag import prepare_output
        prepare_output(args.out, args.overwrite)  # fail before a long run, not after
    result = simulate(scenario, progress=not args.no_progress)
    summary = result.summary()
    if args.out:
        from ..recording.sim_writer import write_sim_recording
        summary['recording'] = str(write_sim_recording(result, args.out, overwrite=True))
    if args.json:
        json.dump(summary, sys.stdout)
        sys.stdout.write('\n')
    else:
        print(format_summary(summary))
        if args.out:
            print(f"  recording: {summary['recording']}")
    return 0


main = command(build_parser, _run)

if __name__ == '__main__':
    sys.exit(main())
