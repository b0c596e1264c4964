import json
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from lttconvoy_ros.core.errors import ScenarioError
from lttconvoy_ros.core.scenarios import builtin_names, load_builtin, load_scenario_file, scenario_from_dict
from lttconvoy_ros.core.simulator import simulate


def test_every_builtin_scenario_parses():
    names = builtin_names()
    assert {'paper_2d_case1', 'paper_3d_line_a', 'paper_3d_circle_a', 'paper_3d_breakdown_46',
            'paper_3d_breakdown_25', 'paper_3d_obstacles'} <= set(names)
    for name in names:
        assert load_builtin(name).robots


@pytest.mark.parametrize('name', ['paper_3d_line_a', 'paper_3d_obstacles', 'paper_3d_breakdown_46'])
def test_faithful_controller_is_safe_on_the_paper_3d_scenarios(name):
    """What the paper's controller reaches here (not tuned): safety holds, the
    convoy error does not vanish (see FINDINGS.md)."""
    scenario = load_builtin(name)
    result = simulate(scenario)
    metrics = result.evaluate()
    r = scenario.params.collision_radius
    assert metrics.min_inter_robot_distance >= r - 0.001 * r
    assert metrics.max_input_inf_norm <= scenario.params.input_limit + 1e-9
    assert not result.fallback.any()
    assert metrics.final_error_norm > 0.1  # Objective 1 is not reached from these starts
    for obstacle in scenario.obstacles:
        gaps = np.linalg.norm(result.points - np.array(obstacle.center), axis=2) - obstacle.radius
        assert gaps.min() >= -1e-3


def test_unicycles_through_the_nid_keep_the_collision_radius():
    scenario = load_builtin('paper_2d_case1')
    scouts = replace(scenario, robots=tuple(replace(robot, model='unicycle') for robot in scenario.robots))
    metrics = simulate(scouts).evaluate()
    assert metrics.min_inter_robot_distance >= 1.5 - 1.5e-3
    assert metrics.max_input_inf_norm <= 0.2 + 1e-9


def test_broken_robots_stay_where_they_stopped():
    scenario = replace(load_builtin('paper_3d_breakdown_25'), duration_s=3.0)
    result = simulate(scenario)
    for i, name in enumerate(result.robot_names):
        if name in ('robot2', 'robot5'):
            after = result.times >= 0.5
            assert np.allclose(result.points[after, i], result.points[after][0, i])
            assert result.broken[-1, i]
    assert result.survivors() == [0, 2, 3, 5]


def test_seeded_random_starts_are_reproducible_and_respect_separation():
    a = load_builtin('random_2d_n3', seed=7)
    b = load_builtin('random_2d_n3', seed=7)
    c = load_builtin('random_2d_n3', seed=8)
    assert a.robots == b.robots and a.robots != c.robots
    positions = np.array([robot.position for robot in a.robots])
    d = np.linalg.norm(positions[:, None] - positions[None], axis=2) + np.eye(3) * 10
    assert d.min() > 1.6


def test_scenario_file_round_trip_and_errors(tmp_path):
    path = tmp_path / 'fleet.yaml'
    path.write_text("""
name: mine
duration_s: 2
robots:
  - {name: a, position: [0, 0]}
  - {name: b, position: [3, 0]}
  - {name: c, position: [0, 3]}
target: {motion: static, start: [1, 1]}
""")
    scenario = load_scenario_file(path)
    assert scenario.robot_names == ['a', 'b', 'c'] and scenario.duration_s == 2
    assert simulate(scenario).points.shape == (41, 3, 2)
    with pytest.raises(ScenarioError, match='cannot keep up'):
        scenario_from_dict({'robots': [{'position': [0, 0]}],
                            'target': {'motion': 'line', 'start': [0, 0], 'velocity': [0.3, 0]}})
    with pytest.raises(ScenarioError, match='unknown scenario keys'):
        scenario_from_dict({'robot': []})
    with pytest.raises(ScenarioError, match='Assumption 3'):
        scenario_from_dict({'params': {'sensing_radius': 3.0}, 'robots': [{'position': [0, 0]}]})
    with pytest.raises(ScenarioError, match='not valid YAML'):
        bad = tmp_path / 'bad.yaml'
        bad.write_text('robots: [')
        load_scenario_file(bad)


