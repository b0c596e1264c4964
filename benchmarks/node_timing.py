"""The machine a benchmark ran on, and the convoy nodes' timing over DDS."""

from __future__ import annotations

import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from lttconvoy_ros.recording import schema
from lttconvoy_ros.recording.reader import read_recording
from lttconvoy_ros.recording.schema import DiagnosticKey, stamp_ns


def fleet_timing(duration_s: float) -> dict[str, Any]:
    """Six convoy nodes at 20 Hz over real DDS (network-isolated): per-tick
    compute time and odometry-receive -> cmd_vel-out latency from the
    recording's diagnostics, CPU per node from /proc."""

    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / 'run'
        command = [str(Path(sys.executable).parent / 'lttconvoy-fleet'), '--scenario', 'fleet_2d_n6',
                   '--duration', str(duration_s), '--out', str(out), '--no-progress', '--no-report', '--json']
        with LatencyProbe('robot1') as probe:
            done = subprocess.run(command, capture_output=True, text=True, timeout=duration_s + 180)
        if done.returncode != 0:
            return {'error': done.stderr[-2000:]}
        wire = command_latencies_ms(probe.odometry_ns, probe.command_ns)
        run = json.loads(done.stdout.strip().splitlines()[-1])
        recording = read_recording(out)
        ticks, latency = [], []
        stamps: dict[str, list[float]] = {}
        states = schema.controller_state_topics(recording.topics)
        for message in (m for topic in states for m in recording.topics[topic].messages):
            for status in message.status:
                values = {kv.key: kv.value for kv in status.values}
                if DiagnosticKey.TICK_US in values:
                    ticks.append(float(values[DiagnosticKey.TICK_US]))
                    latency.append(float(values[DiagnosticKey.ODOM_TO_CMD_MS]))
                    stamps.setdefault(status.name, []).append(stamp_ns(message.header.stamp) * 1e-9)
    # Steps per second of each node while it was running (first to last step).
    rates = [(len(t) - 1) / (max(t) - min(t)) for t in stamps.values() if len(t) > 1 and max(t) > min(t)]
    convoy_cpu = [v['cpu_fraction_of_run'] for k, v in run['cpu'].items() if k.startswith('convoy_')]
    return {'nodes': len(convoy_cpu), 'duration_s': duration_s, 'ticks': len(ticks),
            'tick_compute_p50_ms': float(np.percentile(ticks, 50)) / 1e3,
            'tick_compute_p99_ms': float(np.percentile(ticks, 99)) / 1e3,
            'odom_to_cmd_p50_ms': float(np.percentile(latency, 50)),
            'odom_to_cmd_p99_ms': float(np.percentile(latency, 99)),
            'probe_commands': len(wire),
            'probe_p50_ms': float(np.percentile(wire, 50)) if len(wire) else math.nan,
            'probe_p99_ms': float(np.percentile(wire, 99)) if len(wire) else math.nan,
            'step_rate_hz_min': float(min(rates)) if rates else math.nan,
            'cpu_per_convoy_node_mean': float(np.mean(convoy_cpu)),
            'cpu_per_convoy_node_max': float(np.max(convoy_cpu))}


def command_latencies_ms(odometry_ns: list[int], command_ns: list[int]) -> np.ndarray:
    """Milliseconds from each command's arrival back to the last odometry
    sent before it (``odometry_ns``: when each left its publisher; both on
    one clock); commands before the first odometry are left out."""
    odometry, commands = np.sort(np.asarray(odometry_ns, dtype=np.int64)), np.asarray(command_ns, dtype=np.int64)
    before = np.searchsorted(odometry, commands, side='right') - 1
    kept = before >= 0
    return (commands[kept] - odometry[before[kept]]) * 1e-6


