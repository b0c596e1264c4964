"""One robot's convoy node, in the robot's namespace.

    ros2 launch lttconvoy_ros robot.launch.py robot:=hunter1 params_file:=/path/fleet.yaml
    ros2 launch lttconvoy_ros robot.launch.py robot:=scout2 fleet_namespace:=/lab cmd_vel:=/cmd_vel
    ros2 launch lttconvoy_ros robot.launch.py robot:=scout2 discovery_server:=192.168.1.10:11811 record:=true

On a fleet of several machines over WiFi (docs/scale.md): the base
station runs ``base_station.launch.py`` (a Fast DDS discovery server), every
robot names it in ``discovery_server``, and ``record:=true`` records the
robot's own topics on the robot.

The node holds the robot (zero commands) until true arrives on
<fleet_namespace>/convoy/enable or on the robot's own convoy/enable, unless
start_enabled:=true.
"""

from launch.actions import DeclareLaunchArgument, SetEnvironmentVariable
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, NotEqualsSubstitution, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

from launch import LaunchDescription

ARGUMENTS = [
    ('robot', None, "this robot's name: its namespace under fleet_namespace, as listed in the fleet parameter"),
    ('fleet_namespace', '', "the namespace the robots' namespaces are in ('' for /)"),
    ('params_file', PathJoinSubstitution([FindPackageShare('lttconvoy_ros'), 'config', 'real_fleet_example.yaml']),
     'the fleet parameter file (shared /** block, per robot /<robot>/convoy_node blocks)'),
    ('cmd_vel', 'cmd_vel', "where the commands go: the driver's topic (relative to the robot's namespace, "
     'or absolute)'),
    ('cmd_vel_stamped', 'false', 'publish geometry_msgs/TwistStamped instead of Twist'),
    ('start_enabled', 'false', 'command motion without waiting for convoy/enable'),
    ('use_sim_time', 'false', 'take time from /clock'),
    ('discovery_server', '', "the base station's Fast DDS discovery server, host:port (e.g. 192.168.1.10:11811); "
     "'' for DDS's own discovery"),
    ('record', 'false', "record this robot's own topics on the robot (rosbag2 MCAP)"),
    ('record_dir', 'lttconvoy_recordings', 'each launch records to a new <record_dir>/<robot>_<YYYY_MM_DD-HH_MM_SS>'),
]


def generate_launch_description():
    declared = [DeclareLaunchArgument(name, description=text) if default is None else
                DeclareLaunchArgument(name, default_value=default, description=text)
                for name, default, text in ARGUMENTS]
    convoy = Node(
        package='lttconvoy_ros', executable='convoy_node', name='convoy_node',
        namespace=[LaunchConfiguration('fleet_namespace'), '/', LaunchConfiguration('robot')],
        parameters=[LaunchConfiguration('params_file'), {
            'cmd_vel_stamped': ParameterValue(LaunchConfiguration('cmd_vel_stamped'), value_type=bool),
            'start_enabled': ParameterValue(LaunchConfiguration('start_enabled'), value_type=bool),
            'use_sim_time': ParameterValue(LaunchConfiguration('use_sim_time'), value_type=bool),
        }],
        remappings=[('cmd_vel', LaunchConfiguration('cmd_vel'))],
        output='screen')
    # Before the nodes start: their DDS participants find the fleet through the server.
    discovery = SetEnvironmentVariable('ROS_DISCOVERY_SERVER', LaunchConfiguration('discovery_server'),
                                       condition=IfCondition(NotEqualsSubstitution(
                                           LaunchConfiguration('discovery_server'), '')))
    recorder = Node(
        package='lttconvoy_ros', executable='recorder', name='recorder',
        namespace=[LaunchConfiguration('fleet_namespace'), '/', LaunchConfiguration('robot')],
        parameters=[{'record_dir': LaunchConfiguration('record_dir'), 'label': LaunchConfiguration('robot'),
                     # A list of lists: a string array of one robot (launch_ros's rule for substitutions).
                     'fleet': [[LaunchConfiguration('robot')]], 'shared_topics': False,
                     'use_sim_time': ParameterValue(LaunchConfiguration('use_sim_time'), value_type=bool)}],
        condition=IfCondition(LaunchConfiguration('record')), output='screen')
    return LaunchDescription([*declared, discovery, convoy, recorder])
