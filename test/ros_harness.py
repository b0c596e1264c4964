"""In-process node test harness with real rclpy: each test its own Context,
an executor spinning in a daemon thread, waits on conditions with deadlines.
Imported only by the DDS tests (it imports rclpy)."""

from __future__ import annotations

import math
import threading
import time
from contextlib import contextmanager
from typing import Any, Callable, Iterator

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data

from lttconvoy_ros.nodes.convoy_node import ConvoyNode
from lttconvoy_ros.nodes.fake_robot import FakeRobot


def wait_for(condition: Callable[[], Any], timeout_s: float = 10.0, what: str = 'condition') -> Any:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.02)
    raise AssertionError(f'timed out after {timeout_s} s waiting for {what}')


class Ros:
    def __init__(self, events_executor: bool = False) -> None:
        """``events_executor``: spin with rclpy's events executor, as
        ``convoy_node`` does. It does not let another thread create
        entities while it spins: make the nodes, publishers and timers
        first, then :meth:`start` it."""
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.executor = (EventsExecutor if events_executor else SingleThreadedExecutor)(context=self.context)
        self.nodes: list[Any] = []
        self.outsiders = 0
        self.probe = rclpy.create_node('probe', context=self.context)
        self.add(self.probe)
        self.stopping = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        if not events_executor:
            self.start()

    def start(self) -> None:
        self.thread.start()

    def _spin(self) -> None:
        while not self.stopping.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    def add(self, node: Any) -> Any:
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    @contextmanager
    def outside_publisher(self, msg_type: Any, topic: str, qos: Any) -> Iterator[Any]:
        """A publisher on a node of its own that no executor spins, destroyed
        on leaving: destroying a publisher of a node the executor is spinning
        races with the executor's wait set (its spin thread dies)."""
        self.outsiders += 1
        node = rclpy.create_node(f'outside{self.outsiders}', context=self.context)
        try:
            yield node.create_publisher(msg_type, topic, qos)
        finally:
            node.destroy_node()

    def close(self) -> None:
        self.stopping.set()
        if self.thread.is_alive():
            self.thread.join(timeout=5)
        assert not self.thread.is_alive()
        self.executor.shutdown(timeout_sec=5)
        for node in self.nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def odometry(node: Any, x: float, y: float, yaw: float = 0.0, frame: str = 'map') -> Odometry:
    msg = Odometry()
    msg.header.stamp = node.get_clock().now().to_msg()
    msg.header.frame_id = frame
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    return msg


def target_pose(node: Any, x: float, y: float) -> PoseStamped:
    msg = PoseStamped()
    msg.header.stamp = node.get_clock().now().to_msg()
    msg.header.frame_id = 'map'
    msg.pose.position.x, msg.pose.position.y = x, y
    return msg


class Feeder:
    """Publishes the fleet's odometry and the target from the probe node."""

    def __init__(self, ros: Ros, positions: dict[str, tuple[float, float]], fleet_namespace: str = '',
                 pose_type: Any = Odometry, frame: str = 'map') -> None:
        """Robots' poses under ``<fleet_namespace>/<name>/odom`` (or ``pose``
        with ``pose_type`` PoseWithCovarianceStamped), in ``frame``."""
        self.ros = ros
        self.frame = frame
        self.pose_type = pose_type
        self.positions = dict(positions)
        self.silent: set[str] = set()
        leaf = 'odom' if pose_type is Odometry else 'pose'
        self.pubs = {name: ros.probe.create_publisher(pose_type, f'{fleet_namespace}/{name}/{leaf}',
                                                      qos_profile_sensor_data) for name in positions}
        self.target = ros.probe.create_publisher(PoseStamped, f'{fleet_namespace}/target/pose', qos_profile_sensor_data)
        self.target_silent = False
        # Stand-ins for the neighbours' convoy nodes: u* = 0, the evidence that they are alive.
        self.commands = {name: ros.probe.create_publisher(
            Vector3Stamped, f'{fleet_namespace}/{name}/convoy/desired_velocity', 10) for name in positions}
        self.hung: set[str] = set()
        self.timer = ros.probe.create_timer(0.05, self.publish)

    def publish(self) -> None:
        for name, (x, y) in self.positions.items():
            if name not in self.silent:
                self.pubs[name].publish(self.pose(x, y))
            if name not in self.silent | self.hung:
                command = Vector3Stamped()
                command.header.stamp = self.ros.probe.get_clock().now().to_msg()
                self.commands[name].publish(command)
        if not self.target_silent:
            target = target_pose(self.ros.probe, 1.0, 1.0)
            target.header.frame_id = self.frame
            self.target.publish(target)

    def pose(self, x: float, y: float) -> Any:
        msg = odometry(self.ros.probe, x, y, frame=self.frame)
        if self.pose_type is Odometry:
            return msg
        pose = PoseWithCovarianceStamped()
        pose.header, pose.pose.pose = msg.header, msg.pose.pose
        return pose


def collect(ros: Ros, msg_type: Any, topic: str) -> list[Any]:
    received: list[Any] = []
    # Best effort matches both reliable and best-effort publishers.
    ros.probe.create_subscription(msg_type, topic, received.append, qos_profile_sensor_data)
    return received


def convoy_node(ros: Ros, **extra: Any) -> ConvoyNode:
    # The Feeder's robots never move: off, the frozen-odometry watchdog would stop the node.
    extra.setdefault('frozen_odom_timeout_s', 0.0)
    # Unicycles: r holds between bodies only with R >= r + 2 lookahead + eta2.
    extra.setdefault('sensing_radius', 4.4)
    # These tests are about convoying: enabled from the start (the enable step has tests of its own).
    extra.setdefault('start_enabled', True)
    namespace = extra.pop('namespace', '/a')
    overrides = [Parameter('fleet', value=['a', 'b', 'c'])]
    overrides += [Parameter(k, value=v) for k, v in extra.items()]
    return ros.add(ConvoyNode(context=ros.context, namespace=namespace, parameter_overrides=overrides))


FLEET = {'a': (0.0, 0.0), 'b': (3.0, 0.0), 'c': (0.0, 3.0)}


def status_of(array: DiagnosticArray) -> dict[str, str]:
    return {kv.key: kv.value for kv in array.status[0].values}


def fake_robot(ros: Ros, **extra: Any) -> FakeRobot:
    overrides = [Parameter('robot_name', value='r1')] + [Parameter(k, value=v) for k, v in extra.items()]
    return ros.add(FakeRobot(context=ros.context, namespace='/r1', parameter_overrides=overrides))


def wait_for_more(messages: list[Any], count: int, timeout_s: float = 10.0) -> None:
    """An observation window measured in messages, not seconds: wait until
    ``count`` more have arrived."""
    start = len(messages)
    wait_for(lambda: len(messages) >= start + count, timeout_s, f'{count} more messages')


def record_steps(node: Any) -> list[dict[str, int]]:
    """How many moving and static neighbours each control step hands the QP."""
    calls: list[dict[str, int]] = []
    step = node.controller.step

    def recording_step(*args: Any, **kwargs: Any) -> Any:
        calls.append({'moving': len(args[1]), 'static': len(kwargs.get('static_neighbours', ()))})
        return step(*args, **kwargs)
    node.controller.step = recording_step
    return calls
