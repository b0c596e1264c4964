"""A fleet's network load on the multi-host test bed, and a model of it past the bed.

Each robot is a host of its own (:class:`~lttconvoy_ros.fleet.testbed.TestBed`:
a network namespace joined to the others by a veth pair and a bridge; a
base station, the host ``infrastructure``, runs the target and the base's
recorder). A run of N robots convoys a target on a line for ``duration_s``,
on the real nodes. Measured per robot, over a window in the steady state:
the bytes and packets its interface sent (the bridge side's receive
counters), its convoy node's CPU and control rate (its cmd_vel in the
recording), and how long the fleet took to discover itself (from the last
convoy node's start to the moment every node was running: a node holds
until it has heard every robot).

Two configurations: ``default`` (each node hears the others' odometry and
u*, DDS discovery by static peers, convoy/state every tick, one recorder of
everything on the base station) and ``wifi`` (the compact fleet state at
10 Hz from the robots near, a 2 Hz fleet summary from the others, a
discovery server on the base station, convoy/state at 1 Hz, each robot's
topics recorded on the robot).

The model: per-robot transmit rate ``a + b (N - 1)`` (bytes/s, and
packets/s), fitted by least squares to the runs of each configuration;
with a fleet summary ``a + b (N - 1) + c k``, where k is how many robots
hear a robot at the full rate (measured: the mean of the nodes'
``full_rate_neighbours`` over the window; for the predictions, the robots
within reach of one on the scenario's standoff circle).
On one WiFi access point every frame between two robots goes on the air
twice (robot to access point, access point to robot), so the fleet's
air load is ``2 N`` times a robot's, against ``AP_THROUGHPUT_BPS`` of
payload and ``AP_FRAMES_PER_S`` unaggregated frames.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lttconvoy_ros.fleet.runner import WIFI_SET_UP

AP_THROUGHPUT_BPS = 200e6
"""One 802.11ac access point's effective throughput, bit/s (an assumption of the model)."""
AP_FRAMES_PER_S = 5_000.0
"""Unaggregated frames one access point carries per second (an assumption of the model)."""
MODEL_COUNTS = (10, 30, 100)
HELD_RATE_HZ = 19.0
"""A run whose slowest node stepped slower than this was limited by the bed's
CPU (every node of the fleet on one machine), not by its network: left out of the fit."""
WINDOW_START_S = 12.0  # after the target starts: discovery is over
WINDOW_END_MARGIN_S = 2.0


@dataclass(frozen=True)
class Configuration:
    name: str
    transport: str
    discovery_server: bool
    state_rate_hz: float
    recording: str
    fleet_state_rate_hz: float = 10.0
    fleet_summary_rate_hz: float = 0.0

    def describe(self) -> str:
        how = ('odometry + u* of every robot' if self.transport == 'odometry'
               else f'fleet state at {self.fleet_state_rate_hz:g} Hz')
        if self.fleet_summary_rate_hz:
            how += f' from the robots near, a {self.fleet_summary_rate_hz:g} Hz summary from the others'
        return (f"{how}; {'discovery server' if self.discovery_server else 'static peers'}; "
                f"convoy/state {'every tick' if not self.state_rate_hz else f'at {self.state_rate_hz:g} Hz'}; "
                f"{'recorded on each robot' if self.recording == 'per_robot' else 'recorded on the base station'}")


CONFIGURATIONS = {
    'default': Configuration('default', 'odometry', False, 0.0, 'central'),
    'wifi': Configuration('wifi', WIFI_SET_UP['neighbour_transport'], True, WIFI_SET_UP['state_rate_hz'], 'per_robot',
                          WIFI_SET_UP['fleet_state_rate_hz'], WIFI_SET_UP['fleet_summary_rate_hz']),
}


def scale_scenario(count: int, duration_s: float) -> Any:
    """``count`` unicycles on their standoff circle around a target that
    drives along x at 0.05 m/s: the convoy's steady state from the start,
    so that who is near whom does not change over the measured window."""
    from lttconvoy_ros.core.params import from_mapping
    from lttconvoy_ros.core.qp.standoff import standoff_radii
    from lttconvoy_ros.core.scenarios import scenario_from_dict

    params = {'dimension': 2, 'formulation': 'standoff', 'collision_radius': 1.5, 'sensing_radius': 4.4,
              'eta1': 2.0, 'eta2': 2.5, 'input_limit': 0.2, 'control_rate_hz': 20.0}
    radius, _ = standoff_radii(from_mapping(params), count)
    robots = [{'name': f'robot{k + 1}', 'model': 'unicycle',
               'position': [radius * math.cos(2 * math.pi * k / count), radius * math.sin(2 * math.pi * k / count)],
               'heading': 2 * math.pi * k / count + math.pi / 2} for k in range(count)]
    return scenario_from_dict({'name': f'scale_{count}', 'duration_s': duration_s, 'params': params,
                               'robots': robots,
                               'target': {'motion': 'line', 'start': [0.0, 0.0], 'velocity': [0.05, 0.0]}})


