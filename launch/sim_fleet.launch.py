"""A simulated fleet on the real nodes: per robot a fake_robot and a
convoy_node in the robot's namespace, the virtual target, and a recorder.

    ros2 launch lttconvoy_ros sim_fleet.launch.py scenario:=paper_2d_case1 out:=runs/today

DDS stays on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST). The
simulated convoy nodes start enabled. Analyse the recording with
lttconvoy-analyze runs/today.
"""

from launch.actions import DeclareLaunchArgument, OpaqueFunction, SetEnvironmentVariable
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription
from lttconvoy_ros.fleet.launch_plan import sim_fleet_plan

ARGUMENTS = [
    ('scenario', 'demo_2d', 'a built-in scenario name or a scenario YAML file'),
    ('formulation', 'standoff', "'standoff' or 'faithful' (the paper's QP as written)"),
    ('out', '', "recording directory (rosbag2 MCAP); '' records nothing"),
]


def _nodes(context):
    value = lambda name: LaunchConfiguration(name).perform(context)  # noqa: E731
    params_file, planned = sim_fleet_plan(value('scenario'), value('formulation'), value('out'))
    return [Node(package='lttconvoy_ros', executable=node.executable, name=node.name, namespace=node.namespace,
                 parameters=[str(params_file)], output='screen') for node in planned]


def generate_launch_description():
    declared = [DeclareLaunchArgument(name, default_value=default, description=text)
                for name, default, text in ARGUMENTS]
    return LaunchDescription([*declared, SetEnvironmentVariable('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST'),
                              OpaqueFunction(function=_nodes)])
