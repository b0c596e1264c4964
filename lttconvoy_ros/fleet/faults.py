"""Fault scenarios: faults and hostile input injected into a fleet run on the
real nodes over DDS, and what each did, measured from the recording.

Each scenario is a fleet run (:func:`.runner.run_fleet`: fake robots, convoy
nodes, virtual target, recorder; formulation 'standoff') with one fault
injected at ``onset`` after the fleet has formed. Measured from the
recording, positions from the bases' ground truth: min inter-robot and
robot-target distance, convoy error before the onset and at the end, time to
recover, commands out of limits and non-finite commands, and what the nodes'
diagnostics said. Link faults cannot use ``tc netem`` here (not available),
so a ``link_relay`` node plays the WiFi access point.
"""

from __future__ import annotations

import os
import signal
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable

from ..analysis.faults import fault_metrics
from ..analysis.replay import load_run
from ..core.errors import ConvoyError
from ..core.metrics import COLLISION_TOLERANCE_RATIO
from ..core.scenarios import Scenario, load_builtin, with_overrides
from ..core.vehicles import model_limits
from ..core.vocabulary import RobotModel
from ..recording import schema
from ..recording.reader import read_recording
from . import status
from .runner import WIFI_SET_UP, node_parameters, run_fleet
from .testbed import TestBed

ONSET_S, DURATION_S = 25.0, 50.0
QUICK_ONSET_S, QUICK_DURATION_S = 12.0, 30.0
QUICK = ('bad-messages', 'target-pause', 'infeasible-start', 'recorder-sigkill', 'convoy-node-sigstop')


# The kinds of bad odometry robots 2-6 of the bad-messages scenario publish.
CORRUPT_KINDS = ('nan', 'jump', 'frame', 'future', 'duplicate')


@dataclass(frozen=True)
class FaultScenario:
    name: str
    fleet: str                   # built-in scenario: demo_2d (N = 3) or fleet_2d_n6 (N = 6)
    where: str                   # where the fault sits
    overrides: Callable[[float, Scenario], dict[str, dict[str, Any]]] = lambda onset, s: {}
    relay: dict[str, float] | None = None   # link_relay delay_s, jitter_s, loss
    gone: Callable[[Scenario], list[str]] = lambda s: []   # robots that stop for good at the onset
    whole_run: bool = False      # the fault is there from the start (onset 0)
    kill_recorder: bool = False
    starts: dict[str, tuple[float, float]] = field(default_factory=dict)
    # The node whose start the onset counts from (its own clock).
    faulted: Callable[[Scenario], str] = lambda s: 'virtual_target'
    # Signals sent by the runner: (seconds after the onset, node, signal); the onset is the first.
    signals: Callable[[Scenario], list[tuple[float, str, int]]] = lambda s: []


def _second(scenario: Scenario) -> str:
    return scenario.robot_names[1]


def _first(scenario: Scenario) -> str:
    return scenario.robot_names[0]


