"""The base station of a fleet over WiFi: the Fast DDS discovery server
every robot finds the others through, and a recorder of what is not any
one robot's (the target, /diagnostics).

    ros2 launch lttconvoy_ros base_station.launch.py address:=192.168.1.10
    # on every robot: robot.launch.py ... discovery_server:=192.168.1.10:11811

The robots record their own topics (robot.launch.py record:=true). Every
launch records to a new time-stamped directory; copied into one directory,
the recordings of one run (the base station's and the robots', their times
overlapping) read as one: ``lttconvoy-analyze DIR`` (the latest run, or
``--run N``).
"""

from launch.actions import DeclareLaunchArgument, ExecuteProcess, SetEnvironmentVariable
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.substitutions import ExecutableInPackage

from launch import LaunchDescription

ARGUMENTS = [
    ('address', '0.0.0.0', "the address the discovery server listens on (the base station's on the fleet's LAN)"),
    ('port', '11811', "the discovery server's UDP port (the robots' discovery_server is <address>:<port>)"),
    ('record', 'true', 'record the target and /diagnostics here'),
    ('record_dir', 'lttconvoy_recordings', 'each launch records to a new <record_dir>/base_<YYYY_MM_DD-HH_MM_SS>'),
]


def generate_launch_description():
    declared = [DeclareLaunchArgument(name, default_value=default, description=text)
                for name, default, text in ARGUMENTS]
    # The package's discovery_server execs the Fast DDS binary, so launch's
    # SIGINT on Ctrl-C reaches the server (through `fastdds discovery` it does not).
    server = ExecuteProcess(cmd=[ExecutableInPackage('discovery_server', 'lttconvoy_ros'), '-i', '0',
                                 '-l', LaunchConfiguration('address'), '-p', LaunchConfiguration('port')],
                            name='discovery_server', output='screen')
    recorder = Node(package='lttconvoy_ros', executable='recorder', name='base_recorder',
                    parameters=[{'record_dir': LaunchConfiguration('record_dir'), 'label': 'base', 'fleet': [''],
                                 'shared_topics': True}],
                    condition=IfCondition(LaunchConfiguration('record')), output='screen')
    # The base station's own nodes find the fleet through the server too.
    local = SetEnvironmentVariable('ROS_DISCOVERY_SERVER', ['127.0.0.1:', LaunchConfiguration('port')])
    return LaunchDescription([*declared, local, server, recorder])