class LatencyProbe:
    """A node of its own that keeps the stamp of every odometry message of
    one robot (its publisher stamps it as it sends it, with the system
    clock) and the arrival time of every cmd_vel (the same clock): from the
    odometry leaving its publisher to the command arriving, both transports,
    the queueing and the tick included. Spins in a thread while the fleet
    runs."""

    def __init__(self, robot: str, arrival: bool = False) -> None:
        """``arrival``: time each odometry message when it arrives at the
        probe's subscription instead of by its stamp."""
        self.robot = robot
        self.arrival = arrival
        self.odometry_ns: list[int] = []
        self.command_ns: list[int] = []

    def __enter__(self) -> 'LatencyProbe':
        import threading

        import rclpy
        from geometry_msgs.msg import Twist
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import qos_profile_sensor_data

        from lttconvoy_ros.nodes.convoy_io import COMMAND_QOS

        self._context = rclpy.Context()
        rclpy.init(context=self._context)
        self._node = rclpy.create_node('lttconvoy_latency_probe', context=self._context)
        self._node.create_subscription(Odometry, schema.odom_topic(self.robot),
                                       lambda msg: self.odometry_ns.append(
                                           time.time_ns() if self.arrival else schema.stamp_ns(msg.header.stamp)),
                                       qos_profile_sensor_data)
        self._node.create_subscription(Twist, schema.cmd_vel_topic(self.robot),
                                       lambda _: self.command_ns.append(time.time_ns()), COMMAND_QOS)
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self._node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()
        return self

    def _spin(self) -> None:
        from rclpy.executors import ExternalShutdownException
        try:
            self._executor.spin()
        except ExternalShutdownException:
            pass

    def __exit__(self, *_: object) -> None:
        import rclpy
        rclpy.shutdown(context=self._context)
        self._thread.join(timeout=5.0)
        self._node.destroy_node()


def machine_note() -> dict[str, str]:
    cpu = ''
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                cpu = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass
    import os

    import osqp
    return {'cpu': cpu, 'cores': str(os.cpu_count()), 'python': platform.python_version(),
            'numpy': np.__version__, 'osqp': osqp.__version__, 'daqp': _version('daqp'),
            'platform': platform.platform()}


def _version(package: str) -> str:
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version(package)
    except PackageNotFoundError:
        return 'not installed'


# What a node must import whatever the package does, those of these it uses:
# numpy, rclpy with its executors, and the message modules (its import's floor).
IMPORT_FLOOR = ('numpy', 'rclpy', 'rclpy.node', 'rclpy.executors', 'rclpy.experimental', 'builtin_interfaces.msg',
                'diagnostic_msgs.msg', 'geometry_msgs.msg', 'nav_msgs.msg', 'rcl_interfaces.msg', 'sensor_msgs.msg',
                'std_msgs.msg', 'visualization_msgs.msg')
FLOOR_SUFFIX = ': its numpy, rclpy and message modules alone'


def import_times(repeats: int = 5) -> dict[str, float]:
    """Seconds to import each node's module in a fresh interpreter (median
    of ``repeats``; the interpreter's own start is not counted), with the
    modules' bytecode cached as on a robot after the first start (an
    environment that forbids writing it, PYTHONDONTWRITEBYTECODE, would time
    the compiler on every start instead: a warm-up import writes it); after
    each, under its name + FLOOR_SUFFIX, the same for the modules of
    IMPORT_FLOOR that it imports, alone."""
    env = {name: value for name, value in os.environ.items() if name != 'PYTHONDONTWRITEBYTECODE'}
    out = {}
    for module in ('lttconvoy_ros.nodes.convoy_node', 'lttconvoy_ros.nodes.fake_robot',
                   'lttconvoy_ros.nodes.virtual_target'):
        warm_up = f'import sys, {module}; print(",".join(m for m in {IMPORT_FLOOR!r} if m in sys.modules))'
        floor = subprocess.run([sys.executable, '-c', warm_up], env=env, capture_output=True, text=True,
                               check=True).stdout.strip()
        for name, modules in ((module, module), (module + FLOOR_SUFFIX, floor)):
            probe = f'import time; t = time.perf_counter(); import {modules}; print(time.perf_counter() - t)'
            seconds = [float(subprocess.run([sys.executable, '-c', probe], capture_output=True, text=True, env=env,
                                            check=True).stdout) for _ in range(repeats)]
            out[name] = float(np.median(seconds))
    return out
