"""Topic names and message types of the fleet (defaults; the nodes can remap).

=============================================  ==================================  ===========
topic                                          type                                who
=============================================  ==================================  ===========
/<robot>/odom                                  nav_msgs/msg/Odometry               base / fake_robot
/<robot>/ground_truth                          nav_msgs/msg/Odometry               fake_robot (true pose)
/<robot>/cmd_vel                               geometry_msgs/msg/Twist (or         convoy_node
                                               TwistStamped)
/target/pose                                   geometry_msgs/msg/PoseStamped       virtual_target
/target/ground_truth                           geometry_msgs/msg/PoseStamped       virtual_target (true pose)
/<robot>/convoy/desired_velocity               geometry_msgs/msg/Vector3Stamped    convoy_node: u*
/<robot>/convoy/target_velocity_estimate       geometry_msgs/msg/Vector3Stamped    convoy_node: v_hat
/diagnostics                                   diagnostic_msgs/msg/DiagnosticArray convoy_node
=============================================  ==================================  ===========

All positions are in one shared world frame (REP 105 ``map``).
"""

from __future__ import annotations

import math

WORLD_FRAME = 'map'
TARGET_POSE_TOPIC = '/target/pose'
TARGET_TRUTH_TOPIC = '/target/ground_truth'  # the true pose, whatever the faults
DIAGNOSTICS_TOPIC = '/diagnostics'

ODOMETRY = 'nav_msgs/msg/Odometry'
TWIST = 'geometry_msgs/msg/Twist'
TWIST_STAMPED = 'geometry_msgs/msg/TwistStamped'
POSE_STAMPED = 'geometry_msgs/msg/PoseStamped'
VECTOR3_STAMPED = 'geometry_msgs/msg/Vector3Stamped'
DIAGNOSTIC_ARRAY = 'diagnostic_msgs/msg/DiagnosticArray'

# diagnostic_msgs/DiagnosticStatus names of the convoy nodes: 'lttconvoy/<robot>'.
DIAGNOSTIC_PREFIX = 'lttconvoy/'


def odom_topic(robot: str) -> str:
    return f'/{robot}/odom'


def ground_truth_topic(robot: str) -> str:
    """The simulated base's true pose, unaffected by injected faults (like motion capture)."""
    return f'/{robot}/ground_truth'


def cmd_vel_topic(robot: str) -> str:
    return f'/{robot}/cmd_vel'


def desired_velocity_topic(robot: str) -> str:
    return f'/{robot}/convoy/desired_velocity'


def velocity_estimate_topic(robot: str) -> str:
    return f'/{robot}/convoy/target_velocity_estimate'


def child_frame(robot: str) -> str:
    return f'{robot}/base_link'


def diagnostic_values(slack: float, min_barrier: float, fallback: bool, reason: str,
                      status: str) -> dict[str, str]:
    """Key-values of a convoy node's DiagnosticStatus (shared with the node)."""
    return {
        'qp_status': status,
        'slack': f'{slack:.9g}',
        'min_barrier_m': 'inf' if not math.isfinite(min_barrier) else f'{min_barrier:.9g}',
        'fallback': 'true' if fallback else 'false',
        'fallback_reason': reason,
    }
