"""The package as ROS users install it: colcon build, and the executables
where ``ros2 run`` looks; every console script stops cleanly on SIGINT."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import requires_isolation

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
EXECUTABLES = ['convoy_node', 'fake_robot', 'virtual_target', 'recorder', 'link_relay', 'discovery_server',
               'lttconvoy-sim', 'lttconvoy-fleet', 'lttconvoy-faults', 'lttconvoy-preflight']


def source_tree(destination: Path) -> None:
    """The committed files (or, without git, the tree minus build products)."""
    listed = subprocess.run(['git', 'ls-files'], cwd=ROOT, capture_output=True, text=True)
    if listed.returncode == 0 and listed.stdout.strip():
        for name in listed.stdout.split('\n'):
            if name and (ROOT / name).is_file():
                (destination / name).parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(ROOT / name, destination / name)
    else:
        shutil.copytree(ROOT, destination, ignore=shutil.ignore_patterns('.venv', 'build', 'install', 'log', '.git'))


@pytest.fixture(scope='module')
def workspace(tmp_path_factory):
    ws = tmp_path_factory.mktemp('colcon_ws')
    source_tree(ws / 'src' / 'lttconvoy_ros')
    done = subprocess.run([str(BIN / 'colcon'), 'build', '--event-handlers', 'console_direct-'],
                          cwd=ws, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return ws


def test_colcon_build_lays_out_what_ros2_run_finds(workspace):
    lib = workspace / 'install' / 'lttconvoy_ros' / 'lib' / 'lttconvoy_ros'
    for name in EXECUTABLES:
        assert os.access(lib / name, os.X_OK), f'{name} missing from {lib}'
    share = workspace / 'install' / 'lttconvoy_ros' / 'share'
    assert (share / 'lttconvoy_ros' / 'package.xml').exists()
    assert (share / 'ament_index' / 'resource_index' / 'packages' / 'lttconvoy_ros').exists()
    assert (share / 'lttconvoy_ros' / 'config' / 'real_fleet_example.yaml').exists()
    assert (share / 'lttconvoy_ros' / 'config' / 'sros2_policy_robot1.xml').exists()
    for view in ('lttconvoy.rviz', 'lttconvoy_foxglove_layout.json'):
        assert (share / 'lttconvoy_ros' / 'config' / view).exists(), view
    for launch_file in ('robot.launch.py', 'sim_fleet.launch.py', 'base_station.launch.py'):
        assert (share / 'lttconvoy_ros' / 'launch' / launch_file).exists(), launch_file
    assert (share / 'lttconvoy_ros' / 'rosdep' / 'lttconvoy.yaml').exists()


def test_the_timing_benchmarks_stay_in_the_checkout(workspace):
    """benchmarks/ runs from the checkout (scripts/bench): robots get none of it."""
    python = f'python{sys.version_info.major}.{sys.version_info.minor}'
    site = workspace / 'install' / 'lttconvoy_ros' / 'lib' / python / 'site-packages'
    modules = {path.relative_to(site).as_posix() for path in site.rglob('*.py')}
    assert any(name.startswith('lttconvoy_ros/core/') for name in modules)
    assert not [name for name in modules if name.startswith('benchmarks/') or 'bench' in name.rsplit('/', 1)[-1]]
    lib = workspace / 'install' / 'lttconvoy_ros' / 'lib' / 'lttconvoy_ros'
    assert not [path.name for path in lib.iterdir() if 'bench' in path.name or 'scale' in path.name]


def installed_env(workspace: Path) -> dict[str, str]:
    python = f'python{sys.version_info.major}.{sys.version_info.minor}'
    site = workspace / 'install' / 'lttconvoy_ros' / 'lib' / python / 'site-packages'
    return dict(os.environ, PYTHONPATH=str(site), PYTHONUNBUFFERED='1')


def test_installed_package_is_the_one_imported(workspace):
    env = installed_env(workspace)
    done = subprocess.run([sys.executable, '-c', 'import lttconvoy_ros, lttconvoy_ros.core.scenarios as s; '
                           'from lttconvoy_ros.experiments.batch import all_cases; '
                           'print(lttconvoy_ros.__file__); print(len(s.builtin_names())); print(len(all_cases()))'],
                          capture_output=True, text=True, env=env, timeout=60, cwd=workspace)
    path, count, cases = done.stdout.split()
    # The scenarios and the batch's suite files are installed with the package.
    assert str(workspace / 'install') in path and int(count) >= 10 and int(cases) > 100


@requires_isolation
@pytest.mark.dds
@pytest.mark.parametrize('program,args,banner', [
    ('convoy_node', ['-r', '__ns:=/a', '-p', 'fleet:=[a, b]'], 'convoy_node for'),
    ('recorder', ['-p', 'fleet:=[a]'], 'recording'),
    ('link_relay', ['-p', 'topics:=[/a/odom]', '-p', 'types:=[nav_msgs/msg/Odometry]'], 'link_relay: 1 topics'),
    ('fake_robot', ['-p', 'robot_name:=a'], 'fake_robot a'),
    ('virtual_target', [], 'virtual_target:'),
    # The Fast DDS server's own arguments; launch would add --ros-args after them.
    ('discovery_server', ['-i', '0', '-l', '127.0.0.1', '-p', '11851'], 'Server is running'),
])
def test_installed_executables_run_and_stop_on_sigint(workspace, tmp_path, program, args, banner):
    lib = workspace / 'install' / 'lttconvoy_ros' / 'lib' / 'lttconvoy_ros'
    if program == 'recorder':
        args = args + ['-p', f'output:={tmp_path / "bag"}']
    command = [str(lib / program), '--ros-args', *args]
    if program == 'discovery_server':
        command = [str(lib / program), *args, '--ros-args', '-r', '__node:=discovery_server']
    log = tmp_path / 'log.txt'
    with open(log, 'wb') as handle:
        process = subprocess.Popen(command, stdout=handle,
                                   stderr=subprocess.STDOUT, env=installed_env(workspace))
        wait_for_text(log, banner, process)
        process.send_signal(signal.SIGINT)
        assert process.wait(timeout=15) == 0, log.read_text()


def wait_for_text(log: Path, text: str, process: subprocess.Popen, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while text not in log.read_text(errors='replace'):
        assert process.poll() is None, log.read_text()
        assert time.monotonic() < deadline, f'no {text!r} within {timeout_s} s: {log.read_text()}'
        time.sleep(0.05)


def test_lttconvoy_sim_stops_cleanly_on_sigint(tmp_path):
    log = tmp_path / 'log.txt'
    with open(log, 'wb') as handle:
        # A long run with a progress bar (shown after 2 s).
        process = subprocess.Popen([str(BIN / 'lttconvoy-sim'), '--scenario', 'paper_3d_circle_a', '--duration', '400'],
                                   stdout=handle, stderr=subprocess.STDOUT, env=dict(os.environ, PYTHONUNBUFFERED='1'))
        wait_for_text(log, 'paper_3d_circle_a:', process)
        process.send_signal(signal.SIGINT)
        assert process.wait(timeout=15) == 130
    text = log.read_text()
    assert 'interrupted' in text and 'Traceback' not in text


@requires_isolation
@pytest.mark.dds
def test_lttconvoy_fleet_stops_in_order_on_sigint_and_keeps_the_recording(tmp_path):
    out = tmp_path / 'run'
    log = tmp_path / 'log.txt'
    with open(log, 'wb') as handle:
        process = subprocess.Popen([str(BIN / 'lttconvoy-fleet'), '--scenario', 'demo_2d', '--duration', '120',
                                    '--out', str(out), '--no-progress'], stdout=handle, stderr=subprocess.STDOUT,
                                   env=dict(os.environ, PYTHONUNBUFFERED='1'))
        convoy_log = tmp_path / 'run_logs' / 'convoy_robot1.log'
        deadline = time.monotonic() + 60
        while not (convoy_log.exists() and 'convoying' in convoy_log.read_text(errors='replace')):
            assert process.poll() is None, log.read_text()
            assert time.monotonic() < deadline, log.read_text()
            time.sleep(0.1)
        time.sleep(2.0)  # let the fleet move a little before the interrupt (not a synchronisation wait)
        process.send_signal(signal.SIGINT)
        assert process.wait(timeout=90) == 0, log.read_text()
    text = log.read_text()
    assert 'interrupted' in text and 'Traceback' not in text
    assert (out / 'metadata.yaml').exists()
    assert 'sent a last zero command' in convoy_log.read_text()