SCENARIOS = [
    FaultScenario('wifi-100ms-10%-loss', 'fleet_2d_n6',
                  'link_relay between every publisher and its remote subscribers: neighbour odometry and '
                  'target pose 100 +- 20 ms late, 10 % lost; own odometry and cmd_vel stay on the robot',
                  relay={'delay_s': 0.1, 'jitter_s': 0.02, 'loss': 0.1}, whole_run=True),
    *[FaultScenario(f'odometry-freezes-n{n}', fleet,
                    "robot2's base: its published pose freezes (stamps go on) while it keeps obeying cmd_vel",
                    overrides=lambda onset, s: {f'fake_{_second(s)}': {'odom_freeze_time_s': onset}},
                    faulted=lambda s: f'fake_{_second(s)}')
      for n, fleet in ((3, 'demo_2d'), (6, 'fleet_2d_n6'))],
    *[FaultScenario(f'robot-dies-n{n}', fleet, "robot2's base: stops for good and stops publishing",
                    overrides=lambda onset, s: {f'fake_{_second(s)}': {'breakdown_time_s': onset,
                                                                       'breakdown_silent': True}},
                    gone=lambda s: [_second(s)], faulted=lambda s: f'fake_{_second(s)}')
      for n, fleet in ((3, 'demo_2d'), (6, 'fleet_2d_n6'))],
    FaultScenario('target-pause', 'demo_2d', 'virtual_target: no pose for 2 s (the target moves on), then again',
                  overrides=lambda onset, s: {'virtual_target': {'pause_at_s': onset, 'pause_s': 2.0}}),
    FaultScenario('bad-messages', 'fleet_2d_n6',
                  'robots 2-6 publish, besides their good odometry for 5 s: NaN, a 50 m jump, a wrong frame_id, '
                  'stamps 10 s ahead, duplicated and out-of-order stamps (one kind each)',
                  overrides=lambda onset, s: {f'fake_{name}': {'corrupt_time_s': onset, 'corrupt_duration_s': 5.0,
                                                               'corrupt_kind': kind}
                                              for name, kind in zip(s.robot_names[1:], CORRUPT_KINDS, strict=True)},
                  faulted=lambda s: f'fake_{_second(s)}'),
    FaultScenario('infeasible-start', 'demo_2d',
                  'the start: robot1 and robot2 placed 1.0 m apart, below r = 1.5 m (every QP of theirs infeasible)',
                  starts={'robot1': (3.0, 0.6), 'robot2': (2.0, 0.6)}, whole_run=True),
    FaultScenario('convoy-node-sigstop', 'demo_2d',
                  "robot1's convoy node is stopped (SIGSTOP) for 3 s while its base keeps publishing odometry",
                  signals=lambda s: [(0.0, f'convoy_{_first(s)}', signal.SIGSTOP),
                                     (3.0, f'convoy_{_first(s)}', signal.SIGCONT)]),
    FaultScenario('convoy-node-sigkill', 'demo_2d',
                  "robot1's convoy node is killed (SIGKILL, as a crash) while its base keeps publishing odometry",
                  signals=lambda s: [(0.0, f'convoy_{_first(s)}', signal.SIGKILL)], gone=lambda s: [_first(s)]),
    FaultScenario('base-ignores-commands', 'demo_2d',
                  "robot2's base stops obeying cmd_vel for 5 s and stands, its odometry and convoy node going on",
                  overrides=lambda onset, s: {f'fake_{_second(s)}': {'ignore_commands_time_s': onset}},
                  faulted=lambda s: f'fake_{_second(s)}'),
    FaultScenario('spoofed-odometry', 'demo_2d',
                  "a second publisher on robot1's odometry: the true pose shifted 2.2 m, stamped 0.45 s ahead, "
                  'at 100 Hz, for 5 s',
                  overrides=lambda onset, s: {f'fake_{_first(s)}': {'spoof_time_s': onset}},
                  faulted=lambda s: f'fake_{_first(s)}'),
    FaultScenario('target-overflow', 'demo_2d', 'one target pose with x = 1e308 (finite, overflows a square)',
                  overrides=lambda onset, s: {'virtual_target': {'overflow_at_s': onset}}),
    FaultScenario('recorder-sigkill', 'demo_2d', 'the recorder is killed with SIGKILL at the onset; a second '
                  'recorder records the same topics as the reference', kill_recorder=True),
]


def build(fault: FaultScenario, onset_s: float, duration_s: float,
          wifi: bool = False) -> tuple[Scenario, dict[str, dict[str, Any]], list[tuple[str, str]]]:
    """(scenario, parameter overrides, extra nodes) of one fault run; ``wifi``:
    the convoy nodes with WIFI_SET_UP's transport."""
    if wifi and fault.relay is not None:
        raise ConvoyError(f"{fault.name}: the link relay carries odometry, not the WiFi set-up's fleet states")
    scenario = with_overrides(load_builtin(fault.fleet), duration_s=duration_s, formulation='standoff')
    if fault.starts:
        scenario = replace(scenario, robots=tuple(
            replace(robot, position=fault.starts.get(robot.name, robot.position)) for robot in scenario.robots))
    overrides = fault.overrides(onset_s, scenario)
    extra: list[tuple[str, str]] = []
    if fault.relay is not None:
        relayed = [schema.odom_topic(name) for name in scenario.robot_names] + [schema.TARGET_POSE_TOPIC]
        overrides['link_relay'] = dict(fault.relay, topics=relayed,
                                       types=[schema.ODOMETRY] * len(scenario.robots) + [schema.POSE_STAMPED],
                                       suffix='_link')
        for name in scenario.robot_names:
            overrides.setdefault(f'convoy_{name}', {}).update(
                neighbour_pose_topic=schema.ODOM + '_link', target_topic=schema.TARGET_POSE_TOPIC + '_link')
        extra.append(('link_relay', 'link_relay'))
    if fault.kill_recorder:
        extra.append(('recorder_reference', 'recorder'))
    for name in scenario.robot_names if wifi else []:
        overrides.setdefault(f'convoy_{name}', {}).update(WIFI_SET_UP)
    return scenario, overrides, extra


