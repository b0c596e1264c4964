"""The convoy node's message types, QoS, subscriptions and publishers.

The fleet's poses, the target and the neighbours' u* arrive raw and are read
by :mod:`.wire` (rclpy's conversion of each message to Python objects cost
more than the control step).
"""

from __future__ import annotations

from functools import partial
from typing import Any, Callable

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, Twist, TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import MultiDOFJointState
from std_msgs.msg import Bool
from visualization_msgs.msg import MarkerArray

from ..core.watchdogs import PublishSchedule
from ..recording import schema
from .convoy_parameters import POSE_TYPES
from .wire import WireError, read_fleet_state, read_pose, read_vector

# Reliable, as the AgileX drivers subscribe to cmd_vel.
COMMAND_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
STATE_QOS = COMMAND_QOS
# Enable/stop: reliable and latched, so a node started later gets the last word.
ENABLE_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
SUMMARY_PERIOD_S = 1.0
MARKER_PERIOD_S = 0.5
FULL_RATE_CHECK_PERIOD_S = 0.25  # how often a node with a fleet summary reviews whom it hears at the full rate
POSE_MESSAGES = {'odometry': Odometry, 'pose_with_covariance': PoseWithCovarianceStamped}
"""pose_type -> the robots' pose message."""
TARGET_MESSAGES = {'pose': PoseStamped, 'pose_with_covariance': PoseWithCovarianceStamped, 'odometry': Odometry}
"""target_type -> the target's message."""


def _raw(node: Any, what: str, read: Callable[[bytes], Any], handle: Callable[[Any], None]) -> Callable[[bytes], None]:
    """A raw subscription's callback: ``read`` the bytes, then ``handle`` what
    they hold; bytes that do not parse are dropped and counted. Once a stop
    is requested it does nothing: on a machine too busy to keep up, the
    messages queued by then would hold the node in its spin past its stop
    deadline."""
    def callback(data: bytes) -> None:
        if node.stop_requested():
            return
        try:
            message = read(data)
        except WireError as exc:
            node._refuse(f'{what}: {exc}')
            return
        handle(message)
    return callback


def _u_star(data: bytes) -> tuple[float, float, float]:
    """A neighbour's u* (m/s), from its Vector3Stamped."""
    return read_vector(data).vector


def _subscribe_fleet(node: Any, neighbour_pose_topic: str) -> list[str]:
    """The subscriptions to the fleet's poses (or fleet states and summaries);
    the topics only the fleet may publish on."""
    own_topic = POSE_TYPES[node.pose_type]
    neighbour_topic = neighbour_pose_topic or own_topic
    pose_message = POSE_MESSAGES[node.pose_type]
    guarded = []
    compact = node.neighbour_transport == 'fleet_state'
    node.full_rate, node.full_rate_heard_s = {}, {}  # subscriptions to full-rate fleet states; last heard (s)
    for name in node.fleet:
        if compact and name != node.robot:
            guarded.append(node.robot_topic(name, schema.FLEET_STATE))
            if node.summary_period_s:  # the full rate while near (FullRateRange), this always
                guarded.append(node.create_subscription(
                    MultiDOFJointState, node.robot_topic(name, schema.FLEET_SUMMARY),
                    _raw(node, f'{name} fleet summary', read_fleet_state, partial(node._on_fleet_summary, name)),
                    qos_profile_sensor_data, raw=True).topic_name)
            else:
                subscribe_full_rate(node, name)
            continue
        topic = own_topic if name == node.robot else node.robot_topic(name, neighbour_topic)
        subscription = node.create_subscription(
            pose_message, topic, _raw(node, f'{name} pose', partial(read_pose, layout=node.pose_type),
                                      partial(node._on_pose, name)), qos_profile_sensor_data, raw=True)
        guarded.append(subscription.topic_name)
        if name == node.robot:
            node.own_pose_topic = subscription.topic_name
    return guarded


