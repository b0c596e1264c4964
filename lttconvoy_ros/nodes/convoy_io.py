"""The convoy node's message types, QoS and publishers.

The fleet's poses, the target and the neighbours' u* arrive raw and are read
by :mod:`.wire` (rclpy's conversion of each message to Python objects cost
more than the control step).
"""

from __future__ import annotations

from typing import Any, Callable

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, Twist, TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from visualization_msgs.msg import MarkerArray

from ..recording import schema
from .wire import WireError, read_vector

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


def raw_callback(what: str, read: Callable[[bytes], Any], handle: Callable[[Any], None],
                 refuse: Callable[[str], None], stop_requested: Callable[[], bool]) -> Callable[[bytes], None]:
    """A raw subscription's callback: ``read`` the bytes, then ``handle``
    what they hold; bytes that do not parse are ``refuse``d (dropped and
    counted). Once a stop is requested it does nothing: on a machine too
    busy to keep up, the messages queued by then would hold the node in its
    spin past its stop deadline."""
    def callback(data: bytes) -> None:
        if stop_requested():
            return
        try:
            message = read(data)
        except WireError as exc:
            refuse(f'{what}: {exc}')
            return
        handle(message)
    return callback


def read_u_star(data: bytes) -> tuple[float, float, float]:
    """A neighbour's u* (m/s), from its Vector3Stamped."""
    return read_vector(data).vector


class ConvoyPublishers:
    """What the convoy node publishes besides its fleet state (:mod:`.convoy_transport`)."""

    def __init__(self, node: Node, stamped: bool, fleet_namespace: str = '') -> None:
        """``stamped``: cmd_vel as TwistStamped instead of Twist; the markers
        also go to ``<fleet_namespace>/convoy/markers``, where every robot's
        meet (one topic for the shipped RViz and Foxglove views)."""
        self.stamped = stamped
        self.cmd = node.create_publisher(TwistStamped if stamped else Twist, schema.CMD_VEL, COMMAND_QOS)
        self.u_star = node.create_publisher(Vector3Stamped, schema.DESIRED_VELOCITY, STATE_QOS)
        self.v_hat = node.create_publisher(Vector3Stamped, schema.VELOCITY_ESTIMATE, STATE_QOS)
        self.state = node.create_publisher(DiagnosticArray, schema.CONTROLLER_STATE, STATE_QOS)
        self.summary = node.create_publisher(DiagnosticArray, schema.DIAGNOSTICS_TOPIC, STATE_QOS)
        self.markers = node.create_publisher(MarkerArray, schema.MARKERS, STATE_QOS)
        self.fleet_markers = node.create_publisher(MarkerArray, f'{fleet_namespace}/{schema.MARKERS}', STATE_QOS)
