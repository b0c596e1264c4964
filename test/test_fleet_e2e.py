"""End to end over real DDS: 3 fake unicycles + 3 convoy nodes + target + recorder,
as separate processes (the installed console scripts, as ``ros2 run`` runs them).

Runs inside the network namespace that scripts/test creates.
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import dds_test
from rosbags.rosbag2 import Reader

from lttconvoy_ros.analysis.replay import evaluate_run, load_run, safety_events
from lttconvoy_ros.core.vehicles import HUNTER_1
from lttconvoy_ros.fleet import status
from lttconvoy_ros.recording.schema import TYPESTORE, DiagnosticKey, NodeState

pytestmark = dds_test

BIN = Path(sys.executable).parent


def state_values(out, robot):
    """The key-values of every per-tick state report of ``robot``'s convoy node in the recording."""
    with Reader(out) as reader:
        state = [c for c in reader.connections if c.topic == f'/{robot}/convoy/state']
        reports = [TYPESTORE.deserialize_cdr(raw, c.msgtype) for c, _, raw in reader.messages(connections=state)]
    return [{kv.key: kv.value for kv in status.values} for report in reports for status in report.status]


def commands(out, robot):
    """(v m/s, omega rad/s) of every cmd_vel of ``robot`` in the recording."""
    with Reader(out) as reader:
        cmd = [c for c in reader.connections if c.topic == f'/{robot}/cmd_vel']
        values = [TYPESTORE.deserialize_cdr(raw, c.msgtype) for c, _, raw in reader.messages(connections=cmd)]
    return np.array([[m.linear.x, m.angular.z] for m in values])


