"""``convoy_node``: one robot's ordering-flexible convoy controller.

Subscribes to every fleet robot's odometry (nav_msgs/Odometry, shared world
frame) and to the target pose (geometry_msgs/PoseStamped, or nav_msgs/Odometry
with ``target_type: odometry``); each control step it estimates the target
velocity, solves the robot's CBF QP, turns u* into a unicycle command through
the NID and publishes ``cmd_vel``.

A step runs when the robot's own odometry arrives, once per control period on
average whatever the odometry rate, so the command leaves straight after the
state it was computed from.
A timer at the control rate steps anyway when own odometry is late; the
watchdogs then send zero commands.

Published, besides ``cmd_vel`` (geometry_msgs/Twist, or TwistStamped with
``cmd_vel_stamped: true``):

* ``/<robot>/convoy/desired_velocity`` (Vector3Stamped): u*, world frame, m/s
* ``/<robot>/convoy/target_velocity_estimate`` (Vector3Stamped): v_hat, m/s
* ``/diagnostics`` (DiagnosticArray): one status ``lttconvoy/<robot>`` per tick
  with qp_status, slack, min_barrier_m, fallback, fallback_reason, odom_age_s,
  target_age_s, stale_neighbours, dropped_messages.

Watchdogs and message checks (each reaction is logged once per change, or
throttled):

* own odometry or target older than ``odom_timeout_s`` / ``target_timeout_s``:
  a zero command, until fresh data arrives;
* a neighbour silent for ``neighbour_timeout_s``: kept at its last position
  (it may be a broken robot standing there) and reported as stale;
* NaN/inf, wrong frame_id, out-of-order or duplicate stamps, stamps more than
  ``future_tolerance_s`` ahead, and jumps faster than ``max_plausible_speed``:
  the message is dropped;
* own odometry that stays put for ``frozen_odom_timeout_s`` while every
  command asks for motion (localization lost): zero commands and an ERROR
  diagnostic, until the odometry moves again;
* every command is checked finite and inside the limits before it is sent.

Only the fleet's own topics are subscribed (``fleet``, ``odom_topic_pattern``,
``neighbour_odom_topic_pattern``, ``target_topic``); README, "Security", says
how to keep anyone else from publishing on them.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, fields
from typing import Any, Sequence

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data

from ..core.errors import ConvoyError
from ..core.estimator import TargetVelocityEstimator
from ..core.nid import VehicleLimits, holonomic_command, limit_command, lookahead_point, unicycle_command
from ..core.params import ConvoyParams, check, from_mapping
from ..core.qp import ConvoyController, Obstacle
from ..recording import topics
from .common import NodeStartError, descriptor, run_node, stamp_ns

# Reliable, as the AgileX drivers subscribe to cmd_vel.
COMMAND_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
STATE_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)

ROBOT_MODELS = ('unicycle', 'car_like', 'holonomic')


@dataclass
class Track:
    """Latest accepted state of one robot."""

    stamp_ns: int
    position: np.ndarray  # (3,) m
    yaw: float            # rad
    received_s: float     # monotonic receive time, s


def yaw_of(q: Any) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


_ALGORITHM = [f for f in fields(ConvoyParams) if f.name not in ('dimension', 'formulation', 'qp_solver')]
_UNITS = {'collision_radius': 'm', 'sensing_radius': 'm', 'eta1': '1/s', 'eta2': 'm',
          'input_limit': 'm/s', 'slack_weight': '-', 'chi1': '1/s', 'chi2': '1/s',
          'lookahead': 'm', 'control_rate_hz': 'Hz', 'estimate_limit_ratio': '-',
          'standoff_radius': 'm', 'keepout_radius': 'm', 'centring_gain': '1/s', 'spreading_gain': '-'}


FROZEN_MOTION_M = 0.01  # a controlled point that moved less than this has not moved


class ConvoyNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__('convoy_node', **kwargs)
        self._declare()
        self.robot = self.get_parameter('robot_name').value
        fleet = list(self.get_parameter('fleet').value)
        problems = []
        if not self.robot:
            problems.append('robot_name is empty: set it to this robot\'s name, e.g. -p robot_name:=robot1')
        if self.robot and self.robot not in fleet:
            problems.append(f'robot_name {self.robot!r} is not in fleet {fleet}: list every robot, '
                            'this one included, e.g. -p fleet:="[robot1, robot2, robot3]"')
        if len(set(fleet)) != len(fleet):
            problems.append(f'fleet has duplicate names: {fleet}')
        self.model = self.get_parameter('robot_model').value
        if self.model not in ROBOT_MODELS:
            problems.append(f'robot_model must be one of {ROBOT_MODELS}, got {self.model!r}')
        self.world_frame = self.get_parameter('world_frame').value
        self.target_type = self.get_parameter('target_type').value
        if self.target_type not in ('pose', 'odometry'):
            problems.append(f"target_type must be 'pose' or 'odometry', got {self.target_type!r}")
        try:
            self.params = self._params_from_ros()
            if self.model != 'holonomic' and self.params.dimension != 2:
                problems.append(f'robot_model {self.model} needs dimension 2')
            self.obstacles = self._obstacles(self.get_parameter('obstacles').value, self.params.dimension)
            self.limits = VehicleLimits(max_speed=self.get_parameter('max_speed').value,
                                        max_yaw_rate=self.get_parameter('max_yaw_rate').value,
                                        min_turning_radius=self.get_parameter('min_turning_radius').value)
        except ConvoyError as exc:
            problems.append(str(exc))
        if problems:
            raise NodeStartError('convoy_node: cannot start:\n  - ' + '\n  - '.join(problems))
        for warning in check(self.params).warnings:
            self.get_logger().warning(warning)

        self.fleet = fleet
        self.others = [name for name in fleet if name != self.robot]
        self.odom_timeout = self.get_parameter('odom_timeout_s').value
        self.target_timeout = self.get_parameter('target_timeout_s').value
        self.neighbour_timeout = self.get_parameter('neighbour_timeout_s').value
        self.max_speed_plausible = self.get_parameter('max_plausible_speed').value
        self.future_tolerance_ns = int(self.get_parameter('future_tolerance_s').value * 1e9)
        self.tracks: dict[str, Track] = {}
        self.target_received_s: float | None = None
        self.dropped = 0
        self._reset_core()

        pattern = self.get_parameter('odom_topic_pattern').value
        neighbour_pattern = self.get_parameter('neighbour_odom_topic_pattern').value or pattern
        for name in fleet:
            topic = (pattern if name == self.robot else neighbour_pattern).format(robot=name)
            self.create_subscription(Odometry, topic,
                                     lambda msg, name=name: self._on_odom(name, msg),
                                     qos_profile_sensor_data)
        target_topic = self.get_parameter('target_topic').value
        target_class = PoseStamped if self.target_type == 'pose' else Odometry
        self.create_subscription(target_class, target_topic, self._on_target, qos_profile_sensor_data)
        cmd_topic = self.get_parameter('cmd_vel_topic_pattern').value.format(robot=self.robot)
        self.stamped = bool(self.get_parameter('cmd_vel_stamped').value)
        self.cmd_pub = self.create_publisher(TwistStamped if self.stamped else Twist, cmd_topic, COMMAND_QOS)
        self.u_pub = self.create_publisher(Vector3Stamped, topics.desired_velocity_topic(self.robot), STATE_QOS)
        self.v_pub = self.create_publisher(Vector3Stamped, topics.velocity_estimate_topic(self.robot), STATE_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS_TOPIC, STATE_QOS)
        self._next_step_ns: int | None = None   # own-odometry stamp at which a step is due
        self.frozen_timeout = self.get_parameter('frozen_odom_timeout_s').value
        self._motion_start: tuple[float, np.ndarray] | None = None
        self._frozen_at: np.ndarray | None = None
        self._last_tick_s = -math.inf
        self.timer = self.create_timer(self.params.control_period_s, self._watchdog)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._state = 'starting'
        self.get_logger().info(
            f'convoy_node for {self.robot} in fleet {fleet}: {self.params.control_rate_hz:g} Hz, '
            f'r={self.params.collision_radius} m, R={self.params.sensing_radius} m, '
            f'zeta={self.params.input_limit} m/s, cmd_vel on {cmd_topic}')

    # -- parameters ----------------------------------------------------------------
    def _declare(self) -> None:
        d = self.declare_parameter
        d('robot_name', '', descriptor('this robot\'s name, as in fleet', read_only=True))
        d('fleet', [''], descriptor('names of every robot of the fleet, this one included', read_only=True))
        d('world_frame', topics.WORLD_FRAME, descriptor('shared world frame of all odometry and the target (REP 105 map)', read_only=True))
        d('odom_topic_pattern', '/{robot}/odom', descriptor('odometry topic of each robot; {robot} is replaced by its name', read_only=True))
        d('neighbour_odom_topic_pattern', '', descriptor("the other robots' odometry topic, if not odom_topic_pattern "
                                                          '(e.g. relayed over the fleet network)', read_only=True))
        d('frozen_odom_timeout_s', 1.0, descriptor('own odometry still for this long while the commands ask '
                                                   'for motion: zero commands (0: never)', unit='s', low=0.0, read_only=True))
        d('cmd_vel_topic_pattern', '/{robot}/cmd_vel', descriptor('command topic; AgileX drivers want /cmd_vel (remap or set it)', read_only=True))
        d('cmd_vel_stamped', False, descriptor('publish geometry_msgs/TwistStamped (ros2_control diff_drive_controller) instead of Twist', read_only=True))
        d('target_topic', topics.TARGET_POSE_TOPIC, descriptor('target pose topic', read_only=True))
        d('target_type', 'pose', descriptor("'pose' (geometry_msgs/PoseStamped) or 'odometry' (nav_msgs/Odometry, its twist used as known velocity)", read_only=True))
        d('robot_model', 'unicycle', descriptor("'unicycle' (Scout Mini), 'car_like' (Hunter 1.0) or 'holonomic' (omnidirectional, UAV)", read_only=True))
        d('dimension', 2, descriptor('2 for ground robots, 3 for aerial', low=2, high=3, integer=True, read_only=True))
        d('formulation', 'faithful', descriptor("'faithful' (the paper's QP) or 'standoff' (README: reaches all three objectives)",
                                                read_only=True))
        d('qp_solver', 'daqp', descriptor("'daqp' (dense exact, default) or 'osqp' (ADMM, certified by an exact "
                                          "active-set solve); README, Performance", read_only=True))
        defaults = ConvoyParams()
        for f in _ALGORITHM:
            d(f.name, float(getattr(defaults, f.name)),
              descriptor(f'ConvoyParams.{f.name} (see lttconvoy_ros.core.params)', unit=_UNITS[f.name], low=0.0))
        d('obstacles', [0.0], descriptor('static obstacles, flattened [x, y, (z,) radius, ...] in the world frame; [] or [0.0] for none', unit='m'))
        d('max_speed', 1.5, descriptor('vehicle speed limit', unit='m/s', low=0.0))
        d('max_yaw_rate', 2.0, descriptor('vehicle yaw-rate limit', unit='rad/s', low=0.0))
        d('min_turning_radius', 0.0, descriptor('0 for robots that turn on the spot; Hunter 1.0: 1.37', unit='m', low=0.0))
        d('odom_timeout_s', 0.5, descriptor('own odometry older than this: zero command', unit='s', low=0.0))
        d('target_timeout_s', 0.5, descriptor('target pose older than this: zero command', unit='s', low=0.0))
        d('neighbour_timeout_s', 1.0, descriptor('a neighbour silent this long is kept at its last position and reported stale', unit='s', low=0.0))
        d('max_plausible_speed', 5.0, descriptor('odometry implying a faster jump is dropped', unit='m/s', low=0.0))
        d('future_tolerance_s', 0.5, descriptor('stamps further ahead of this node\'s clock are dropped', unit='s', low=0.0))

    def _params_from_ros(self, overrides: dict[str, Any] | None = None) -> ConvoyParams:
        values = {f.name: self.get_parameter(f.name).value for f in _ALGORITHM}
        values['dimension'] = self.get_parameter('dimension').value
        values['formulation'] = self.get_parameter('formulation').value
        values['qp_solver'] = self.get_parameter('qp_solver').value
        values.update(overrides or {})
        return from_mapping(values)

    @staticmethod
    def _obstacles(flat: Sequence[float], dimension: int) -> tuple[Obstacle, ...]:
        flat = [float(x) for x in flat]
        if flat in ([], [0.0]):
            return ()
        width = dimension + 1
        if len(flat) % width:
            raise NodeStartError(f'obstacles must be a flat list of {width}-tuples '
                                 f'[centre ({dimension} values), radius], got {len(flat)} numbers')
        return tuple(Obstacle(tuple(flat[k:k + dimension]), flat[k + dimension])
                     for k in range(0, len(flat), width))

    def _on_set_parameters(self, changes: list[Any]) -> SetParametersResult:
        algorithm = {f.name for f in _ALGORITHM}
        overrides = {p.name: p.value for p in changes if p.name in algorithm}
        if not overrides:
            return SetParametersResult(successful=True)
        try:
            params = self._params_from_ros(overrides)
        except ConvoyError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        if params.control_rate_hz != self.params.control_rate_hz:
            return SetParametersResult(successful=False,
                                       reason='control_rate_hz cannot change at runtime: restart the node')
        self.params = params
        self._reset_core()
        self.get_logger().info(f'parameters changed: {overrides}')
        return SetParametersResult(successful=True)

    def _reset_core(self) -> None:
        self.controller = ConvoyController(self.params, self.obstacles,
                                           neighbour_capacity=max(1, len(self.fleet) - 1),
                                           fleet_size=len(self.fleet))
        # A new estimator starts again from the next target message.
        self.estimator = TargetVelocityEstimator(self.params)

    # -- message intake ------------------------------------------------------------
    def _drop(self, why: str) -> None:
        self.dropped += 1
        self.get_logger().warning(f'dropped a message: {why}', throttle_duration_sec=2.0)

    def _check_stamp(self, stamp: int, last: int | None, what: str) -> bool:
        if last is not None and stamp <= last:
            self._drop(f'{what}: stamp not newer than the last one (duplicate or out of order)')
            return False
        if stamp - self.get_clock().now().nanoseconds > self.future_tolerance_ns:
            self._drop(f'{what}: stamp in the future')
            return False
        return True

    def _on_odom(self, name: str, msg: Odometry) -> None:
        if msg.header.frame_id != self.world_frame:
            self._drop(f'{name} odometry in frame {msg.header.frame_id!r}, expected {self.world_frame!r}')
            return
        p = msg.pose.pose.position
        position = np.array([p.x, p.y, p.z], dtype=float)
        yaw = yaw_of(msg.pose.pose.orientation)
        if not (np.all(np.isfinite(position)) and math.isfinite(yaw)):
            self._drop(f'{name} odometry has NaN/inf')
            return
        stamp = stamp_ns(msg.header.stamp)
        last = self.tracks.get(name)
        if not self._check_stamp(stamp, None if last is None else last.stamp_ns, f'{name} odometry'):
            return
        if last is not None:
            dt = (stamp - last.stamp_ns) * 1e-9
            if np.linalg.norm(position - last.position) > self.max_speed_plausible * dt + 0.05:
                self._drop(f'{name} odometry jumped {np.linalg.norm(position - last.position):.2f} m '
                           f'in {dt:.3f} s (max_plausible_speed {self.max_speed_plausible} m/s)')
                return
        self.tracks[name] = Track(stamp, position, yaw, time.monotonic())
        if name == self.robot:
            self._step_if_due(stamp)

    def _step_if_due(self, stamp: int) -> None:
        """Step on own odometry once per control period on average, whatever
        the odometry rate: each step is due one period after the previous
        one was due (10 % early accepted: stamps jitter)."""
        period_ns = int(self.params.control_period_s * 1e9)
        due = self._next_step_ns
        if due is not None and stamp < due - period_ns // 10:
            return
        # Far behind (a gap in odometry): restart the schedule from now.
        self._next_step_ns = stamp + period_ns if due is None or stamp - due > period_ns else due + period_ns
        self._tick()

    def _watchdog(self) -> None:
        """Step on the timer when own odometry has not triggered one for 1.5 periods."""
        if time.monotonic() - self._last_tick_s > 1.5 * self.params.control_period_s:
            self._tick()

    def _on_target(self, msg: Any) -> None:
        if msg.header.frame_id != self.world_frame:
            self._drop(f'target in frame {msg.header.frame_id!r}, expected {self.world_frame!r}')
            return
        pose = msg.pose.pose if self.target_type == 'odometry' else msg.pose
        position = np.array([pose.position.x, pose.position.y, pose.position.z])[:self.params.dimension]
        velocity = None
        if self.target_type == 'odometry':
            t = msg.twist.twist.linear
            velocity = np.array([t.x, t.y, t.z])[:self.params.dimension]
            if not np.all(np.isfinite(velocity)):
                velocity = None
        if not np.all(np.isfinite(position)):
            self._drop('target pose has NaN/inf')
            return
        stamp = stamp_ns(msg.header.stamp)
        if not self._check_stamp(stamp, self.estimator.last_stamp_ns, 'target'):
            return
        self.estimator.update(stamp, position, known_velocity=velocity)
        self.target_received_s = time.monotonic()

    # -- control tick ----------------------------------------------------------------
    def _point(self, track: Track) -> np.ndarray:
        n = self.params.dimension
        if self.model == 'holonomic':
            return track.position[:n].copy()
        return lookahead_point(track.position[:2], track.yaw, self.params.lookahead)

    def _set_state(self, state: str, message: str) -> None:
        if state != self._state:
            # rclpy forbids one call site logging at two severities.
            if state == 'running':
                self.get_logger().info(message)
            else:
                self.get_logger().warning(message)
            self._state = state

    def _tick(self) -> None:
        now_s = time.monotonic()
        self._last_tick_s = now_s
        own = self.tracks.get(self.robot)
        odom_age = math.inf if own is None else now_s - own.received_s
        target_age = math.inf if self.target_received_s is None else now_s - self.target_received_s
        values = {'odom_age_s': f'{odom_age:.3f}', 'target_age_s': f'{target_age:.3f}',
                  'dropped_messages': str(self.dropped)}
        if odom_age > self.odom_timeout or target_age > self.target_timeout:
            what = 'own odometry' if odom_age > self.odom_timeout else 'target pose'
            self._set_state(f'stale {what}', f'{what} older than its timeout: sending zero commands')
            self.publish_stop()
            self._diagnose(DiagnosticStatus.WARN, f'stopped: stale {what}', values)
            return
        stale = [name for name in self.others if name in self.tracks
                 and now_s - self.tracks[name].received_s > self.neighbour_timeout]
        n = self.params.dimension
        position = self._point(own)
        fresh = [self._point(self.tracks[name]) for name in self.others
                 if name in self.tracks and name not in stale]
        silent = [self._point(self.tracks[name]) for name in stale]
        stamp = self.get_clock().now().nanoseconds
        target = self.estimator.predicted_target(stamp)
        v_hat = self.estimator.velocity()
        try:
            if self.params.formulation == 'standoff':
                # Silent robots are static (maybe broken): avoided, not centred on.
                moving = np.array(fresh).reshape(-1, n)
                result = self.controller.step(position, moving, target, v_hat,
                                              static_neighbours=np.array(silent).reshape(-1, n),
                                              centroid=np.vstack([position[None, :], moving]).mean(axis=0))
            else:
                # The paper's controller: every robot is a neighbour, a silent
                # one at its last position.
                result = self.controller.step(position, np.array(fresh + silent).reshape(-1, n), target, v_hat)
        except ConvoyError as exc:  # validated inputs: should not happen, never crash
            self._set_state('error', f'control step failed: {exc}; sending zero commands')
            self.publish_stop()
            self._diagnose(DiagnosticStatus.ERROR, f'control step failed: {exc}', values)
            return
        if self._odometry_frozen(now_s, position, result.u):
            self._set_state('own odometry frozen', 'own odometry does not move although the robot is '
                            'commanded to (localization lost?): sending zero commands')
            self.publish_stop()
            self._diagnose(DiagnosticStatus.ERROR, 'stopped: own odometry frozen while commanding motion', values)
            return
        self._set_state('running', 'receiving odometry and target: convoying')
        self._publish_command(result.u, own.yaw)
        sent_s = time.monotonic()
        self._publish_vector(self.u_pub, stamp, result.u)
        self._publish_vector(self.v_pub, stamp, v_hat)
        values.update(topics.diagnostic_values(result.slack, result.min_barrier, result.fallback,
                                               result.reason, result.status))
        values['stale_neighbours'] = ','.join(stale)
        values['active'] = ','.join(result.active)
        values['solve_time_us'] = f'{result.solve_time_s * 1e6:.1f}'
        # Timing of this tick: its compute time, and how old the own odometry
        # it used was when the command left (receive -> cmd_vel out).
        values['tick_us'] = f'{(sent_s - now_s) * 1e6:.1f}'
        values['odom_to_cmd_ms'] = f'{(sent_s - own.received_s) * 1e3:.3f}'
        level = DiagnosticStatus.WARN if (result.fallback or stale) else DiagnosticStatus.OK
        message = result.reason if result.fallback else (f'stale neighbours: {stale}' if stale else 'ok')
        self._diagnose(level, message, values)

    def _odometry_frozen(self, now_s: float, point: np.ndarray, u: np.ndarray) -> bool:
        """True while the own controlled point has stayed put (< 1 cm) for
        ``frozen_odom_timeout_s`` although every command asked it to move at
        more than a quarter of zeta; cleared when the odometry moves again."""
        if self.frozen_timeout <= 0:
            return False
        if self._frozen_at is not None:
            if np.linalg.norm(point - self._frozen_at) <= FROZEN_MOTION_M:
                return True
            self._frozen_at = None
            self.get_logger().info('own odometry moves again: resuming')
        if np.max(np.abs(u)) < 0.25 * self.params.input_limit:
            self._motion_start = None
            return False
        if self._motion_start is None or np.linalg.norm(point - self._motion_start[1]) > FROZEN_MOTION_M:
            self._motion_start = (now_s, point.copy())
            return False
        if now_s - self._motion_start[0] >= self.frozen_timeout:
            self._frozen_at, self._motion_start = point.copy(), None
            return True
        return False

    def _publish_command(self, u: np.ndarray, yaw: float) -> None:
        twist = Twist()
        if self.model == 'holonomic':
            command = holonomic_command(u, self.limits)
            command = np.clip(command, -self.params.input_limit, self.params.input_limit)
            twist.linear.x, twist.linear.y = float(command[0]), float(command[1])
            if len(command) > 2:
                twist.linear.z = float(command[2])
        else:
            v, omega = unicycle_command(u, yaw, self.params.lookahead)
            v, omega = limit_command(v, omega, self.limits)
            twist.linear.x, twist.angular.z = v, omega
        values = [twist.linear.x, twist.linear.y, twist.linear.z, twist.angular.z]
        if not all(math.isfinite(x) for x in values):
            self.get_logger().error('computed a non-finite command; sending zero instead')
            twist = Twist()
        self._send(twist)

    def _send(self, twist: Twist) -> None:
        if self.stamped:
            msg = TwistStamped()
            msg.header.stamp = self.get_clock().now().to_msg()
            msg.header.frame_id = topics.child_frame(self.robot)
            msg.twist = twist
            self.cmd_pub.publish(msg)
        else:
            self.cmd_pub.publish(twist)

    def publish_stop(self) -> None:
        """Send a zero command (watchdogs, shutdown)."""
        self._send(Twist())
        # Standing still by order is not frozen odometry: the motion window restarts.
        self._motion_start = None

    def _publish_vector(self, publisher: Any, stamp: int, values: np.ndarray) -> None:
        msg = Vector3Stamped()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp), 1_000_000_000)
        msg.header.frame_id = self.world_frame
        padded = list(values) + [0.0] * (3 - len(values))
        msg.vector.x, msg.vector.y, msg.vector.z = (float(x) for x in padded)
        publisher.publish(msg)

    def _diagnose(self, level: int, message: str, values: dict[str, str]) -> None:
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        status = DiagnosticStatus(level=level, name=topics.DIAGNOSTIC_PREFIX + self.robot, message=message,
                                  hardware_id=self.robot)
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        array.status = [status]
        self.diag_pub.publish(array)


def main(args: Sequence[str] | None = None) -> int:
    def shutdown(node: Any) -> None:
        node.publish_stop()
        node.get_logger().info('shutting down: sent a last zero command')
    return run_node(ConvoyNode, args, on_shutdown=shutdown, events_executor=True)


if __name__ == '__main__':
    raise SystemExit(main())