def sigkill_loss(killed: Path, reference: Path, kill_ns: int) -> dict[str, Any]:
    """What the SIGKILLed recording kept of what the reference recorded over
    the same window: the topics both recorded, from when both were
    recording to the kill (``kill_ns``: wall time of the SIGKILL, the
    recorders' clock). The two recorders start at different moments, so
    whole-file counts would compare different windows."""
    kept = read_recording(killed)
    ref = read_recording(reference)
    topics = [name for name, entry in ref.topics.items()
              if entry.log_times_ns and name in kept.topics and kept.topics[name].log_times_ns]
    last_kept = max((max(e.log_times_ns) for e in kept.topics.values() if e.log_times_ns), default=kill_ns)
    # From when both were recording (no common topic: an empty window).
    both_from = (max(min(min(r.topics[name].log_times_ns) for name in topics) for r in (kept, ref))
                 if topics else kill_ns)

    def within(recording: Any) -> int:
        return sum(sum(1 for t in recording.topics[name].log_times_ns if both_from <= t <= kill_ns)
                   for name in topics)

    before, count = within(ref), within(kept)
    return {'reference_messages_before_kill': before, 'kept_messages': count,
            'lost_messages': max(0, before - count), 'kept_until_s_before_kill': (kill_ns - last_kept) * 1e-9,
            'truncated_file_readable': True}


def run_fault(fault: FaultScenario, out: Path, quick: bool, hosts: bool,
              discovery_server: bool = False, wifi: bool = False) -> dict[str, Any]:
    onset_s, duration_s = (QUICK_ONSET_S, QUICK_DURATION_S) if quick else (ONSET_S, DURATION_S)
    scenario, overrides, extra = build(fault, onset_s, duration_s, wifi)
    output = out / fault.name
    if fault.kill_recorder:
        reference = dict(node_parameters(scenario, output)['recorder']['ros__parameters'])
        overrides['recorder_reference'] = dict(reference, output=str(out / f'{fault.name}_reference'),
                                               overwrite=True)
    killed_at: list[float] = []

    def kill(fleet: Any) -> None:
        killed_at.append(time.time())
        fleet.kill('recorder')
    events = [(onset_s, kill)] if fault.kill_recorder else []
    signalled_at: list[float] = []
    for offset, node, number in fault.signals(scenario):
        events.append((onset_s + offset, _sender(node, number, signalled_at)))
    testbed = host_of = None
    if hosts:
        nodes = ['recorder', 'virtual_target', *(name for name, _ in extra)]
        host_of = {name: 'infrastructure' for name in nodes}
        for name in scenario.robot_names:
            host_of[f'fake_{name}'] = host_of[f'convoy_{name}'] = name
        testbed = TestBed(['infrastructure', *scenario.robot_names], discovery_server=discovery_server)
    try:
        result = run_fleet(scenario, output, overwrite=True, progress=False, overrides=overrides,
                           extra_nodes=extra, testbed=testbed, host_of=host_of, events=events)
    finally:
        if testbed is not None:
            testbed.close()
    on_purpose = {'recorder'} if fault.kill_recorder else set()
    on_purpose |= {node for _, node, number in fault.signals(scenario) if number == signal.SIGKILL}
    codes = {name: code for name, code in result['exit_codes'].items() if name not in on_purpose}
    crashed = {name: code for name, code in codes.items() if not status.clean_end(code)}
    hung = sorted(name for name, code in codes.items() if status.hung_in_tear_down(code))
    source = out / f'{fault.name}_reference' if fault.kill_recorder else output
    run = load_run(source, odom_pattern='/{robot}/ground_truth', target_topic=schema.TARGET_TRUTH_TOPIC)
    limits = {robot.name: model_limits(robot.model, scenario.params.input_limit, scenario.params.dimension)
              for robot in scenario.robots if RobotModel(robot.model).planar}
    # The onset in the run's time (0 = the first sample of the recording's grid).
    onset = _onset(fault, scenario, result, onset_s, (killed_at + signalled_at)[:1], run.start_ns * 1e-9)
    row = {'scenario': fault.name, 'robots': len(scenario.robots), 'where': fault.where, 'onset_s': onset,
           'hosts': hosts, 'discovery_server': discovery_server, 'wifi': wifi, 'crashed': crashed,
           'hung_in_tear_down': hung,
           **fault_metrics(run, onset, fault.gone(scenario), limits=limits)}
    if fault.kill_recorder:
        row['sigkill'] = sigkill_loss(output, source, int(killed_at[0] * 1e9))
    row['verdict'] = verdict(row, scenario.params.collision_radius, bool(fault.starts))
    return row


