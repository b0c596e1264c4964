"""Two robots started as a robot owner would (``ros2 run`` per node, each
robot's nodes in its own nested namespace, one parameter file): nothing
moves until the fleet is enabled; then they convoy, bodies r apart."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import dds_test

pytestmark = dds_test
rclpy = pytest.importorskip('rclpy', reason='rclpy is installed by scripts/setup')

from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.qos import qos_profile_sensor_data  # noqa: E402
from ros_harness import Ros, wait_for  # noqa: E402
from std_msgs.msg import Bool  # noqa: E402

from lttconvoy_ros.fleet import status  # noqa: E402
from lttconvoy_ros.nodes.convoy_io import ENABLE_QOS  # noqa: E402

BIN = Path(sys.executable).parent
STARTS = {'r1': (0.0, -2.0, 0.0), 'r2': (0.5, 2.0, 0.0)}
PARAMS = f"""
/**/convoy_node:
  ros__parameters:
    fleet: [r1, r2]
    sensing_radius: 4.4
    formulation: standoff
    input_limit: 0.2
/lab/r1/fake_robot:
  ros__parameters: {{initial_pose: {list(STARTS['r1'])}, rate_hz: 20.0}}
/lab/r2/fake_robot:
  ros__parameters: {{initial_pose: {list(STARTS['r2'])}, rate_hz: 20.0}}
/virtual_target:
  ros__parameters: {{motion: line, start: [3.0, 0.0, 0.0], velocity: [0.05, 0.0, 0.0], topic: /lab/target/pose}}
"""


class Processes:
    """Console scripts started as ``ros2 run`` would, each with a log; stopped with SIGINT."""

    def __init__(self, folder: Path, params: Path) -> None:
        self.folder, self.params = folder, params
        self.started: list[tuple[subprocess.Popen, Path]] = []

    def start(self, program: str, *ros_args: str) -> None:
        log = self.folder / f'{program}_{len(self.started)}.log'
        with open(log, 'wb') as handle:
            process = subprocess.Popen([str(BIN / program), '--ros-args', *ros_args, '--params-file', str(self.params)],
                                       stdout=handle, stderr=subprocess.STDOUT,
                                       env=dict(os.environ, PYTHONUNBUFFERED='1'))
        self.started.append((process, log))

    def alive(self) -> bool:
        return all(process.poll() is None for process, _ in self.started)

    def stop(self) -> list[str]:
        """SIGINT to every process; the logs of those that did not end cleanly."""
        for process, _ in self.started:
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
        bad = []
        for process, log in self.started:
            try:
                code = process.wait(timeout=15)
            except subprocess.TimeoutExpired:
                process.kill()
                code = process.wait()
            if not status.clean_end(code):
                bad.append(log.read_text()[-2000:])
        return bad


def moved(track: list[tuple[float, float]], start: tuple[float, float, float]) -> float:
    return max((math.hypot(x - start[0], y - start[1]) for x, y in track), default=0.0)


def test_a_namespaced_two_robot_fleet_holds_until_enabled_then_convoys(tmp_path):
    params = tmp_path / 'fleet.yaml'
    params.write_text(PARAMS)
    processes = Processes(tmp_path, params)
    ros = Ros()
    poses: dict[str, list[tuple[float, float]]] = {name: [] for name in STARTS}
    try:
        for name in STARTS:
            ros.probe.create_subscription(Odometry, f'/lab/{name}/ground_truth',
                                          lambda m, name=name: poses[name].append(
                                              (m.pose.pose.position.x, m.pose.pose.position.y)),
                                          qos_profile_sensor_data)
        processes.start('virtual_target')
        for name in STARTS:
            processes.start('fake_robot', '-r', f'__ns:=/lab/{name}')
            processes.start('convoy_node', '-r', f'__ns:=/lab/{name}')
        wait_for(lambda: all(len(p) > 20 for p in poses.values()), 30.0, 'both bases publishing')
        # Held: 4 s with every node up and no enable, and no base moved.
        time.sleep(4.0)
        assert processes.alive(), 'a node exited'
        for name, start in STARTS.items():
            assert moved(poses[name], start) < 1e-6, f'{name} moved before the enable'
        ros.probe.create_publisher(Bool, '/lab/convoy/enable', ENABLE_QOS).publish(Bool(data=True))
        wait_for(lambda: all(moved(poses[n], s) > 0.3 for n, s in STARTS.items()), 40.0, 'both robots under way')
        time.sleep(5.0)
        count = min(len(p) for p in poses.values())
        pairs = zip(poses['r1'][:count], poses['r2'][:count], strict=True)
        closest = min(math.hypot(a[0] - b[0], a[1] - b[1]) for a, b in pairs)
        assert closest >= 1.5 - 0.015, closest
    finally:
        bad = processes.stop()
        ros.close()
    assert not bad, bad
