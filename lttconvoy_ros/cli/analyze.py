"""``lttconvoy-analyze``: the paper's objectives, a report and figures from a recording."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path
from typing import Sequence

from ..core.scenarios import load_builtin, load_scenario_file
from ..recording import schema
from .common import run_cli


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='lttconvoy-analyze',
        description='Replay a recording (rosbag2 MCAP directory or .mcap file) and judge the convoy.')
    parser.add_argument('path', nargs='?', help='the recording')
    parser.add_argument('--compare', nargs=2, metavar=('A', 'B'), help='two recordings side by side')
    parser.add_argument('--out', metavar='DIR', help='output directory (default: <recording>_analysis, '
                        'or <recording>_analysis_run<N> for one of several runs)')
    parser.add_argument('--run', type=int, metavar='N', help='a directory of recordings of several runs (each '
                        'launch records anew): analyse run N, 1 the first by time (default: the latest)')
    source = parser.add_mutually_exclusive_group()
    source.add_argument('--scenario', metavar='NAME', help='parameters from a built-in scenario '
                        '(when the recording does not carry its own)')
    source.add_argument('--scenario-file', metavar='FILE', help='parameters from a scenario YAML file')
    parser.add_argument('--robots', metavar='A,B,C', help='robot names (default: from /<robot>/odom topics)')
    parser.add_argument('--odom-pattern', default=schema.odom_topic('{robot}'), help='odometry topic pattern')
    parser.add_argument('--target-topic', default=schema.TARGET_POSE_TOPIC,
                        help='target topic (PoseStamped or Odometry)')
    parser.add_argument('--dimension', type=int, choices=(2, 3), help='default: from the data')
    parser.add_argument('--actuation', metavar='ROBOT', help="instead of the convoy: a car-like base's "
                        'acceleration and steering limits read off its odometry in the recording (drive it with '
                        'speed and full-lock steps first: lttconvoy_ros.analysis.actuation)')
    parser.add_argument('--wheelbase', type=float, default=0.65, help='--actuation: the base\'s wheelbase, m '
                        '(default 0.65, the Hunter 1.0)')
    parser.add_argument('--json', action='store_true', help='print report.json on stdout')
    parser.add_argument('--strict', action='store_true', help='exit 1 if any objective fails')
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if bool(args.path) == bool(args.compare):
        parser.error('give one recording, or --compare A B')
    return run_cli('lttconvoy-analyze', lambda: _run(args))


def _actuation(args: argparse.Namespace) -> int:
    from ..analysis.actuation import estimate_actuation
    from ..core.errors import RecordingError
    from ..recording.reader import read_recording

    topic = args.odom_pattern.format(robot=args.actuation)
    entry = read_recording(args.path, args.run).topics.get(topic)
    if entry is None or not entry.messages:
        raise RecordingError(f'{args.path}: no odometry on {topic}')
    times = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in entry.messages]
    order = sorted(range(len(times)), key=times.__getitem__)
    limits = estimate_actuation([times[k] for k in order], [entry.messages[k].twist.twist.linear.x for k in order],
                                [entry.messages[k].twist.twist.angular.z for k in order], args.wheelbase)
    if args.json:
        print(json.dumps(dataclasses.asdict(limits)))
    else:
        print(f'{args.actuation}: max_acceleration {limits.max_acceleration:.3f} m/s^2, max_steering_rate '
              f'{limits.max_steering_rate:.3f} rad/s, max_steering_angle {limits.max_steering_angle:.3f} rad\n'
              f'simulated base: fake_robot -p max_acceleration:={limits.max_acceleration:.3f} '
              f'-p max_steering_rate:={limits.max_steering_rate:.3f} '
              f'-p max_steering_angle:={limits.max_steering_angle:.3f}')
    return 0


def _run(args: argparse.Namespace) -> int:
    if args.actuation:
        return _actuation(args)
    from ..analysis.replay import load_run
    from ..analysis.report import analyze, compare

    scenario = None
    if args.scenario:
        scenario = load_builtin(args.scenario)
    elif args.scenario_file:
        scenario = load_scenario_file(args.scenario_file)
    options = dict(scenario=scenario, robots=args.robots.split(',') if args.robots else None,
                   odom_pattern=args.odom_pattern, target_topic=args.target_topic, dimension=args.dimension)
    if args.compare:
        runs = [load_run(p, **options) for p in args.compare]
        labels = [Path(p).name or f'run{k}' for k, p in enumerate(args.compare)]
        if labels[0] == labels[1]:
            labels = [f'{labels[0]}_a', f'{labels[1]}_b']
        out = Path(args.out or f'{Path(args.compare[0]).as_posix().rstrip("/")}_compare')
        result = compare(runs, labels, out)
        reports = result['reports']
        text = (out / 'compare.md').read_text()
    else:
        run = load_run(args.path, **options, run=args.run)
        out = Path(args.out or _default_out(Path(args.path), args.run))
        result = analyze(run, out)
        reports = [result]
        text = (out / 'report.md').read_text().split('## Figures')[0]
    if args.json:
        print(json.dumps(result))
    else:
        print(text.rstrip())
        print(f'\nreport and figures in {out}/')
    failed = any(not o['passed'] for r in reports for o in r['metrics']['objectives'].values())
    return 1 if args.strict and failed else 0


def _default_out(path: Path, run: int | None) -> Path:
    """<path>_analysis; of a directory of several runs' recordings, <path>_analysis_run<N>."""
    from ..recording.reader import recording_parts, recording_runs

    stem = path.as_posix().rstrip('/')
    parts = recording_parts(path)
    runs = len(recording_runs(parts)) if parts else 1
    return Path(f'{stem}_analysis' if runs <= 1 else f'{stem}_analysis_run{run or runs}')


if __name__ == '__main__':
    sys.exit(main())
