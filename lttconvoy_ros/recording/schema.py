"""The recordings' schema: topics, message types, the type store, metadata
keys, and the convoy node's diagnostic keys, levels and states.

Every module that writes or reads a recording, and the node that publishes
its diagnostics, names these; none spells a key or a level itself.

Topics and message types of the fleet. Each robot's nodes run in the robot's
namespace (``/<robot>``, or nested: ``/<fleet>/<robot>``) and name their own
topics relatively; the table shows the simulated fleet's absolute names:

=============================================  ====================================  ===========
topic                                          type                                  who
=============================================  ====================================  ===========
/<robot>/odom                                  nav_msgs/msg/Odometry                 base / fake_robot
/<robot>/ground_truth                          nav_msgs/msg/Odometry                 fake_robot (true pose)
/<robot>/cmd_vel                               geometry_msgs/msg/Twist (or           convoy_node
                                               TwistStamped)
/target/pose                                   geometry_msgs/msg/PoseStamped         virtual_target
/target/ground_truth                           geometry_msgs/msg/PoseStamped         virtual_target (true pose)
/<robot>/convoy/desired_velocity               geometry_msgs/msg/Vector3Stamped      convoy_node: u*
/<robot>/convoy/fleet_state                    sensor_msgs/msg/MultiDOFJointState    convoy_node: pose + u*
/<robot>/convoy/fleet_summary                  sensor_msgs/msg/MultiDOFJointState    convoy_node: the same,
                                                                                     slower (not recorded)
/<robot>/convoy/target_velocity_estimate       geometry_msgs/msg/Vector3Stamped      convoy_node: v_hat
/<robot>/convoy/state                          diagnostic_msgs/msg/DiagnosticArray   convoy_node, every tick
/<robot>/convoy/markers                        visualization_msgs/msg/MarkerArray    convoy_node (RViz)
/<robot>/convoy/enable, /convoy/enable         std_msgs/msg/Bool                     the operator
/diagnostics                                   diagnostic_msgs/msg/DiagnosticArray   convoy_node, 1 Hz
=============================================  ====================================  ===========

All positions are in one shared world frame (REP 105 ``map``).
"""

from __future__ import annotations

import math
from enum import IntEnum
from functools import lru_cache, partial
from typing import Any

from ..core.vocabulary import Choice


@lru_cache(maxsize=1)
def _typestore() -> Any:
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_JAZZY)


def __getattr__(name: str) -> Any:
    """``TYPESTORE``: rosbags' Jazzy message types, with which messages are
    (de)serialized without rclpy. Built on first use: the nodes import this
    module for its names only, and building it takes 0.2 s."""
    if name == 'TYPESTORE':
        return _typestore()
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')


# The scenario a recording was made from, in metadata.yaml custom_data, and
# (written at the start, for a recording that is never finalized) in a file
# of its own beside the MCAP.
SCENARIO_KEY = 'lttconvoy.scenario'
SCENARIO_FILE = 'lttconvoy_scenario.yaml'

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
MULTI_DOF_JOINT_STATE = 'sensor_msgs/msg/MultiDOFJointState'
DIAGNOSTIC_STATUS = 'diagnostic_msgs/msg/DiagnosticStatus'

# diagnostic_msgs/DiagnosticStatus names of the convoy nodes: 'lttconvoy/<robot>'.
DIAGNOSTIC_PREFIX = 'lttconvoy/'


def stamp_ns(stamp: Any) -> int:
    """builtin_interfaces/Time (sec, nanosec) -> integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def robot_topic(robot: str, name: str) -> str:
    """A robot's topic (absolute, under its name): ``/<robot>/<name>``."""
    return f'/{robot}/{name}'


odom_topic = partial(robot_topic, name='odom')
ground_truth_topic = partial(robot_topic, name='ground_truth')
"""The simulated base's true pose, unaffected by injected faults (like motion capture)."""
cmd_vel_topic = partial(robot_topic, name='cmd_vel')
desired_velocity_topic = partial(robot_topic, name='convoy/desired_velocity')
fleet_state_topic = partial(robot_topic, name='convoy/fleet_state')
velocity_estimate_topic = partial(robot_topic, name='convoy/target_velocity_estimate')
controller_state_topic = partial(robot_topic, name='convoy/state')
"""Every control tick: a DiagnosticArray of one status with the keys of :class:`DiagnosticKey`."""

# The convoy node's own topics, relative to its robot's namespace.
ODOM = 'odom'
GROUND_TRUTH = 'ground_truth'
POSE = 'pose'
CMD_VEL = 'cmd_vel'
DESIRED_VELOCITY = 'convoy/desired_velocity'
VELOCITY_ESTIMATE = 'convoy/target_velocity_estimate'
FLEET_STATE = 'convoy/fleet_state'
"""A robot's compact state for the others (``neighbour_transport: fleet_state``):
its base's pose (the one transform, joint ``<robot>/base_link``) and, while
its controller steers it, its u* (the one twist's linear part, m/s)."""
FLEET_SUMMARY = 'convoy/fleet_summary'
"""Every fleet_summary_rate_hz, a copy of one of the robot's fleet states:
what the robots it is not near hear of it."""
CONTROLLER_STATE = 'convoy/state'
MARKERS = 'convoy/markers'
ENABLE = 'convoy/enable'
"""std_msgs/Bool, under a robot's namespace (that robot) and under the fleet's (every robot)."""