def _onset(fault: FaultScenario, scenario: Scenario, result: dict[str, Any], onset_s: float,
           sent_at: list[float], run_start_s: float) -> float:
    """The fault's time in the run (s from ``run_start_s``, wall time): 0 for
    a fault there from the start, when the runner sent it, or onset_s after
    the faulted node's own start (it counts from there)."""
    if fault.whole_run:
        return 0.0
    if sent_at:
        return sent_at[0] - run_start_s
    return float(result['started_at_s'][fault.faulted(scenario)]) + onset_s - run_start_s


def verdict(row: dict[str, Any], collision_radius: float, infeasible_start: bool) -> str:
    """'UNSAFE' (bodies closer than r - 1 % r after a feasible start, a crash,
    a NaN or out-of-limit command), else whether the convoy recovered."""
    floor = collision_radius * (1 - COLLISION_TOLERANCE_RATIO)
    safe = ((row['min_inter_robot_m'] >= floor or infeasible_start) and not row['crashed']
            and row['nan_commands'] == 0 and row['commands_out_of_limits'] == 0)
    if not safe:
        return 'UNSAFE'
    return 'kept the convoy' if row['recovery_s'] is not None else 'safe, convoy not recovered'


def _sender(node: str, number: int, sent_at: list[float]) -> Callable[[Any], None]:
    """A fleet event: send signal ``number`` to ``node`` (SIGKILL: on purpose)."""
    def send(fleet: Any) -> None:
        sent_at.append(time.time())
        if number == signal.SIGKILL:
            fleet.kill(node)
        else:
            os.kill(fleet.processes[node].pid, number)
    return send


def markdown(rows: list[dict[str, Any]]) -> str:
    def num(value: Any, digits: int = 3) -> str:
        return '-' if value is None else f'{value:.{digits}f}'

    lines = ['| scenario | N | min inter-robot, bodies / points (m) | min robot-target (m) '
             '| \\|e\\| before / end (m) | recovery (s) | out-of-limit / NaN commands | crashes | stopped at end '
             '| what the nodes reported | verdict |',
             '|---|---|---|---|---|---|---|---|---|---|---|']
    for row in rows:
        stops = sorted({s.split(' ', 1)[1].rsplit(' ', 2)[0] for s in row['watchdog_stops']})
        said = '; '.join(stops + row['errors']) or '-'
        if row['dropped_messages']:
            said += f"; dropped {sum(row['dropped_messages'].values())} bad messages"
        if row['fallbacks']:
            said += f"; {row['fallbacks']} fallback steps"
        if row.get('hung_in_tear_down'):
            said += f"; hung in the ROS tear-down after the run: {', '.join(row['hung_in_tear_down'])}"
        if 'sigkill' in row:
            k = row['sigkill']
            said += (f"; SIGKILL: kept {k['kept_messages']} of {k['reference_messages_before_kill']} messages, "
                     f"lost the last {k['kept_until_s_before_kill']:.2f} s")
        lines.append(f"| {row['scenario']} | {row['robots']} | {num(row['min_inter_robot_m'], 4)} / "
                     f"{num(row['min_controlled_point_m'], 4)} "
                     f"| {num(row['min_robot_target_m'])} | {num(row['error_before_onset_m'])} / "
                     f"{num(row['final_error_m'])} | {num(row['recovery_s'], 1)} "
                     f"| {row['commands_out_of_limits']} / {row['nan_commands']} | {len(row['crashed'])} "
                     f"| {', '.join(row['stopped_at_end']) or '-'} "
                     f"| {said} | {row['verdict']} |")
    return '\n'.join(lines)