def test_fleet_of_three_convoys_the_target_safely(tmp_path):
    out = tmp_path / 'run'
    done = subprocess.run([str(BIN / 'lttconvoy-fleet'), '--scenario', 'demo_2d', '--duration', '30',
                           '--out', str(out), '--no-progress', '--json'],
                          capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stderr[-3000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert all(status.clean_end(code) for code in result['exit_codes'].values()), result['exit_codes']
    run = load_run(out)
    assert run.scenario_source == 'stored in the recording' and run.scenario.name == 'demo_2d'
    assert run.robots == ['robot1', 'robot2', 'robot3']
    assert run.times[-1] > 20.0
    evaluation = evaluate_run(run)
    # Safety: never closer than r minus the discrete-time tolerance; inputs in the box; no NaN.
    assert evaluation.min_inter_robot_distance >= 1.5 - 0.01
    assert run.max_input_inf_norm() is not None and run.max_input_inf_norm() <= 0.2 + 1e-9
    assert np.all(np.isfinite(run.centres)) and np.all(np.isfinite(run.desired_on_grid()))
    # The fleet stays with the moving target: every robot ends within 1.5 r of
    # it. (How close the centroid comes is an accuracy figure, for the docs.)
    assert np.all(np.linalg.norm(run.centres[-1] - run.target[-1], axis=1) < 1.5 * 1.5)
    assert Path(result['plot']).stat().st_size > 10_000
    # The recording's commands are all finite and inside the vehicle limits.
    speeds = np.vstack([commands(out, robot) for robot in run.robots])
    assert len(speeds) > 3 * 20 * 20
    assert np.all(np.isfinite(speeds)) and np.abs(speeds[:, 0]).max() <= 1.5 and np.abs(speeds[:, 1]).max() <= 2.0


def test_a_mixed_fleet_inside_walls_keeps_its_bodies_apart_and_the_hunter_inside_its_turning_limit(tmp_path):
    """The paper's fleet (a car-like Hunter and two Scouts) in its 5 m x 5 m
    arena, standoff formulation, on the real nodes: what must hold on any
    machine, from the recording's ground truth and commands."""
    out = tmp_path / 'run'
    done = subprocess.run([str(BIN / 'lttconvoy-fleet'), '--scenario', 'paper_2d_case1', '--formulation', 'standoff',
                           '--duration', '20', '--out', str(out), '--no-progress', '--no-report', '--json'],
                          capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stderr[-3000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert all(status.clean_end(code) for code in result['exit_codes'].values()), result['exit_codes']
    run = load_run(out, odom_pattern='/{robot}/ground_truth')
    assert run.scenario.arena is not None and run.times[-1] > 15.0
    # Bodies r apart and inside the walls (the analysis's events cover both).
    assert safety_events(run, 0.015) == []
    assert float(run.scenario.arena.clearance(run.centres).min()) >= -0.015
    # Every command the Hunter's base got is one it can execute.
    hunter = commands(out, 'robot1')
    assert len(hunter) > 15 * 20 and np.all(np.isfinite(hunter))
    assert np.all(np.abs(hunter[:, 1]) <= np.abs(hunter[:, 0]) / HUNTER_1.min_turning_radius + 1e-6)
    assert np.abs(hunter[:, 0]).max() <= 0.2 * 2 ** 0.5 + 1e-9
    # The Hunter's node says whether it is backing out of a standstill; the Scouts' have no such key.
    running = [v for v in state_values(out, 'robot1') if v.get(DiagnosticKey.STATE) == NodeState.RUNNING.value]
    assert running and all(v.get(DiagnosticKey.BACKING_OUT) in ('true', 'false') for v in running)
    assert all(DiagnosticKey.BACKING_OUT not in v for v in state_values(out, 'robot2'))


@pytest.mark.parametrize('program', ['convoy_node', 'fake_robot', 'virtual_target', 'recorder'])
def test_every_node_starts_and_exits_cleanly_on_sigint(program, tmp_path):
    args = {'convoy_node': ['-r', '__ns:=/a', '-p', 'fleet:=[a, b, c]'],
            'fake_robot': ['-r', '__ns:=/a'],
            'virtual_target': [],
            'recorder': ['-p', f'output:={tmp_path / "bag"}', '-p', 'fleet:=[a]']}[program]
    log = tmp_path / 'log.txt'
    with open(log, 'wb') as handle:
        process = subprocess.Popen([str(BIN / program), '--ros-args', *args], stdout=handle,
                                   stderr=subprocess.STDOUT, env=dict(os.environ, PYTHONUNBUFFERED='1'))
        # Started means: the node logged its start-up line (deadline 30 s).
        banner = {'convoy_node': 'convoy_node for', 'fake_robot': 'fake_robot a',
                  'virtual_target': 'virtual_target:', 'recorder': 'recording'}[program]
        deadline = time.monotonic() + 30
        while banner not in log.read_text(errors='replace'):
            assert process.poll() is None, log.read_text()
            assert time.monotonic() < deadline, f'{program} did not start: {log.read_text()}'
            time.sleep(0.05)
        process.send_signal(signal.SIGINT)
        assert process.wait(timeout=15) == 0, log.read_text()
    if program == 'recorder':
        assert (tmp_path / 'bag' / 'metadata.yaml').exists()


def test_convoy_node_refuses_bad_parameters_with_a_reason():
    done = subprocess.run([str(BIN / 'convoy_node'), '--ros-args', '-r', '__ns:=/a', '-p', 'fleet:=[a, b]',
                           '-p', 'sensing_radius:=3.0'], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert 'Assumption 3' in done.stderr and 'Traceback' not in done.stderr
    done = subprocess.run([str(BIN / 'convoy_node'), '--ros-args', '-r', '__ns:=/z', '-p', 'fleet:=[a, b]'],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and 'not in fleet' in done.stderr


@pytest.mark.parametrize('config,robot', [('paper_2d_experiment.yaml', 'robot1'),
                                          ('paper_3d_simulation.yaml', 'robot4'),
                                          ('real_fleet_example.yaml', 'hunter1')])
def test_shipped_parameter_files_start_a_convoy_node(config, robot, tmp_path):
    """Each shipped file, as its header says to run it, in the robot's namespace."""
    path = Path(__file__).resolve().parents[1] / 'config' / config
    log = tmp_path / 'log.txt'
    with open(log, 'wb') as handle:
        process = subprocess.Popen([str(BIN / 'convoy_node'), '--ros-args', '-r', f'__ns:=/{robot}',
                                    '--params-file', str(path)], stdout=handle, stderr=subprocess.STDOUT,
                                   env=dict(os.environ, PYTHONUNBUFFERED='1'))
        deadline = time.monotonic() + 30
        while f'convoy_node for {robot} ' not in log.read_text(errors='replace'):
            assert process.poll() is None, log.read_text()
            assert time.monotonic() < deadline, log.read_text()
            time.sleep(0.05)
        process.send_signal(signal.SIGINT)
        assert process.wait(timeout=15) == 0, log.read_text()


DEPOT_ROW = """name: depot_row
description: "a Hunter and three Scouts parked nose to nose in a row, bodies r + 2 cm apart, the target 7 m away"
duration_s: 25
params: {dimension: 2, collision_radius: 1.5, sensing_radius: 4.4, input_limit: 0.2, formulation: standoff}
robot_model: unicycle
robots:
  - {name: robot1, position: [0.0, 0.0], heading: 0.0, model: car_like}
  - {name: robot2, position: [1.52, 0.0], heading: 3.14159}
  - {name: robot3, position: [3.04, 0.0], heading: 0.0}
  - {name: robot4, position: [4.56, 0.0], heading: 3.14159}
target: {motion: line, start: [2.3, 7.0], velocity: [0.04, 0.0]}
"""


def test_a_mixed_fleet_parked_nose_to_nose_leaves_its_depot_with_its_bodies_r_apart(tmp_path):
    """Parked bodies r + 2 cm apart, every look-ahead point inside its
    neighbour's point barrier: the body rows, on the real nodes with the
    neighbours' poses as they hear them, keep the bodies r apart (judged
    from the ground truth, to the discretization and the Hunter's lag)."""
    scenario = tmp_path / 'depot_row.yaml'
    scenario.write_text(DEPOT_ROW)
    out = tmp_path / 'run'
    done = subprocess.run([str(BIN / 'lttconvoy-fleet'), '--scenario-file', str(scenario), '--out', str(out),
                           '--no-progress', '--no-report', '--json'], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert all(status.clean_end(code) for code in result['exit_codes'].values()), result['exit_codes']
    run = load_run(out, odom_pattern='/{robot}/ground_truth')
    assert run.times[-1] > 20.0
    bodies = run.centres
    gaps = np.linalg.norm(bodies[:, :, None] - bodies[:, None], axis=-1) + np.eye(bodies.shape[1]) * 1e9
    assert gaps[0].min() < 1.5 + 0.03  # it did start parked
    assert safety_events(run, 0.015) == [], safety_events(run, 0.015)[:3]
    # The fleet left the depot: every robot moved.
    assert np.all(np.linalg.norm(bodies[-1] - bodies[0], axis=1) > 0.3)
    hunter = commands(out, 'robot1')
    assert np.all(np.isfinite(hunter))
    assert np.all(np.abs(hunter[:, 1]) <= np.abs(hunter[:, 0]) / HUNTER_1.min_turning_radius + 1e-6)