def child_frame(robot: str) -> str:
    return f'{robot}/base_link'


class DiagnosticLevel(IntEnum):
    """diagnostic_msgs/DiagnosticStatus levels (the message's byte constants)."""

    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3


class NodeState(Choice):
    """What a convoy node is doing, reported with every diagnostic ('state' key)."""

    STARTING = 'starting'
    DISABLED = 'disabled'
    """Holding the robot (zero commands) until enabled on convoy/enable."""
    RUNNING = 'running'
    STALE_ODOMETRY = 'stale own odometry'
    STALE_TARGET = 'stale target pose'
    FROZEN_ODOMETRY = 'own odometry frozen'
    CONTROL_ERROR = 'control step failed'
    UNTRUSTED_INPUT = 'untrusted input'
    """More than one publisher on a fleet topic, or conflicting message streams."""
    BROKEN = 'broken down'
    """Simulated recordings: the robot stopped for good."""

    @property
    def stopped(self) -> bool:
        """True for the states in which the node sends zero commands (a watchdog stop)."""
        return self not in (NodeState.STARTING, NodeState.RUNNING)


class DiagnosticKey:
    """Keys of a convoy node's DiagnosticStatus values."""

    STATE = 'state'
    QP_STATUS = 'qp_status'
    SLACK = 'slack'
    MIN_BARRIER_M = 'min_barrier_m'
    FALLBACK = 'fallback'
    FALLBACK_REASON = 'fallback_reason'
    ODOM_AGE_S = 'odom_age_s'
    TARGET_AGE_S = 'target_age_s'
    DROPPED_MESSAGES = 'dropped_messages'
    STALE_NEIGHBOURS = 'stale_neighbours'
    NOT_COOPERATING = 'not_cooperating'
    """Neighbours without evidence of a live controller whose base follows it."""
    FULL_RATE = 'full_rate_neighbours'
    """With a fleet summary: the robots heard at the full fleet-state rate (the near ones)."""
    FULL_RATE_SUBSCRIBERS = 'full_rate_subscribers'
    """With a fleet summary: the subscriptions to this robot's full-rate fleet state (a recorder's too)."""
    CLOSEST_BODY_M = 'closest_body_m'
    """The nearest neighbour's body as heard, less how far it may have moved since (m); below r it is reported."""
    TARGET_ROOM_M = 'target_room_m'
    """Inside walls: how far the target is from the nearest wall beyond arena_margin (m); below what the
    standoff ring needs (rho + the look-ahead) it is reported."""
    ACTIVE = 'active'
    BACKING_OUT = 'backing_out'
    """A car-like robot: 'true' while it backs out of a standstill its barriers held it in (core/qp/backing_out)."""
    SOLVE_TIME_US = 'solve_time_us'
    TICK_US = 'tick_us'
    ODOM_TO_CMD_MS = 'odom_to_cmd_ms'
    BROKEN = 'broken'
    # The once-a-second summary on /diagnostics (also STATE, DROPPED_MESSAGES).
    ENABLED = 'enabled'
    ODOM_HZ = 'odometry_hz'
    TARGET_HZ = 'target_hz'
    COMMAND_HZ = 'command_hz'
    FALLBACKS = 'fallbacks'
    LAST_FAULT = 'last_fault'


def diagnostic_values(slack: float, min_barrier: float, fallback: bool, reason: str,
                      status: str) -> dict[str, str]:
    """The controller's key-values of a convoy node's DiagnosticStatus."""
    return {
        DiagnosticKey.QP_STATUS: status,
        DiagnosticKey.SLACK: f'{slack:.9g}',
        DiagnosticKey.MIN_BARRIER_M: 'inf' if not math.isfinite(min_barrier) else f'{min_barrier:.9g}',
        DiagnosticKey.FALLBACK: 'true' if fallback else 'false',
        DiagnosticKey.FALLBACK_REASON: reason,
    }


def controller_state_topics(recording_topics: Any, robots: Any = None) -> list[str]:
    """The topics of a recording with the convoy nodes' per-tick states: each
    robot's convoy/state (every robot's when ``robots`` is None), or
    (recordings of earlier versions) /diagnostics."""
    if robots is None:
        per_robot = sorted(t for t in recording_topics if t.endswith('/' + CONTROLLER_STATE))
    else:
        per_robot = [controller_state_topic(r) for r in robots if controller_state_topic(r) in recording_topics]
    return per_robot or ([DIAGNOSTICS_TOPIC] if DIAGNOSTICS_TOPIC in recording_topics else [])


def diagnostic_robot(status_name: str) -> str | None:
    """The robot a DiagnosticStatus name belongs to ('lttconvoy/<robot>'), or None."""
    if status_name.startswith(DIAGNOSTIC_PREFIX):
        return status_name[len(DIAGNOSTIC_PREFIX):]
    return None