def _counters(index: int) -> tuple[int, int]:
    """(bytes, packets) host ``index`` has sent so far: its veth's bridge side
    received them (/proc/net/dev is this process's namespace's, /sys may not be)."""
    for line in Path('/proc/net/dev').read_text().splitlines():
        name, _, fields = line.partition(':')
        if name.strip() == f'lttv{index}':
            received = fields.split()
            return int(received[0]), int(received[1])
    raise FileNotFoundError(f'lttv{index}: no such interface in /proc/net/dev')


def scale_run(count: int, configuration: Configuration, duration_s: float, out: Path) -> dict[str, Any]:
    """One run of ``count`` robots on the test bed (must run network-isolated, as root)."""
    from lttconvoy_ros.fleet.runner import run_fleet
    from lttconvoy_ros.fleet.testbed import TestBed

    scenario = scale_scenario(count, duration_s)
    names = list(scenario.robot_names)
    hosts = ['infrastructure', *names]
    host_of = {'recorder': 'infrastructure', 'virtual_target': 'infrastructure'}
    for name in names:
        host_of[f'fake_{name}'] = host_of[f'convoy_{name}'] = name
    convoy = {'neighbour_transport': configuration.transport, 'state_rate_hz': configuration.state_rate_hz,
              'fleet_state_rate_hz': configuration.fleet_state_rate_hz,
              'fleet_summary_rate_hz': configuration.fleet_summary_rate_hz}
    snapshots: list[tuple[float, list[tuple[int, int]]]] = []

    def snapshot(fleet: Any) -> None:
        snapshots.append((time.time(), [_counters(k) for k in range(len(hosts))]))  # the recordings' clock

    end_s = duration_s - WINDOW_END_MARGIN_S
    output = out / f'{configuration.name}_{count}'
    with TestBed(hosts, discovery_server=configuration.discovery_server) as testbed:
        result = run_fleet(scenario, output, overwrite=True, progress=False,
                           overrides={f'convoy_{name}': convoy for name in names}, testbed=testbed,
                           host_of=host_of, events=[(WINDOW_START_S, snapshot), (end_s, snapshot)],
                           recording=configuration.recording)
    (start_s, first), (stop_s, last) = snapshots
    window_s = stop_s - start_s
    sent = np.array([[b - a for a, b in zip(before, after, strict=True)] for before, after in zip(first, last,
                                                                                                   strict=True)])
    rates = _command_rates(output, names, configuration.recording, start_s, stop_s)
    cpu = [result['cpu'][f'convoy_{name}']['cpu_fraction_of_run'] for name in names]
    return {'configuration': configuration.name, 'robots': count, 'window_s': window_s,
            'robot_bytes_per_s': float(sent[1:, 0].mean() / window_s),
            'robot_packets_per_s': float(sent[1:, 1].mean() / window_s),
            'each_robot_packets_per_s': (sent[1:, 1] / window_s).round(1).tolist(),
            'base_bytes_per_s': float(sent[0, 0] / window_s),
            'discovery_s': _discovery_s(output, names, configuration.recording, result['started_at_s']),
            'convoy_cpu_mean': float(np.mean(cpu)), 'convoy_cpu_max': float(np.max(cpu)),
            'control_rate_min_hz': min(rates), 'exit_codes': result['exit_codes'],
            'full_rate_mean': (_full_rate_mean(output, names, configuration.recording, start_s, stop_s)
                               if configuration.fleet_summary_rate_hz else float(count - 1)),
            'full_rate_ring': ring_full_rate(scenario) if configuration.fleet_summary_rate_hz else count - 1}


def _parts(output: Path, names: list[str], recording: str) -> dict[str, Path]:
    """Each robot's recording (per robot: its own; central: the one)."""
    return {name: output / name if recording == 'per_robot' else output for name in names}


