"""The convoy node refuses every bad parameter and parameter file with one
line naming it and exit code 2, before any motion (run as ``ros2 run`` would)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from conftest import dds_test

pytestmark = dds_test
NODE = str(Path(sys.executable).parent / 'convoy_node')
BASE = ['-p', 'sensing_radius:=4.4']
NAMESPACE = ['-r', '__ns:=/a']
FLEET = ['-p', 'fleet:=[a, b, c]']


def cases(tmp_path: Path) -> dict[str, tuple[list[str], str]]:
    not_yaml = tmp_path / 'not_yaml.yaml'
    not_yaml.write_text('convoy_node: {ros__parameters: [unclosed\n')
    misspelt = tmp_path / 'misspelt.yaml'
    misspelt.write_text('/**:\n  ros__parameters:\n    collision_radus: 2.0\n')
    return {
        'negative radius': (['-p', 'collision_radius:=-1.0'], 'collision_radius'),
        'nan': (['-p', 'eta1:=nan'], 'eta1'),
        'string for a number': (['-p', 'collision_radius:=wide'], 'collision_radius'),
        'negative speed': (['-p', 'max_speed:=-1.0'], 'max_speed'),
        'not yaml': (['--params-file', str(not_yaml)], 'params-file'),
        'missing file': (['--params-file', str(tmp_path / 'missing.yaml')], 'params-file'),
        'empty fleet': (['-p', 'fleet:=[]'], 'fleet'),
        'no namespace': (['-p', 'robot_name:=a'], '__ns'),
        'robot_name not the namespace': (['-r', '__ns:=/fleet/a', '-p', 'robot_name:=b'], '/fleet/a'),
        'unknown pose type': (['-p', 'pose_type:=pose'], 'pose_type'),
        'unknown target type': (['-p', 'target_type:=twist'], 'target_type'),
        'unknown target estimator': (['-p', 'target_estimator:=kalman'], 'target_estimator'),
        'negative target noise': (['-p', 'target_position_noise:=-0.01'], 'target_position_noise'),
        'bad robot name': (['-p', 'robot_name:=a/b', '-p', 'fleet:=[a/b, c, d]'], 'fleet'),
        'misspelt key': (['--params-file', str(misspelt)], 'collision_radus'),
        'rate too low': (['-p', 'control_rate_hz:=1e-9'], 'control_rate_hz'),
        'zero timeout': (['-p', 'odom_timeout_s:=0.0'], 'odom_timeout_s'),
        'R too small between bodies': (['-p', 'sensing_radius:=4.0'], 'sensing_radius'),
        'car without a turning radius': (['-p', 'robot_model:=car_like'], 'min_turning_radius'),
        'arena not convex': (['-p', 'arena:=[0.0, 0.0, 2.0, 0.0, 1.0, 0.5, 2.0, 2.0, 0.0, 2.0]'], 'convex'),
        'unknown transport': (['-p', 'neighbour_transport:=wifi'], 'neighbour_transport'),
        'fleet state faster than the tick': (['-p', 'neighbour_transport:=fleet_state', '-p',
                                              'fleet_state_rate_hz:=50.0'], 'fleet_state_rate_hz'),
        'neighbours stale between fleet states': (['-p', 'neighbour_transport:=fleet_state', '-p',
                                                   'fleet_state_rate_hz:=1.0'], 'neighbour_timeout_s'),
        'summary without the fleet state': (['-p', 'fleet_summary_rate_hz:=2.0'], 'neighbour_transport'),
        'summary as fast as the fleet state': (['-p', 'neighbour_transport:=fleet_state', '-p',
                                                'fleet_summary_rate_hz:=10.0'], 'fleet_summary_rate_hz'),
        'negative full-rate margin': (['-p', 'neighbour_transport:=fleet_state', '-p', 'fleet_summary_rate_hz:=2.0',
                                       '-p', 'full_rate_margin_m:=-1.0'], 'full_rate_margin_m'),
        'arena odd list': (['-p', 'arena:=[0.0, 0.0, 2.0]'], 'arena'),
        'arena negative margin': (['-p', 'arena:=[0.0, 0.0, 4.0, 0.0, 0.0, 4.0]', '-p', 'arena_margin:=-1.0'],
                                  'arena_margin'),
    }


# At most this many nodes start at once: two cores, and each start imports rclpy and numpy.
PARALLEL = 4
# A refusal comes within seconds; a node that started runs until killed.
REFUSAL_TIMEOUT_S = 120


def refuse(args: list[str], name: str) -> tuple[int | None, str]:
    """(exit code, stderr) of the node started with ``args``; None if it did not end (it started)."""
    command = [NODE, '--ros-args', *BASE, *([] if 'fleet' in str(args) else FLEET),
               *([] if '__ns' in str(args) or name == 'no namespace' else NAMESPACE), *args]
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=REFUSAL_TIMEOUT_S)
    except subprocess.TimeoutExpired as exc:
        return None, str(exc.stderr or '')
    return done.returncode, done.stderr


def test_bad_parameters_give_one_line_and_exit_2(tmp_path):
    from concurrent.futures import ThreadPoolExecutor
    table = cases(tmp_path)
    with ThreadPoolExecutor(PARALLEL) as pool:
        outcomes = dict(zip(table, pool.map(lambda item: refuse(item[1][0], item[0]), table.items()), strict=True))
    for name, (code, err) in outcomes.items():
        assert code is not None, f'{name}: the node started instead of refusing'
        needle = table[name][1]
        fatal = [line for line in err.splitlines() if line.startswith('[FATAL]')]
        assert code == 2, (name, err[-2000:])
        assert 'Traceback' not in err and len(fatal) == 1 and needle in fatal[0], (name, err[-2000:])
