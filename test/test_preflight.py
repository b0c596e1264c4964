"""lttconvoy-preflight against simulated fleets over DDS, each failure
injected on a robot of its own (a robot with none passes), and its checks
on constructed observations (no ROS)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

import pytest
import yaml
from conftest import requires_isolation

from lttconvoy_ros.fleet.preflight import RobotPlan, RobotSeen, StreamSeen, fleet_plan, robot_verdict, stream_failures

BIN = Path(sys.executable).parent
ROBOTS = ['a', 'b', 'c', 'd', 'e', 'f']
FAULTS = {  # robot -> the injected failure, and what the preflight must say of it
    'b': "pose in frame(s) 'odom', the fleet's is 'map'",
    'c': "pose stamped 2.",                         # ... s ahead of this machine's clock
    'd': 'nothing but recorders subscribes to /d/cmd_vel',
    'e': 'no convoy_node in /e',
    'f': 'input_limit=0.15 (fleet 0.2)',
}


def fleet_file(folder: Path) -> Path:
    """A real fleet's parameter file: a '/**' block and per-robot blocks."""
    path = folder / 'fleet.yaml'
    path.write_text(yaml.safe_dump({
        '/**': {'ros__parameters': {'fleet': ROBOTS, 'world_frame': 'map', 'formulation': 'standoff',
                                    'collision_radius': 1.5, 'input_limit': 0.2}},
        '/f/convoy_node': {'ros__parameters': {'input_limit': 0.15}}}))
    return path


def bases_file(folder: Path) -> Path:
    """The simulated bases and target (not the fleet's file: its '/**' block is the convoy nodes')."""
    bases = {f'/{name}/fake_robot': {'ros__parameters': {'robot_name': name, 'initial_pose': [4.0 * k, 0.0, 0.0]}}
             for k, name in enumerate(ROBOTS)}
    bases['/b/fake_robot']['ros__parameters']['world_frame'] = 'odom'
    bases['/c/fake_robot']['ros__parameters']['clock_offset_s'] = 2.0
    bases['/virtual_target'] = {'ros__parameters': {'motion': 'static', 'start': [10.0, 5.0, 0.0]}}
    path = folder / 'bases.yaml'
    path.write_text(yaml.safe_dump(bases))
    return path


class Processes:
    def __init__(self, folder: Path, env: dict[str, str]) -> None:
        self.folder, self.env, self.running = folder, env, []

    def start(self, program: str, *ros_args: str, banner: str = '') -> None:
        log = self.folder / f'{program}_{len(self.running)}.log'
        handle = open(log, 'wb')
        process = subprocess.Popen([str(BIN / program), '--ros-args', *ros_args], stdout=handle,
                                   stderr=subprocess.STDOUT, env=self.env)
        self.running.append((process, handle, log, banner))

    def wait_started(self, timeout_s: float = 90.0) -> None:
        deadline = time.monotonic() + timeout_s
        for process, _, log, banner in self.running:
            while banner not in log.read_text(errors='replace'):
                assert process.poll() is None, log.read_text()
                assert time.monotonic() < deadline, f'{log.name}: no {banner!r}: {log.read_text()}'
                time.sleep(0.1)

    def stop(self) -> None:
        for process, _, _, _ in self.running:
            if process.poll() is None:
                process.send_signal(signal.SIGTERM)
        for process, handle, _, _ in self.running:
            try:
                process.wait(timeout=15)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
            handle.close()


@contextmanager
def processes(folder: Path, **env: str) -> Iterator[Processes]:
    running = Processes(folder, dict(os.environ, PYTHONUNBUFFERED='1', **env))
    try:
        yield running
    finally:
        running.stop()


def preflight(*args: str, **env: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(BIN / 'lttconvoy-preflight'), *args, '--listen', '4'], capture_output=True, text=True,
                          timeout=120, env=dict(os.environ, **env))


def rows(output: str) -> dict[str, str]:
    """name -> its table line."""
    table = output.split('\n\n')[0].splitlines()[2:]
    return {line.split()[0]: line for line in table}


def fixes(output: str) -> dict[str, str]:
    """name -> every fix said for it, joined."""
    said: dict[str, str] = {}
    for line in output.split('to fix:\n')[-1].splitlines() if 'to fix:' in output else []:
        name, _, text = line.strip().partition(': ')
        said[name] = said.get(name, '') + text + ' | '
    return said


@requires_isolation
def test_every_injected_failure_is_found_on_its_robot_and_a_sound_robot_passes(tmp_path):
    fleet, bases = fleet_file(tmp_path), bases_file(tmp_path)
    with processes(tmp_path) as fleet_nodes:
        for name in ROBOTS:
            remap = ['-r', 'cmd_vel:=cmd_vel_elsewhere'] if name == 'd' else []   # a driver listening elsewhere
            fleet_nodes.start('fake_robot', '-r', f'__ns:=/{name}', '--params-file', str(bases), *remap,
                              banner=f'fake_robot {name}')
            if name != 'e':
                fleet_nodes.start('convoy_node', '-r', f'__ns:=/{name}', '--params-file', str(fleet),
                                  banner='convoy_node for')
        # A recorder of d's topics subscribes to its cmd_vel too: it is no driver.
        fleet_nodes.start('recorder', '-p', f'output:={tmp_path / "bag"}', '-p', 'fleet:=[d]', banner='recording')
        fleet_nodes.wait_started()
        before_target = preflight(str(fleet))
        assert before_target.returncode == 1, before_target.stdout + before_target.stderr
        assert 'no target pose on /target/pose' in fixes(before_target.stdout)['target']
        fleet_nodes.start('virtual_target', '--params-file', str(bases), banner='virtual_target:')
        fleet_nodes.wait_started()
        done = preflight(str(fleet))
        sound = preflight(str(fleet), '--robots', 'a')
    assert done.returncode == 1, done.stdout + done.stderr
    table, said = rows(done.stdout), fixes(done.stdout)
    assert set(table) >= {*ROBOTS, 'target'}, done.stdout
    assert table['a'].endswith('ok') and table['target'].endswith('ok'), done.stdout
    assert 'a' not in said and 'target' not in said, done.stdout
    for robot, failure in FAULTS.items():
        assert table[robot].endswith('FAIL'), (robot, done.stdout)
        assert failure in said.get(robot, ''), (robot, done.stdout)
        # Each failure is its robot's only: nothing leaks onto the others.
        assert not [r for r in FAULTS if r != robot and failure in said.get(r, '')], (robot, done.stdout)
    assert '/d/fake_robot' not in table['d'] and 'none' in table['d'], done.stdout
    assert '/a/fake_robot' in table['a'], done.stdout
    assert sound.returncode == 0 and 'ready: enable the fleet' in sound.stdout, sound.stdout + sound.stderr


@requires_isolation
def test_the_discovery_server_is_checked_and_the_fleet_is_seen_through_it(tmp_path):
    port = 11871
    fleet = fleet_file(tmp_path)
    fleet.write_text(yaml.safe_dump({'/**': {'ros__parameters': {'fleet': ['a'], 'world_frame': 'map'}}}))
    bases = bases_file(tmp_path)
    server = f'127.0.0.1:{port}'
    with processes(tmp_path, ROS_DISCOVERY_SERVER=server) as nodes:
        nodes.running.append((subprocess.Popen([str(BIN / 'discovery_server'), '-i', '0', '-l', '127.0.0.1', '-p',
                                                str(port)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL),
                              open(os.devnull, 'wb'), Path(os.devnull), ''))
        nodes.start('fake_robot', '-r', '__ns:=/a', '--params-file', str(bases), banner='fake_robot a')
        nodes.start('convoy_node', '-r', '__ns:=/a', '--params-file', str(fleet), banner='convoy_node for')
        nodes.start('virtual_target', '--params-file', str(bases), banner='virtual_target:')
        nodes.wait_started()
        through = preflight(str(fleet), ROS_DISCOVERY_SERVER=server)
        elsewhere = preflight(str(fleet), ROS_DISCOVERY_SERVER=f'127.0.0.1:{port + 1}')
    assert through.returncode == 0, through.stdout + through.stderr
    assert rows(through.stdout)['discovery'].endswith('ok') and '/a/fake_robot' in rows(through.stdout)['a']
    assert elsewhere.returncode == 1
    assert f'nothing listens at 127.0.0.1:{port + 1}' in fixes(elsewhere.stdout)['discovery server']


def test_a_bad_file_or_robot_is_refused_in_one_line(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**:\n  ros__parameters: {collision_radius: 1.5}\n')
    done = subprocess.run([str(BIN / 'lttconvoy-preflight'), str(bad)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and 'names no fleet' in done.stderr and 'Traceback' not in done.stderr
    good = fleet_file(tmp_path)
    done = subprocess.run([str(BIN / 'lttconvoy-preflight'), str(good), '--robots', 'zz'], capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 2 and "--robots zz: not in the file's fleet" in done.stderr


def test_the_fleet_plan_reads_flat_nested_and_simulated_layouts(tmp_path):
    nested = tmp_path / 'nested.yaml'
    nested.write_text(yaml.safe_dump({'lab': {'hunter1': {'convoy_node': {'ros__parameters': {
        'fleet': ['hunter1', 'scout2'], 'collision_radius': 1.2}}}, 'scout2': {'convoy_node': {
            'ros__parameters': {'fleet': ['hunter1', 'scout2']}}}}}))
    plan = fleet_plan(nested)
    assert plan.fleet_namespace == '/lab' and [r.namespace for r in plan.robots] == ['/lab/hunter1', '/lab/scout2']
    assert plan.robots[0].parameters['collision_radius'] == 1.2 and 'collision_radius' not in plan.robots[1].parameters
    flat = fleet_plan(fleet_file(tmp_path))
    assert [r.namespace for r in flat.robots] == [f'/{name}' for name in ROBOTS] and flat.fleet_namespace == ''
    assert flat.robots[5].parameters['input_limit'] == 0.15 and flat.robots[0].parameters['input_limit'] == 0.2
    from lttconvoy_ros.core.scenarios import load_builtin
    from lttconvoy_ros.fleet.runner import node_parameters, write_parameter_file
    scenario = load_builtin('paper_2d_case1')
    simulated = tmp_path / 'sim.yaml'
    write_parameter_file(simulated, node_parameters(scenario, tmp_path / 'out'), scenario.robot_names)
    plan = fleet_plan(simulated)
    assert [r.name for r in plan.robots] == list(scenario.robot_names)
    assert all(r.parameters['robot_name'] == r.name for r in plan.robots)


def stream(stamps: list[float], received: list[float], frame: str = 'map', publishers: int = 1) -> StreamSeen:
    seen = StreamSeen('/x/odom', publishers=publishers)
    for stamp, at in zip(stamps, received, strict=True):
        seen.add(stamp, at, frame)
    return seen


@pytest.mark.parametrize('seen,failure', [
    (StreamSeen('/x/odom'), 'no pose on /x/odom'),
    (stream([0.0, 1.0, 2.0], [0.01, 1.01, 2.01]), 'slower than one per timeout'),
    (stream([k * 0.1 for k in range(20)], [k * 0.1 + 0.9 for k in range(20)]), '0.90 s old when it arrives'),
    (stream([k * 0.1 for k in range(20)], [k * 0.1 + 0.01 for k in range(20)], publishers=2), '2 publishers'),
])
def test_each_stream_rule(seen, failure):
    _, failures = stream_failures(seen, 3.0, 'map', 0.5, 0.5, 'pose')
    assert len(failures) == 1 and failure in failures[0], failures


def test_a_sound_stream_and_robot_pass_and_the_file_value_is_checked_too():
    seen = stream([k * 0.1 for k in range(30)], [k * 0.1 + 0.01 for k in range(30)])
    columns, failures = stream_failures(seen, 3.0, 'map', 0.5, 0.5, 'pose')
    assert failures == [] and columns['rate'] == '10.0 Hz' and columns['clock'] == '-0.010 s'
    robot = RobotPlan('a', '/a', {'collision_radius': 1.5, 'odom_timeout_s': 0.5})
    defaults = {'world_frame': 'map', 'odom_timeout_s': 0.5, 'future_tolerance_s': 0.5}
    good = RobotSeen(seen, '/a/convoy_node', {'collision_radius': 1.5}, '/a/cmd_vel', ['/a/driver'])
    assert robot_verdict(robot, good, {'collision_radius': 1.5}, defaults, 3.0).ok
    # The fleet agrees on 1.2 (so this node is the fleet's), but the file gave it 1.5: a restart is due.
    stale = RobotSeen(seen, '/a/convoy_node', {'collision_radius': 1.2}, '/a/cmd_vel', ['/a/driver'])
    verdict = robot_verdict(robot, stale, {}, defaults, 3.0)
    assert not verdict.ok and 'collision_radius=1.2 (file 1.5)' in verdict.failures[0]
