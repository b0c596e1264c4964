"""Waypoint and recorded target paths (core.target_paths) in scenario files
and the simulator."""

import math

import numpy as np
import pytest
from tag_bags import TAG, write_pose_bag

from lttconvoy_ros.core.errors import ScenarioError
from lttconvoy_ros.core.scenarios import scenario_from_dict, scenario_to_dict, target_motion, with_target
from lttconvoy_ros.core.simulator import simulate
from lttconvoy_ros.core.target_paths import recorded_track, waypoint_track


def test_a_waypoint_path_dwells_then_drives_each_leg_at_its_speed_and_stops_at_the_end():
    track = waypoint_track([[0, 0], [2, 0], [2, 3]], [0.1, 0.05], [4.0, 10.0, 0.0])
    assert np.allclose(track.times_s, [0, 4, 24, 34, 94])
    assert np.allclose(track.position(2.0), [0, 0]) and np.allclose(track.velocity(2.0), 0)     # dwelling at the start
    assert np.allclose(track.position(14.0), [1, 0]) and np.allclose(track.velocity(14.0), [0.1, 0])
    assert np.allclose(track.position(30.0), [2, 0]) and np.allclose(track.velocity(30.0), 0)   # dwelling at the corner
    assert np.allclose(track.position(64.0), [2, 1.5]) and np.allclose(track.velocity(64.0), [0, 0.05])
    assert np.allclose(track.position(500.0), [2, 3]) and np.allclose(track.velocity(500.0), 0)  # stopped
    assert track.speed_bound_inf() == pytest.approx(0.1)


@pytest.mark.parametrize('given,needle', [
    ({'waypoints': [[0, 0]]}, 'two or more'),
    ({'waypoints': [[0, 0], [1, 0]], 'speeds': 0.0}, '> 0'),
    ({'waypoints': [[0, 0], [1, 0]], 'speeds': [0.1, 0.1]}, 'expected 1 numbers'),
    ({'waypoints': [[0, 0], [1, 0]], 'dwell_s': -1}, '>= 0'),
    ({'waypoints': [[0, 0], [0, 0]]}, 'repeats'),
    ({'waypoints': [[0, 0], [1, math.nan]]}, 'finite'),
    ({'waypoints': [[0, 0], [1, 0]], 'speed': 0.1}, 'speed'),
])
def test_a_bad_waypoint_path_is_refused_with_what_is_wrong(given, needle):
    with pytest.raises(ScenarioError, match=needle):
        target_motion({'motion': 'waypoints', **given}, 2)


@pytest.mark.parametrize('times,positions,needle', [
    ([0.0], [[0, 0]], 'two or more'),
    ([0.0, 1.0], [[0, 0]], 'as many'),
    ([0.0, 1.0, 1.0], [[0, 0], [1, 0], [2, 0]], 'increase'),
    ([0.0, math.inf], [[0, 0], [1, 0]], 'finite'),
])
def test_bad_recorded_samples_are_refused(times, positions, needle):
    with pytest.raises(ScenarioError, match=needle):
        recorded_track(times, positions)


def test_a_recorded_path_is_checked_on_its_sustained_speed_not_its_noise():
    """1 cm of noise on a 20 Hz pose stream is 0.2 m/s from sample to
    sample; the target's speed against zeta is the one over a second."""
    rng = np.random.default_rng(3)
    times = np.arange(0.0, 60.0, 0.05)
    positions = np.stack([0.05 * times, np.zeros_like(times)], axis=1) + rng.normal(0.0, 0.01, (len(times), 2))
    motion = target_motion({'motion': 'recorded', 'times_s': times.tolist(), 'positions': positions.tolist()}, 2)
    assert motion.track.speed_bound_inf() > 0.2                 # sample to sample
    assert motion.speed_bound_inf() < 0.1                       # over a second: about 0.05 m/s


FLEET = {'robot_model': 'unicycle', 'params': {'formulation': 'standoff'}, 'duration_s': 150.0,
         'robots': [{'name': 'a', 'position': [-3, -3]}, {'name': 'b', 'position': [0, -3.5]},
                    {'name': 'c', 'position': [3, -3]}]}