def _command_rates(output: Path, names: list[str], recording: str, start_s: float, stop_s: float) -> list[float]:
    """Each robot's cmd_vel per second recorded between ``start_s`` and ``stop_s`` (wall time)."""
    from rosbags.rosbag2 import Reader

    rates = []
    for name, path in _parts(output, names, recording).items():
        with Reader(path) as reader:
            topic = [c for c in reader.connections if c.topic == f'/{name}/cmd_vel']
            received = sum(1 for _, t, _ in reader.messages(connections=topic) if start_s <= t * 1e-9 <= stop_s)
        rates.append(received / (stop_s - start_s))
    return rates


def _full_rate_mean(output: Path, names: list[str], recording: str, start_s: float, stop_s: float) -> float:
    """How many robots a node heard at the full rate, on average over the
    nodes' states between ``start_s`` and ``stop_s`` (wall time)."""
    from lttconvoy_ros.recording.reader import read_recording
    from lttconvoy_ros.recording.schema import DiagnosticKey, controller_state_topic

    counts = []
    for name, path in _parts(output, names, recording).items():
        for m in read_recording(path).topics[controller_state_topic(name)].messages:
            values = {kv.key: kv.value for kv in m.status[0].values}
            if DiagnosticKey.FULL_RATE in values and start_s <= m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 \
                    <= stop_s:
                counts.append(len([n for n in values[DiagnosticKey.FULL_RATE].split(',') if n]))
    return float(np.mean(counts)) if counts else math.nan


def ring_full_rate(scenario: Any) -> int:
    """How many others are within full-rate reach of a robot on the scenario's ring (the bases)."""
    from lttconvoy_ros.core.full_rate import DEFAULT_MARGIN_M, FullRateRange
    from lttconvoy_ros.core.vehicles import reference_offset

    params = scenario.params
    offset = reference_offset('unicycle', params.lookahead)
    reach = FullRateRange.for_fleet(params.sensing_radius, DEFAULT_MARGIN_M, offset)
    starts = np.array([robot.position[:2] for robot in scenario.robots])
    return int(np.sum(np.linalg.norm(starts[1:] - starts[0], axis=1) <= reach.reach_m))


def _discovery_s(output: Path, names: list[str], recording: str, started_at_s: dict[str, float]) -> float:
    """From the last convoy node's start to the first moment every convoy node was running (s)."""
    from lttconvoy_ros.recording.reader import read_recording
    from lttconvoy_ros.recording.schema import DiagnosticKey, controller_state_topic

    running = []
    for name, path in _parts(output, names, recording).items():
        entry = read_recording(path).topics[controller_state_topic(name)]
        first = next(m for m in entry.messages
                     if {kv.key: kv.value for kv in m.status[0].values}.get(DiagnosticKey.STATE) == 'running')
        running.append(first.header.stamp.sec + first.header.stamp.nanosec * 1e-9)
    return max(running) - max(started_at_s[f'convoy_{name}'] for name in names)


def fit(rows: list[dict[str, Any]], key: str, near: bool = False) -> tuple[tuple[float, ...], float]:
    """((a, b) of ``key`` ~ a + b (N - 1), or with ``near`` (a, b, c) of
    a + b (N - 1) + c k, k the row's ``full_rate_mean``; the worst relative
    error) by least squares over ``rows``."""
    columns = [np.ones(len(rows)), np.array([row['robots'] - 1 for row in rows], dtype=float)]
    if near:
        columns.append(np.array([row['full_rate_mean'] for row in rows]))
    design = np.stack(columns, axis=1)
    measured = np.array([row[key] for row in rows])
    coefficients = np.linalg.lstsq(design, measured, rcond=None)[0]
    worst = float(np.max(np.abs(design @ coefficients - measured) / measured))
    return tuple(float(c) for c in coefficients), worst


def _rate(coefficients: tuple[float, ...], count: int, near: int) -> float:
    return coefficients[0] + coefficients[1] * (count - 1) + (coefficients[2] * near if len(coefficients) > 2 else 0)


def model(rows: list[dict[str, Any]], near: bool = False) -> dict[str, Any]:
    """The fitted model of one configuration's runs (those that held the
    control rate) and what it gives for MODEL_COUNTS (``near``: k robots
    hear each one at the full rate, those within reach on the scenario's ring)."""
    rows = [row for row in rows if row['control_rate_min_hz'] >= HELD_RATE_HZ]
    bytes_fit, bytes_error = fit(rows, 'robot_bytes_per_s', near)
    packets_fit, packets_error = fit(rows, 'robot_packets_per_s', near)
    predicted = []
    for count in MODEL_COUNTS:
        k = ring_full_rate(scale_scenario(count, 1.0)) if near else count - 1
        robot_bytes, robot_packets = _rate(bytes_fit, count, k), _rate(packets_fit, count, k)
        predicted.append({'robots': count, 'full_rate': k, 'robot_bytes_per_s': robot_bytes,
                          'robot_packets_per_s': robot_packets,
                          'air_bytes_fraction': 2 * count * robot_bytes * 8 / AP_THROUGHPUT_BPS,
                          'air_frames_fraction': 2 * count * robot_packets / AP_FRAMES_PER_S})
    return {'bytes': (bytes_fit, bytes_error), 'packets': (packets_fit, packets_error), 'predicted': predicted}


