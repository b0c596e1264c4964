"""``fake_robot``: a simulated AMR standing in for a Scout Mini / Hunter 1.0 base.

Integrates ``cmd_vel`` (geometry_msgs/Twist, or TwistStamped) at ``rate_hz``
and publishes nav_msgs/Odometry in the world frame, like a real base:

* ``model``: 'unicycle' (turns on the spot), 'car_like' (|omega| <= |v| / R_min,
  R_min = wheelbase / tan(max_steering_angle); the speed and the steering
  angle follow the command at most ``max_acceleration`` and
  ``max_steering_rate`` fast) or 'holonomic' (2D or 3D velocity, for UAV-like
  robots);
* stops when commands stop for ``cmd_timeout_s``;
* breaks down at ``breakdown_time_s`` (stops moving for good; with
  ``breakdown_silent`` it also stops publishing);
* ``position_noise_std_m``, ``publish_delay_s`` and ``drop_fraction`` degrade
  its odometry like a lossy link; ``clock_offset_s`` stamps it as a robot
  computer whose clock runs that far ahead (negative: behind) would;
* fault injection for tests (docs/faults.md): from ``odom_freeze_time_s``
  the published pose stays where it was (localization lost; stamps go on,
  the base keeps obeying commands); from ``corrupt_time_s``, for
  ``corrupt_duration_s``, each odometry message is followed by a bad one of
  ``corrupt_kind``: 'nan' (NaN position), 'jump' (50 m away), 'frame' (wrong
  frame_id), 'future' (stamped 10 s ahead) or 'duplicate' (the previous
  message again, then an older one: duplicated and out-of-order stamps).

Whatever the faults, ``/<robot>/ground_truth`` (nav_msgs/Odometry) carries the
true pose, like motion capture, for the analysis.
"""

from __future__ import annotations

import math
import time
from collections import deque
from typing import Any, Sequence

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data

from ..core.errors import NodeStartError
from ..core.nid import integrate_unicycle, limit_command
from ..core.vehicles import HUNTER_1_ACTUATION, SteeringActuator, VehicleLimits
from ..core.vocabulary import RobotModel
from ..recording import schema as topics
from .common import descriptor, run_node

MODELS = tuple(model.value for model in RobotModel)
CORRUPT_KINDS = ('nan', 'jump', 'frame', 'future', 'duplicate')


