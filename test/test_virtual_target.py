"""The virtual target over DDS."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from conftest import dds_test

pytestmark = dds_test
rclpy = pytest.importorskip('rclpy', reason='rclpy is installed by scripts/setup')

from geometry_msgs.msg import PoseStamped  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from ros_harness import collect, wait_for  # noqa: E402

from lttconvoy_ros.nodes.virtual_target import VirtualTarget  # noqa: E402


def test_virtual_target_follows_the_circle(ros):
    poses = collect(ros, PoseStamped, '/target/pose')
    ros.add(VirtualTarget(context=ros.context, parameter_overrides=[
        Parameter('motion', value='circle'), Parameter('center', value=[6.0, 10.0, 0.0]),
        Parameter('radius', value=2.0), Parameter('angular_rate', value=1.0)]))
    wait_for(lambda: len(poses) >= 20, what='20 poses')
    radii = [math.hypot(p.pose.position.x - 6.0, p.pose.position.y - 10.0) for p in poses]
    assert all(abs(r - 2.0) < 1e-9 for r in radii) and poses[0].header.frame_id == 'map'
    assert abs(poses[-1].pose.position.y - poses[0].pose.position.y) > 0.1  # it moves


def test_virtual_target_replays_a_recorded_path_from_a_bag_it_did_not_write(ros, tmp_path):
    """A tag's pose stream recorded by another tool (rosbags' writer), replayed
    from 5 s into it: every published pose lies on the recorded path."""
    from tag_bags import TAG, write_pose_bag

    from lttconvoy_ros.recording.target_path import recorded_target
    write_pose_bag(tmp_path / 'tag', 'MCAP', TAG)
    poses = collect(ros, PoseStamped, '/target/pose')
    ros.add(VirtualTarget(context=ros.context, parameter_overrides=[
        Parameter('motion', value='recorded'), Parameter('recording', value=str(tmp_path / 'tag')),
        Parameter('recording_topic', value='/tag/pose'), Parameter('recording_start_s', value=5.0)]))
    wait_for(lambda: len(poses) >= 20, what='20 poses')
    path = recorded_target(tmp_path / 'tag', '/tag/pose', start_s=5.0)
    grid = np.array([path.position(t) for t in np.arange(0.0, 30.0, 0.01)])
    for pose in poses:
        at = np.array([pose.pose.position.x, pose.pose.position.y])
        assert np.min(np.linalg.norm(grid - at, axis=1)) < 0.01    # on the path (within its 1 cm sampling)
    assert np.linalg.norm(np.array([poses[0].pose.position.x, poses[0].pose.position.y])
                          - np.asarray(path.positions[0])) < 0.05  # from 5 s into the stream


def test_the_fleet_runner_hands_virtual_target_the_same_waypoint_and_recorded_paths():
    """What the fleet runner writes for virtual_target (its parameter file)
    is the scenario's path again, in 3D."""
    from lttconvoy_ros.core.scenarios import load_builtin, scenario_to_dict, target_motion, with_target
    from lttconvoy_ros.fleet.runner import node_parameters
    base = load_builtin('demo_2d')
    paths = [target_motion({'motion': 'waypoints', 'waypoints': [[0, 0], [3, 0], [3, 2]], 'speeds': [0.05, 0.03],
                            'dwell_s': [5, 10, 0]}, 2),
             target_motion({'motion': 'recorded', 'times_s': [0.0, 4.0, 9.0],
                            'positions': [[0, 0], [0.2, 0.0], [0.2, 0.3]]}, 2)]
    for path in paths:
        scenario = with_target(base, path)
        given = node_parameters(scenario, Path('/tmp/unused'))['virtual_target']['ros__parameters']
        rebuilt = VirtualTarget._motion(lambda name, given=given: given[name] if name in given else DEFAULTS[name])
        for t in (0.0, 7.0, 60.0, 200.0):
            assert np.allclose(rebuilt.position(t)[:2], scenario.target.position(t))
        assert scenario_to_dict(scenario)['target']['motion'] == path.motion


# virtual_target's declared defaults of the parameters a path may leave out.
DEFAULTS = {'waypoints': [0.0], 'speeds': [0.05], 'dwell_s': [0.0], 'times_s': [0.0], 'positions': [0.0],
            'recording': '', 'recording_topic': '', 'recording_type': '', 'recording_start_s': 0.0}
