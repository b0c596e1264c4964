from dataclasses import replace

import numpy as np
import pytest

from lttconvoy_ros.core.scenarios import load_builtin
from lttconvoy_ros.core.simulator import simulate


@pytest.mark.parametrize('name', ['paper_3d_line_a', 'paper_3d_obstacles', 'paper_3d_breakdown_46'])
def test_faithful_controller_is_safe_on_the_paper_3d_scenarios(name):
    """What the paper's controller reaches here (not tuned): safety holds, the
    convoy error does not vanish (docs/formulation.md)."""
    default = load_builtin(name)
    scenario = replace(default, params=default.params.replace(formulation='faithful'))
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
    assert topics['/robot1/convoy/state'] == ('diagnostic_msgs/msg/DiagnosticArray', 21)
    assert '/robot3/convoy/desired_velocity' in topics


@pytest.mark.parametrize('case,formulation', [
    (('2D', 6, 'unicycle', 'circle', 'breakdown'), 'standoff'),
    (('3D', 5, 'holonomic', 'line', 'obstacles'), 'faithful')])
def test_runs_side_by_side_equal_runs_one_at_a_time(case, formulation):
    """simulate_many shares only the array work: every run is bit-identical
    to the same scenario simulated alone."""
    from lttconvoy_ros.core.simulator import simulate_many
    from lttconvoy_ros.experiments.batch import Case, build_scenario
    dimension, robots, model, target, variant = case
    spec = Case(int(dimension[0]), robots, model, target, variant)
    scenarios = [replace(build_scenario(spec, seed, formulation), duration_s=8.0) for seed in range(3)]
    together = simulate_many(scenarios)
    for scenario, result in zip(scenarios, together, strict=True):
        alone = simulate(scenario)
        assert np.array_equal(alone.points, result.points) and np.array_equal(alone.u, result.u)
        assert np.array_equal(alone.broken, result.broken) and np.array_equal(alone.fallback, result.fallback)


def test_simulate_many_refuses_runs_that_cannot_share_a_step():
    from lttconvoy_ros.core.simulator import simulate_many
    a = load_builtin('demo_2d')
    with pytest.raises(ValueError, match='differs'):
        simulate_many([a, replace(a, name='other', duration_s=a.duration_s + 1)])


@pytest.mark.parametrize('variant', ['post', 'walls'])
def test_runs_with_their_own_posts_or_walls_side_by_side_equal_runs_one_at_a_time(variant):
    """Seeds that each draw their own post or walls share one batch, each
    robot's rows having its own run's obstacles and walls only: every run
    follows the same scenario simulated alone, a car among its robots. Not
    bit for bit: a batch's arrays have other shapes, numpy's reductions
    round differently by the last bit, and the difference grows (to 1e-9 m
    over these 20 s); a post or a wall of another run in a robot's rows
    would move it by metres."""
    from lttconvoy_ros.core.simulator import simulate_many
    from lttconvoy_ros.experiments.paper_fleet import PaperFleetCase, build_paper_fleet
    case = PaperFleetCase(4, 1, 'line', variant)
    scenarios = [replace(build_paper_fleet(case, seed), duration_s=20.0) for seed in range(3)]
    assert len({(scenario.obstacles, scenario.arena) for scenario in scenarios}) == 3  # each its own
    together = simulate_many(scenarios)
    for scenario, result in zip(scenarios, together, strict=True):
        alone = simulate(scenario)
        assert np.abs(alone.points - result.points).max() < 1e-6, scenario.name
        assert np.abs(alone.u - result.u).max() < 1e-6, scenario.name
        assert np.array_equal(alone.fallback, result.fallback), scenario.name