class FakeRobot(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__('fake_robot', **kwargs)
        self._declare()
        g = lambda name: self.get_parameter(name).value  # noqa: E731
        self.robot = g('robot_name') or self.get_namespace().rstrip('/').rpartition('/')[2]
        self.model = g('model')
        self.dimension = g('dimension')
        pose = [float(x) for x in g('initial_pose')]
        problems = self._problems(pose, g('corrupt_kind'))
        if problems:
            raise NodeStartError('fake_robot: cannot start: ' + '; '.join(problems))
        if self.model == RobotModel.CAR_LIKE:
            self.limits = VehicleLimits.car_like(g('wheelbase'), g('max_steering_angle'), g('max_speed'))
            # Speed and steering follow the commands with limited rates, like the Hunter's.
            self.actuator: SteeringActuator | None = SteeringActuator(
                g('wheelbase'), g('max_steering_angle'), g('max_acceleration'), g('max_steering_rate'))
        else:
            self.limits = VehicleLimits(max_speed=g('max_speed'), max_yaw_rate=g('max_yaw_rate'))
            self.actuator = None
        self.position = np.zeros(3)
        if self.model == RobotModel.HOLONOMIC:
            self.position[:] = pose
            self.yaw = 0.0
        else:
            self.position[:2] = pose[:2]
            self.yaw = pose[2]
        self.command = np.zeros(4)  # vx, vy, vz, omega
        self.command_time = -math.inf
        self.started = time.monotonic()
        self.broken = False
        self.rng = np.random.default_rng(g('seed'))
        self.pending: deque[tuple[float, Odometry]] = deque()
        self.world_frame = g('world_frame')
        stamped = g('cmd_vel_stamped')
        self.create_subscription(TwistStamped if stamped else Twist, topics.CMD_VEL,
                                 self._on_cmd, QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        self.odom_pub = self.create_publisher(Odometry, topics.ODOM, qos_profile_sensor_data)
        self.truth_pub = self.create_publisher(Odometry, topics.GROUND_TRUTH, qos_profile_sensor_data)
        self.frozen_pose: tuple[np.ndarray, float] | None = None
        self.previous: list[Odometry] = []
        self.period = 1.0 / g('rate_hz')
        self.last_step = time.monotonic()
        self.create_timer(self.period, self._step)
        self.spoof_pub: Any = None
        if g('spoof_time_s') >= 0:
            self.create_timer(1.0 / g('spoof_rate_hz'), self._spoof)
        self.get_logger().info(f'fake_robot {self.robot}: {self.model} at {pose}, '
                               f'odometry on {self.odom_pub.topic_name}')

    def _problems(self, pose: list[float], corrupt_kind: str) -> list[str]:
        problems = []
        if not self.robot:
            problems.append('robot_name is empty and the node runs in no namespace: add --ros-args -r __ns:=/robot1')
        if self.model not in MODELS:
            problems.append(f'model must be one of {MODELS}, got {self.model!r}')
        if self.model != RobotModel.HOLONOMIC and self.dimension != 2:
            problems.append(f'model {self.model} needs dimension 2')
        if len(pose) != 3 or not all(math.isfinite(x) for x in pose):
            problems.append(f'initial_pose must be 3 finite numbers, got {pose}')
        if corrupt_kind not in CORRUPT_KINDS:
            problems.append(f'corrupt_kind must be one of {CORRUPT_KINDS}, got {corrupt_kind!r}')
        return problems

    def _declare(self) -> None:
        d = self.declare_parameter
        d('robot_name', '', descriptor("robot name (its frame <robot>/base_link); '' for the last part of the "
                                       'namespace. Topics odom, ground_truth and cmd_vel, relative', read_only=True))
        d('model', 'unicycle', descriptor("'unicycle', 'car_like' or 'holonomic'", read_only=True))
        d('dimension', 2, descriptor('2, or 3 for a holonomic aerial robot', low=2, high=3, integer=True,
                                     read_only=True))
        d('initial_pose', [0.0, 0.0, 0.0], descriptor('[x, y, yaw] (2D) or [x, y, z] (3D holonomic)', unit='m, rad',
                                                      read_only=True))
        d('rate_hz', 50.0, descriptor('integration and odometry rate', unit='Hz', low=1.0, high=1000.0, read_only=True))
        d('cmd_timeout_s', 0.5, descriptor('stop if no command for this long', unit='s', low=0.0))
        d('max_speed', 1.5, descriptor('speed limit', unit='m/s', low=0.0))
        d('max_yaw_rate', 2.0, descriptor('yaw-rate limit (unicycle)', unit='rad/s', low=0.0))
        d('wheelbase', 0.65, descriptor('car_like wheelbase (Hunter 1.0: 0.65)', unit='m', low=0.0))
        d('max_steering_angle', 0.444, descriptor('car_like steering limit (Hunter 1.0: 0.444)', unit='rad',
                                                  low=0.0, high=1.5))
        d('max_acceleration', HUNTER_1_ACTUATION['max_acceleration'],
          descriptor('car_like: how fast the speed follows its command', unit='m/s^2', low=0.0))
        d('max_steering_rate', HUNTER_1_ACTUATION['max_steering_rate'],
          descriptor('car_like: how fast the steering angle follows', unit='rad/s', low=0.0))
        d('cmd_vel_stamped', False, descriptor('subscribe to TwistStamped instead of Twist', read_only=True))
        d('world_frame', topics.WORLD_FRAME, descriptor('frame of the published pose', read_only=True))
        d('breakdown_time_s', -1.0, descriptor('break down this long after start; negative: never', unit='s'))
        d('breakdown_silent', False, descriptor('after breaking down, stop publishing odometry too'))
        d('position_noise_std_m', 0.0, descriptor('Gaussian noise added to the published position', unit='m', low=0.0))
        d('publish_delay_s', 0.0, descriptor('odometry published this much later', unit='s', low=0.0))
        d('clock_offset_s', 0.0, descriptor("the odometry's stamps this far ahead of this node's clock (negative: "
                                            'behind): a robot computer whose clock is off', unit='s',
                                            read_only=True))
        d('drop_fraction', 0.0, descriptor('fraction of odometry messages never sent', low=0.0, high=1.0))
        d('seed', 0, descriptor('seed of the noise and drop generator', integer=True))
        d('odom_freeze_time_s', -1.0, descriptor('from this long after start the published pose freezes; '
                                                  'negative: never', unit='s', read_only=True))
        d('corrupt_time_s', -1.0, descriptor('from this long after start, bad odometry messages follow the '
                                              'good ones; negative: never', unit='s', read_only=True))
        d('corrupt_duration_s', 2.0, descriptor('how long bad messages are sent', unit='s', low=0.0, read_only=True))
        d('corrupt_kind', 'nan', descriptor(f'one of {", ".join(CORRUPT_KINDS)}', read_only=True))
        d('ignore_commands_time_s', -1.0, descriptor('from this long after start the base ignores cmd_vel and '
                                                     'stands (a driver that stopped obeying); negative: never',
                                                     unit='s', read_only=True))
        d('spoof_time_s', -1.0, descriptor('from this long after start a second publisher on the odometry topic '
                                           'sends the true pose shifted by spoof_offset_m, stamped '
                                           'spoof_ahead_s ahead, at spoof_rate_hz; negative: never',
                                           unit='s', read_only=True))
        d('spoof_duration_s', 5.0, descriptor('how long the spoofing lasts', unit='s', low=0.0, read_only=True))
        d('ignore_commands_duration_s', 5.0, descriptor('how long the base ignores cmd_vel', unit='s', low=0.0,
                                                        read_only=True))
        d('spoof_offset_m', 2.2, descriptor('shift of the spoofed pose along x', unit='m', read_only=True))
        d('spoof_ahead_s', 0.45, descriptor('how far ahead the spoofed stamps are', unit='s', read_only=True))
        d('spoof_rate_hz', 100.0, descriptor('rate of the spoofed messages', unit='Hz', low=1.0, high=1000.0,
                                             read_only=True))

    def _on_cmd(self, msg: Any) -> None:
        twist = msg.twist if isinstance(msg, TwistStamped) else msg
        values = np.array([twist.linear.x, twist.linear.y, twist.linear.z, twist.angular.z])
        if not np.all(np.isfinite(values)):
            self.get_logger().error('received a non-finite command: ignored (stopping)',
                                    throttle_duration_sec=2.0)
            values = np.zeros(4)
        self.command = values
        self.command_time = time.monotonic()

    def _step(self) -> None:
        now = time.monotonic()
        dt, self.last_step = now - self.last_step, now
        breakdown = self.get_parameter('breakdown_time_s').value
        if not self.broken and breakdown >= 0 and now - self.started >= breakdown:
            self.broken = True
            self.get_logger().warning(f'{self.robot} broke down: standing still'
                                      + (' and silent' if self.get_parameter('breakdown_silent').value else ''))
        ignore_from = self.get_parameter('ignore_commands_time_s').value
        ignoring = 0 <= ignore_from <= now - self.started < ignore_from + self.get_parameter(
            'ignore_commands_duration_s').value
        moving = (not self.broken and not ignoring
                  and now - self.command_time <= self.get_parameter('cmd_timeout_s').value)
        if moving:
            if self.model == RobotModel.HOLONOMIC:
                velocity = self.command[:3].copy()
                if self.dimension == 2:
                    velocity[2] = 0.0
                speed = float(np.linalg.norm(velocity))
                if speed > self.limits.max_speed:
                    velocity *= self.limits.max_speed / speed
                self.position += velocity * dt
                self.twist = (velocity, 0.0)
            else:
                v, omega = limit_command(float(self.command[0]), float(self.command[3]), self.limits)
                if self.actuator is not None:
                    v, omega = (float(x) for x in self.actuator.step(v, omega, dt))
                self.position[:2], self.yaw = integrate_unicycle(self.position[:2], self.yaw, v, omega, dt)
                self.twist = (np.array([v, 0.0, 0.0]), omega)
        else:
            self.twist = (np.zeros(3), 0.0)
            if self.actuator is not None:
                self.actuator.speed = 0.0  # stopped: it starts again from standstill
        stamp = self.get_clock().now().to_msg()
        # Ground truth, like motion capture: whatever the base or its faults do.
        self.truth_pub.publish(self._odometry(stamp, self.position, self.yaw))
        if self.broken and self.get_parameter('breakdown_silent').value:
            return
        self._publish(now, stamp)

    def _odometry(self, stamp: Any, position: np.ndarray, yaw: float) -> Odometry:
        msg = Odometry()
        msg.header.stamp = stamp
        msg.header.frame_id = self.world_frame
        msg.child_frame_id = topics.child_frame(self.robot)
        position = position.copy()
        if self.dimension == 2:
            position[2] = 0.0
        msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z = (float(x) for x in position)
        msg.pose.pose.orientation.z = math.sin(yaw / 2)
        msg.pose.pose.orientation.w = math.cos(yaw / 2)
        linear, omega = self.twist
        msg.twist.twist.linear.x, msg.twist.twist.linear.y, msg.twist.twist.linear.z = (float(x) for x in linear)
        msg.twist.twist.angular.z = float(omega)
        return msg

    def _publish(self, now: float, stamp: Any) -> None:
        elapsed = now - self.started
        freeze = self.get_parameter('odom_freeze_time_s').value
        position, yaw = self.position, self.yaw
        if 0 <= freeze <= elapsed:
            if self.frozen_pose is None:
                self.frozen_pose = (self.position.copy(), self.yaw)
                self.get_logger().warning(f'{self.robot}: odometry frozen (injected fault)')
            position, yaw = self.frozen_pose
        noise = self.get_parameter('position_noise_std_m').value
        if noise > 0:
            position = position + self.rng.normal(0.0, noise, 3)
        offset_ns = round(self.get_parameter('clock_offset_s').value * 1e9)
        if offset_ns:
            shifted = stamp.sec * 1_000_000_000 + stamp.nanosec + offset_ns
            stamp = Time(sec=shifted // 1_000_000_000, nanosec=shifted % 1_000_000_000)
        msg = self._odometry(stamp, position, yaw)
        outgoing = [msg]
        corrupt = self.get_parameter('corrupt_time_s').value
        if 0 <= corrupt <= elapsed < corrupt + self.get_parameter('corrupt_duration_s').value:
            outgoing += self._corrupted(msg, position, yaw)
        self.previous = (self.previous + [msg])[-3:]
        for message in outgoing:
            if self.rng.random() < self.get_parameter('drop_fraction').value:
                continue
            self.pending.append((now + self.get_parameter('publish_delay_s').value, message))
        while self.pending and self.pending[0][0] <= now:
            self.odom_pub.publish(self.pending.popleft()[1])

    def _spoof(self) -> None:
        """Fault injection: a second source on this robot's odometry topic."""
        elapsed, begin = time.monotonic() - self.started, self.get_parameter('spoof_time_s').value
        if not begin <= elapsed < begin + self.get_parameter('spoof_duration_s').value:
            if self.spoof_pub is not None:  # the spoofer leaves
                self.destroy_publisher(self.spoof_pub)
                self.spoof_pub = None
            return
        if self.spoof_pub is None:
            self.spoof_pub = self.create_publisher(Odometry, topics.ODOM, qos_profile_sensor_data)
            self.get_logger().warning(f'{self.robot}: a second publisher spoofs the odometry (injected fault)')
        ahead_ns = int(self.get_parameter('spoof_ahead_s').value * 1e9) + self.get_clock().now().nanoseconds
        shifted = self.position.copy()
        shifted[0] += self.get_parameter('spoof_offset_m').value
        self.spoof_pub.publish(self._odometry(Time(sec=ahead_ns // 1_000_000_000, nanosec=ahead_ns % 1_000_000_000),
                                              shifted, self.yaw))

    def _corrupted(self, good: Odometry, position: np.ndarray, yaw: float) -> list[Odometry]:
        """Bad copies of ``good`` (fault injection, ``corrupt_kind``); new
        messages, so that ``good`` itself stays intact."""
        kind = self.get_parameter('corrupt_kind').value
        if kind == 'duplicate':  # the last message again, then an older one
            return list(self.previous[-1:]) + list(self.previous[:1])
        stamp = Time(sec=good.header.stamp.sec + (10 if kind == 'future' else 0),
                     nanosec=good.header.stamp.nanosec)
        shifted = position.copy()
        if kind == 'nan':
            shifted[0] = math.nan
        elif kind == 'jump':
            shifted[0] += 50.0
        bad = self._odometry(stamp, shifted, yaw)
        if kind == 'frame':
            bad.header.frame_id = 'wrong_frame'
        return [bad]


def main(args: Sequence[str] | None = None) -> int:
    return run_node(FakeRobot, args)


if __name__ == '__main__':
    raise SystemExit(main())