def test_a_scenario_with_waypoints_round_trips_and_the_simulator_follows_them():
    target = {'motion': 'waypoints', 'waypoints': [[0, 0], [4, 0], [4, 3]], 'speeds': 0.05, 'dwell_s': [20, 30, 0]}
    scenario = scenario_from_dict({**FLEET, 'target': target})
    assert scenario_from_dict(scenario_to_dict(scenario)) == scenario
    result = simulate(scenario)
    for k in (0, len(result.times) // 3, len(result.times) - 1):
        assert np.allclose(result.target[k], scenario.target.position(float(result.times[k])))
    assert np.allclose(result.target[-1], [4, 1.0])           # 20 + 80 + 30 s, then 20 s up the last leg
    assert result.evaluate().objectives['objective_3_collision_overlap_avoidance'].passed


def test_a_recorded_path_in_a_scenario_file_round_trips():
    times = [0.0, 10.0, 20.0, 30.0]
    positions = [[0.0, 0.0], [0.5, 0.0], [0.5, 0.5], [0.5, 0.5]]
    scenario = scenario_from_dict({**FLEET, 'target': {'motion': 'recorded', 'times_s': times,
                                                       'positions': positions}})
    assert scenario_from_dict(scenario_to_dict(scenario)) == scenario
    assert np.allclose(scenario.target.position(15.0), [0.5, 0.25])
    assert np.allclose(scenario.target.velocity_at(15.0), [0.0, 0.05])
    with pytest.raises(ScenarioError, match='cannot keep up'):
        scenario_from_dict({**FLEET, 'target': {'motion': 'recorded', 'times_s': [0.0, 1.0, 2.0],
                                                'positions': [[0, 0], [0.5, 0], [1.0, 0]]}})


@pytest.mark.parametrize('storage', ['MCAP', 'SQLITE3'])
def test_a_target_path_replays_from_a_recording_the_package_did_not_write(tmp_path, storage):
    from lttconvoy_ros.recording.target_path import recorded_target
    bag = tmp_path / 'tag'
    write_pose_bag(bag, storage, TAG)
    motion = recorded_target(bag, '/tag/pose', start_s=10.0)
    assert motion.motion == 'recorded' and len(motion.times_s) == 900 and motion.times_s[0] == 0.0
    assert np.allclose(motion.positions[0], TAG[100][1:])                  # 10 s into the stream is t = 0
    assert np.allclose(motion.position(25.0), [TAG[350][1], TAG[350][2]])  # time-shifted, at the header stamps
    assert 0.03 < motion.speed_bound_inf() < 0.07 < motion.track.speed_bound_inf()  # sustained, not the noise
    scenario = with_target(scenario_from_dict({**FLEET, 'target': {'motion': 'static', 'start': [0.0, 0.0]}}),
                           motion)
    assert np.allclose(scenario.target.position(0.0), [0.0, 0.0])           # moved to the scenario's start
    result = simulate(scenario)
    expected = np.array([motion.position(float(t)) for t in result.times]) - np.asarray(motion.positions[0])
    assert np.allclose(result.target, expected)
    assert result.evaluate().objectives['objective_3_collision_overlap_avoidance'].passed


def test_a_recording_that_cannot_give_a_path_is_refused_with_the_reason(tmp_path):
    from lttconvoy_ros.core.errors import RecordingError
    from lttconvoy_ros.recording.target_path import recorded_target
    bag = tmp_path / 'tag'
    write_pose_bag(bag, 'MCAP', TAG[:50])
    with pytest.raises(RecordingError, match=r'no topic /other; it holds /tag/pose \(geometry_msgs'):
        recorded_target(bag, '/other')
    with pytest.raises(RecordingError, match='carries geometry_msgs/msg/PoseWithCovarianceStamped, not'):
        recorded_target(bag, '/tag/pose', 'geometry_msgs/msg/PoseStamped')
    with pytest.raises(RecordingError, match='nothing to replay'):
        recorded_target(bag, '/tag/pose', start_s=60.0)
    mixed = tmp_path / 'mixed'
    write_pose_bag(mixed, 'MCAP', TAG[:20], frame='odom')
    with pytest.raises(RecordingError, match='frames'):
        recorded_target(mixed, '/tag/pose', frame='map')
    with pytest.raises(RecordingError, match='no such file'):
        recorded_target(tmp_path / 'absent', '/tag/pose')