def _formula(coefficients: tuple[float, ...], scale: float, unit: str, digits: int) -> str:
    a, b, *c = (value / scale for value in coefficients)
    return f'{a:.{digits}f} + {b:.{digits + 1}f} (N - 1)' + (f' + {c[0]:.{digits + 1}f} k' if c else '') + f' {unit}'


def markdown(rows: list[dict[str, Any]]) -> str:
    """The measured table, each configuration's model and its predictions."""
    lines = ['| configuration | N | per-robot send (kB/s) | per-robot packets/s | base station send (kB/s) '
             '| discovery (s) | convoy node CPU mean / max | slowest control rate (Hz) | heard at full rate, k |',
             '|---|---|---|---|---|---|---|---|---|']
    for row in rows:
        lines.append(f"| {row['configuration']} | {row['robots']} | {row['robot_bytes_per_s'] / 1e3:.1f} "
                     f"| {row['robot_packets_per_s']:.0f} | {row['base_bytes_per_s'] / 1e3:.1f} "
                     f"| {row['discovery_s']:.1f} | {100 * row['convoy_cpu_mean']:.1f} % / "
                     f"{100 * row['convoy_cpu_max']:.1f} % | {row['control_rate_min_hz']:.1f} "
                     f"| {row['full_rate_mean']:.2f} (circle: {row['full_rate_ring']}) |")
    for name, configuration in CONFIGURATIONS.items():
        chosen = [row for row in rows if row['configuration'] == name]
        held = [row for row in chosen if row['control_rate_min_hz'] >= HELD_RATE_HZ]
        near = configuration.fleet_summary_rate_hz > 0
        if len({row['robots'] for row in held}) < (3 if near else 2):
            continue
        left_out = sorted(row['robots'] for row in chosen if row not in held)
        fitted = model(chosen, near)
        (bytes_fit, error), (packets_fit, perror) = fitted['bytes'], fitted['packets']
        lines += ['', f'**{name}** ({configuration.describe()}): per-robot send = '
                      f'{_formula(bytes_fit, 1e3, "kB/s", 2)} (worst error against the runs {100 * error:.1f} %), '
                      f'{_formula(packets_fit, 1.0, "packets/s", 1)} (worst error {100 * perror:.1f} %)'
                      + ('; k: the robots that hear it at the full rate' if near else '')
                      + '; on the air 2 N times that.'
                      + (f' Left out of the fit: N = {left_out} (a node stepped below {HELD_RATE_HZ:g} Hz: the '
                         "bed's CPU, not its network, limited the run)." if left_out else ''), '',
                  '| N | k | per-robot send (kB/s) | per-robot packets/s | air time, bytes (of '
                  f'{AP_THROUGHPUT_BPS / 1e6:.0f} Mbit/s) | air time, frames (of {AP_FRAMES_PER_S:,.0f}/s) |',
                  '|---|---|---|---|---|---|']
        for p in fitted['predicted']:
            lines.append(f"| {p['robots']} | {p['full_rate']} | {p['robot_bytes_per_s'] / 1e3:.1f} "
                         f"| {p['robot_packets_per_s']:.0f} | {100 * p['air_bytes_fraction']:.1f} % "
                         f"| {100 * p['air_frames_fraction']:.0f} % |")
    return '\n'.join(lines)


def run_all(counts: list[int], configurations: list[str], duration_s: float, out: Path) -> list[dict[str, Any]]:
    rows = []
    for name in configurations:
        for count in counts:
            print(f'scale: {name}, {count} robots ...', file=sys.stderr, flush=True)
            rows.append(scale_run(count, CONFIGURATIONS[name], duration_s, out))
            row = rows[-1]
            print(f"  {row['robot_bytes_per_s'] / 1e3:.1f} kB/s per robot, {row['robot_packets_per_s']:.0f} "
                  f"packets/s, discovery {row['discovery_s']:.1f} s, slowest {row['control_rate_min_hz']:.1f} Hz",
                  file=sys.stderr, flush=True)
    return rows