def test_recording_has_the_fleet_topics(tmp_path):
    from rosbags.rosbag2 import Reader

    from lttconvoy_ros.recording.sim_writer import write_sim_recording
    result = simulate(replace(load_builtin('paper_2d_case1'), duration_s=1.0))
    path = write_sim_recording(result, tmp_path / 'run')
    with Reader(path) as reader:
        topics = {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}
    assert topics['/robot1/odom'] == ('nav_msgs/msg/Odometry', 21)
    assert topics['/robot2/cmd_vel'][0] == 'geometry_msgs/msg/Twist'
    assert topics['/target/pose'] == ('geometry_msgs/msg/PoseStamped', 21)
    assert topics['/diagnostics'][0] == 'diagnostic_msgs/msg/DiagnosticArray'
    assert '/robot3/convoy/desired_velocity' in topics


def run_cli(*args):
    return subprocess.run([sys.executable, '-m', 'lttconvoy_ros.sim', *args], capture_output=True,
                          text=True, timeout=120)


def test_cli_json_summary_and_errors(tmp_path):
    done = run_cli('--scenario', 'paper_2d_case2', '--duration', '5', '--json', '--no-progress')
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert summary['qp']['steps'] == 3 * 101 and summary['metrics']['max_input_inf_norm_mps'] <= 0.2 + 1e-9
    assert set(summary['metrics']['objectives']) >= {'objective_1_convex_hull_convoying',
                                                      'objective_2_flexible_ordering',
                                                      'objective_3_collision_overlap_avoidance'}
    unknown = run_cli('--scenario', 'nope')
    assert unknown.returncode == 2 and 'built-in scenarios' in unknown.stderr and 'Traceback' not in unknown.stderr
    out = tmp_path / 'rec'
    assert run_cli('--scenario', 'paper_2d_case1', '--duration', '1', '--out', str(out)).returncode == 0
    again = run_cli('--scenario', 'paper_2d_case1', '--duration', '1', '--out', str(out))
    assert again.returncode == 2 and '--overwrite' in again.stderr
    assert 'paper_3d_obstacles' in run_cli('--list').stdout


def test_core_never_imports_rclpy():
    code = ('import sys, lttconvoy_ros.core.simulator, lttconvoy_ros.recording.sim_writer, '
            'lttconvoy_ros.cli.sim; print("rclpy" in sys.modules)')
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=60)
    assert done.stdout.strip() == 'False'


@pytest.mark.parametrize('case,formulation', [
    (('2D', 6, 'unicycle', 'circle', 'breakdown'), 'standoff'),
    (('3D', 5, 'single_integrator', 'line', 'obstacles'), 'faithful')])
def test_runs_side_by_side_equal_runs_one_at_a_time(case, formulation):
    """simulate_many shares only the array work: every run is bit-identical
    to the same scenario simulated alone."""
    from lttconvoy_ros.core.batch import Case, build_scenario
    from lttconvoy_ros.core.simulator import simulate_many
    dimension, robots, model, target, variant = case
    spec = Case(int(dimension[0]), robots, model, target, variant)
    scenarios = [replace(build_scenario(spec, seed, formulation), duration_s=8.0) for seed in range(3)]
    together = simulate_many(scenarios)
    for scenario, result in zip(scenarios, together):
        alone = simulate(scenario)
        assert np.array_equal(alone.points, result.points) and np.array_equal(alone.u, result.u)
        assert np.array_equal(alone.broken, result.broken) and np.array_equal(alone.fallback, result.fallback)


def test_simulate_many_refuses_runs_that_cannot_share_a_step():
    from lttconvoy_ros.core.simulator import simulate_many
    a = load_builtin('demo_2d')
    with pytest.raises(ValueError, match='differs'):
        simulate_many([a, replace(a, name='other', duration_s=a.duration_s + 1)])