def create_interfaces(node: Any) -> None:
    """The convoy node's subscriptions, publishers and timers (its attributes)."""
    g = node._value
    compact = node.neighbour_transport == 'fleet_state'
    guarded = _subscribe_fleet(node, g('neighbour_pose_topic'))
    target_topic = g('target_topic') or f'{node.fleet_namespace}/target/pose'
    subscription = node.create_subscription(
        TARGET_MESSAGES[node.target_type], target_topic,
        _raw(node, 'target', partial(read_pose, layout=node.target_type), node._on_target), qos_profile_sensor_data,
        raw=True)
    guarded.append(subscription.topic_name)
    # The neighbours' u*: the evidence that their controllers are alive (in their fleet state if compact).
    for name in [] if compact else node.view.others:
        node.create_subscription(
            Vector3Stamped, node.robot_topic(name, schema.DESIRED_VELOCITY),
            _raw(node, f'{name} u*', _u_star, partial(node._on_neighbour_command, name)),
            STATE_QOS, raw=True)
    node.enable_topics = []
    for topic in (schema.ENABLE, f'{node.fleet_namespace}/{schema.ENABLE}'):
        node.enable_topics.append(node.create_subscription(Bool, topic, node._on_enable, ENABLE_QOS).topic_name)
    node.stamped = bool(g('cmd_vel_stamped'))
    node.cmd_pub = node.create_publisher(TwistStamped if node.stamped else Twist, schema.CMD_VEL, COMMAND_QOS)
    node.cmd_topic = node.cmd_pub.topic_name
    node.u_pub = node.create_publisher(Vector3Stamped, schema.DESIRED_VELOCITY, STATE_QOS)
    # Best effort, as the poses: over WiFi an old state is better lost than resent.
    node.fleet_state_pub = node.create_publisher(MultiDOFJointState, schema.FLEET_STATE, qos_profile_sensor_data) \
        if compact else None
    node.fleet_summary_pub = node.create_publisher(MultiDOFJointState, schema.FLEET_SUMMARY,
                                                   qos_profile_sensor_data) if node.summary_period_s else None
    node._fleet_state_stamp_ns = -1  # the own pose's stamp in the last fleet state sent
    node.v_pub = node.create_publisher(Vector3Stamped, schema.VELOCITY_ESTIMATE, STATE_QOS)
    node.state_pub = node.create_publisher(DiagnosticArray, schema.CONTROLLER_STATE, STATE_QOS)
    state_rate_hz = g('state_rate_hz')
    # convoy/state and v_hat every state period (0: every tick; half a tick early is on time), and a change at once.
    node.state_schedule = PublishSchedule(1.0 / state_rate_hz if state_rate_hz > 0 else 0.0,
                                          0.5 * node.params.control_period_s)
    node._report_due, node._last_report = True, None
    node.summary_pub = node.create_publisher(DiagnosticArray, schema.DIAGNOSTICS_TOPIC, STATE_QOS)
    node.marker_pub = node.create_publisher(MarkerArray, schema.MARKERS, STATE_QOS)
    node.timer = node.create_timer(node.params.control_period_s, node._watchdog)
    # Topics only the fleet may publish on, checked once a second for a second publisher.
    node.guarded = guarded
    node.duplicated: list[str] = []
    node.create_timer(1.0, node._check_publishers)
    node.create_timer(SUMMARY_PERIOD_S, node._publish_summary)
    node.create_timer(MARKER_PERIOD_S, node._publish_markers)
    if node.summary_period_s:
        node.create_timer(FULL_RATE_CHECK_PERIOD_S, node._update_full_rate)


def subscribe_full_rate(node: Any, name: str) -> None:
    """Hear robot ``name``'s fleet state at the full rate (``node.full_rate``)."""
    node.full_rate[name] = node.create_subscription(
        MultiDOFJointState, node.robot_topic(name, schema.FLEET_STATE),
        _raw(node, f'{name} fleet state', read_fleet_state, partial(node._on_fleet_state, name)),
        qos_profile_sensor_data, raw=True)
