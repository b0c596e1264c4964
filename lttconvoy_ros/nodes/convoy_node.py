"""``convoy_node``: one robot's ordering-flexible convoy controller.

Runs in its robot's namespace (``ros2 run lttconvoy_ros convoy_node --ros-args
-r __ns:=/scout2 --params-file fleet.yaml``); the robot's name is the last
part of the namespace, and the robots' namespaces share a parent, the fleet
namespace (``/``, or ``/fleet`` for ``/fleet/scout2``). It hears its own pose
(``odom``: Odometry; or ``pose``: PoseWithCovarianceStamped), the other
robots' under ``<fleet namespace>/<name>/`` (their odometry and u*, or with
``neighbour_transport: fleet_state`` their compact fleet state), the target
and the enable topics, and publishes ``cmd_vel``, u*, v_hat, the per-tick
state (or at ``state_rate_hz``), its fleet state, RViz markers and a
summary on ``/diagnostics`` (the table in :mod:`lttconvoy_ros.recording.schema`).

One clock: the node's (ROS time; ``/clock`` with ``use_sim_time``) for ages,
timers and stamps. Every robot's clock must agree with it to well under
``future_tolerance_s`` (chrony or NTP on every robot): a stamp further ahead
is dropped and counted, and the summary names the last one.

A step runs when the robot's own pose arrives, once per control period on
average; a timer steps anyway when it is late. Decisions on incoming data
are :mod:`lttconvoy_ros.core.fleet_view`'s. Reactions: not yet heard (the
own pose, the target; any fleet robot for up to ``startup_wait_s``), not
enabled, own pose or target older than its timeout, a frozen own pose, a
second publisher on a fleet topic or a failed step: zero commands, the state
named in the diagnostics; a silent neighbour is kept at its last position
and reported stale; NaN/inf, wrong frame, invalid quaternion, old, duplicate
or future stamps and implausible jumps: dropped and counted. Every command
is finite and inside the limits.
"""

from __future__ import annotations

from functools import cached_property, partial
from typing import Any, Callable, Sequence

import numpy as np
from geometry_msgs.msg import Vector3Stamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from std_msgs.msg import Bool

from ..core.errors import ConvoyError, NodeStartError
from ..core.fleet_view import FleetView, Track, ViewLimits
from ..core.full_rate import FullRateRange
from ..core.geometry import arena_from_flat
from ..core.kalman import make_target_estimator
from ..core.nid import lookahead_point, vehicle_command
from ..core.params import check
from ..core.qp import ConvoyController
from ..core.qp.standoff import ring_room, room_problem, wall_room
from ..core.vocabulary import RobotModel
from ..core.watchdogs import FrozenOdometryDetector, PublishSchedule, StartupWait, StepSchedule
from ..recording import schema
from ..recording.schema import DiagnosticKey as Key
from ..recording.schema import DiagnosticLevel, NodeState
from .common import run_node
from .convoy_intake import TARGET, MessageIntake
from .convoy_io import (
    ENABLE_QOS,
    MARKER_PERIOD_S,
    POSE_MESSAGES,
    STATE_QOS,
    SUMMARY_PERIOD_S,
    TARGET_MESSAGES,
    ConvoyPublishers,
    raw_callback,
    read_u_star,
)
from .convoy_parameters import (
    POSE_TYPES,
    SETTINGS_INPUTS,
    NodeSettings,
    declare_parameters,
    fleet_models,
    identity_problems,
    namespace_problems,
    settings_from_values,
    speed_bounds,
)
from .convoy_reports import Summary
from .convoy_transport import FleetLink, transport_config
from .markers import view_markers
from .rclpy_internals import parameter_overrides
from .wire import (
    WirePose,
    read_pose,
    write_diagnostics,
    write_twist,
    write_twist_stamped,
    write_vector,
)


class ConvoyNode(Node):
    """One robot's convoy controller, composed of its parameters' meaning
    (:class:`~.convoy_parameters.NodeSettings`), its message gate
    (:class:`~.convoy_intake.MessageIntake`), its fleet transport
    (:class:`~.convoy_transport.FleetLink`), its publishers
    (:class:`~.convoy_io.ConvoyPublishers`) and the ROS-free core: the
    fleet view, the estimator and the controller."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('convoy_node', **kwargs)
        declare_parameters(self)
        g = self._value
        self.robot, self.fleet_namespace, problems = namespace_problems(self.get_namespace(), g('robot_name'))
        self.fleet_namespace = g('fleet_namespace').rstrip('/') or self.fleet_namespace
        fleet, self.model = list(g('fleet')), g('robot_model')
        self.world_frame, self.target_type, self.pose_type = g('world_frame'), g('target_type'), g('pose_type')
        problems += identity_problems(self.robot, fleet, self.model, self.target_type, self.pose_type)
        models, model_problems = fleet_models(fleet, self.model, list(g('fleet_models')))
        problems += model_problems
        self.fleet = fleet
        self.models = models
        # The parameters given, as against defaults: at start-up, and each one set since.
        self._explicit = set(parameter_overrides(self))
        try:
            settings, setting_problems = self._settings() if not model_problems else (None, [])
            problems += setting_problems
            if settings is not None:
                self.settings = settings
            self.transport = transport_config(g('neighbour_transport'), g('fleet_state_rate_hz'),
                                              g('fleet_summary_rate_hz'), g('full_rate_margin_m'))
            self.arena = arena_from_flat(g('arena'), g('arena_margin'))
            if not problems:
                self._reset_core()
        except (ConvoyError, ValueError) as exc:
            problems.append(str(exc))
        if problems:
            raise NodeStartError('convoy_node: cannot start: ' + '; '.join(problems))
        for warning in self._warnings():
            self.get_logger().warning(warning)
        self.car_like = frozenset(name for name, m in models.items() if m == RobotModel.CAR_LIKE)
        self._car = self.model == RobotModel.CAR_LIKE
        self.view = FleetView(self.robot, fleet, self._view_limits(), input_limit=self.params.input_limit)
        self.schedule = StepSchedule(self.params.control_period_s)
        self.frozen = FrozenOdometryDetector(g('frozen_odom_timeout_s'), self.params.input_limit)
        self.enabled = bool(g('start_enabled'))
        self._state = NodeState.STARTING
        self.startup = StartupWait(self._value('startup_wait_s'))
        self._warned_unheard = False
        self.summary = Summary(self.robot, self._now_s())
        self._last_u: np.ndarray | None = None
        self._compose()
        self.add_on_set_parameters_callback(self._check_parameter_changes)
        self.add_post_set_parameters_callback(self._apply_parameter_changes)
        self.get_logger().info(
            f'convoy_node for {self.robot} in fleet {fleet} (fleet namespace {self.fleet_namespace or "/"}): '
            f'{self.params.control_rate_hz:g} Hz, r={self.params.collision_radius} m, '
            f'R={self.params.sensing_radius} m, zeta={self.params.input_limit} m/s, '
            f'cmd_vel on {self.out.cmd.topic_name}, '
            + ('enabled' if self.enabled else f'holding until true on {self.enable_topics}'))

    def _compose(self) -> None:
        """The collaborators (message gate, fleet transport, publishers), the
        subscriptions and the timers, once the parameters are checked."""
        g = self._value
        self.intake = MessageIntake(self.view, self.summary, self.world_frame, self.params.dimension, self.target_type,
                                    lambda: self.get_clock().now().nanoseconds, self.get_logger())
        self.link = FleetLink(self, self.robot, self.fleet, self.world_frame, self.transport,
                              self.params.control_period_s, self.view, self.intake, self.robot_topic, self._heard,
                              lambda: self.stop_requested())
        self.link.start_full_rate_review(lambda: FullRateRange.for_fleet(
            self.params.sensing_radius, self.transport.full_rate_margin_m, max(self.offsets.values())))
        self.out = ConvoyPublishers(self, bool(g('cmd_vel_stamped')), self.fleet_namespace)
        # convoy/state and v_hat every state period (0: every tick; half a tick early is on time), and a change at once.
        state_rate_hz = g('state_rate_hz')
        self.state_schedule = PublishSchedule(1.0 / state_rate_hz if state_rate_hz > 0 else 0.0,
                                              0.5 * self.params.control_period_s)
        self._report_due, self._last_report = True, None
        # Topics only the fleet may publish on, checked once a second for a second publisher.
        self.guarded = self._subscribe() + self.link.guarded
        self.duplicated: list[str] = []
        self.create_timer(self.params.control_period_s, self._watchdog)
        self.create_timer(1.0, self._check_publishers)
        self.create_timer(SUMMARY_PERIOD_S, self._publish_summary)
        self.create_timer(MARKER_PERIOD_S, self._publish_markers)

    def _subscribe(self) -> list[str]:
        """The subscriptions to the robots' poses (odometry transport; the
        own one always), the target, the neighbours' u* and the enable
        topics; the topics among them only the fleet may publish on."""
        own_topic = POSE_TYPES[self.pose_type]
        neighbour_topic = self._value('neighbour_pose_topic') or own_topic
        guarded = []
        for name in self.fleet:
            if self.transport.compact and name != self.robot:
                continue  # heard in its fleet state (FleetLink)
            topic = own_topic if name == self.robot else self.robot_topic(name, neighbour_topic)
            subscription = self.create_subscription(
                POSE_MESSAGES[self.pose_type], topic,
                self._raw(f'{name} pose', partial(read_pose, layout=self.pose_type), partial(self._on_pose, name)),
                qos_profile_sensor_data, raw=True)
            guarded.append(subscription.topic_name)
            if name == self.robot:
                self.own_pose_topic = subscription.topic_name
        target_topic = self._value('target_topic') or f'{self.fleet_namespace}/target/pose'
        guarded.append(self.create_subscription(
            TARGET_MESSAGES[self.target_type], target_topic,
            self._raw('target', partial(read_pose, layout=self.target_type), self._on_target),
            qos_profile_sensor_data, raw=True).topic_name)
        # The neighbours' u*: the evidence that their controllers are alive (in their fleet state if compact).
        for name in [] if self.transport.compact else self.view.others:
            self.create_subscription(Vector3Stamped, self.robot_topic(name, schema.DESIRED_VELOCITY),
                                     self._raw(f'{name} u*', read_u_star, partial(self._on_neighbour_command, name)),
                                     STATE_QOS, raw=True)
        self.enable_topics = [self.create_subscription(Bool, topic, self._on_enable, ENABLE_QOS).topic_name
                              for topic in (schema.ENABLE, f'{self.fleet_namespace}/{schema.ENABLE}')]
        return guarded

    def _raw(self, what: str, read: Callable[[bytes], Any], handle: Callable[[Any], None]) -> Callable[[bytes], None]:
        return raw_callback(what, read, handle, self.intake.refuse, lambda: self.stop_requested())

    # -- messages: the intake decides, the node acts ----------------------------------
    def _on_pose(self, name: str, pose: WirePose) -> None:
        if self.intake.accept_pose(name, pose) and name == self.robot:
            self.summary.odometry += 1
            if self.schedule.due_on_odometry(pose.stamp_ns):
                self._tick()

    def _on_target(self, pose: WirePose) -> None:
        sample = self.intake.target(pose)
        if sample is None:
            return
        if sample.restart:  # the target stream was re-anchored: start the estimate again
            self.estimator.reset()
        self.summary.target += 1
        self.estimator.update(sample.stamp_ns, sample.position, known_velocity=sample.velocity,
                              position_variance=sample.position_variance)

    def _on_neighbour_command(self, name: str, u_star: tuple[float, float, float]) -> None:
        self._heard(name, u_star, self._now_s())

    def _heard(self, name: str, u_star: tuple[float, float, float], now_s: float) -> None:
        """Robot ``name``'s controller said u* (m/s) at ``now_s``."""
        point = self._point(name) if name in self.tracks else None
        self.view.heard_controller(name, np.array(u_star[:self.params.dimension]), now_s, point)

    def _on_enable(self, msg: Bool) -> None:
        enabled = bool(msg.data)
        if enabled != self.enabled:
            self.get_logger().info('enabled: convoying' if enabled else 'disabled: holding the robot')
        self.enabled = enabled
        if not enabled:
            self.publish_stop()  # at once, not at the next tick

    def _own_pose_untrusted(self, now_s: float) -> bool:
        """Two sources on this robot's own pose (a second publisher, or
        messages that conflict): its track may follow either."""
        return self.own_pose_topic in self.duplicated or self.robot in self.view.conflicts(now_s)

    def _send_fleet_state(self, now_s: float, u: tuple[float, float, float] | None) -> None:
        self.link.send(now_s, u, self._own_pose_untrusted)

    @property
    def full_rate(self) -> dict[str, Any]:
        """The robots heard at the full fleet-state rate (their subscriptions)."""
        return self.link.full_rate

    def _now_s(self) -> float:
        """The node's clock (ROS time; simulated with use_sim_time), seconds."""
        return self.get_clock().now().nanoseconds * 1e-9

    def robot_topic(self, name: str, topic: str) -> str:
        """Topic ``topic`` of robot ``name``: relative for this robot, under the fleet namespace for the others."""
        return topic if name == self.robot else f'{self.fleet_namespace}/{name}/{topic}'

    def _speed_bounds(self) -> dict[str, float]:
        return speed_bounds(self.models, self.robot, self.limits.max_speed, self.params,
                            self._value('max_plausible_speed'), TARGET)

    def _check_publishers(self) -> None:
        """More than one publisher on a fleet topic (a spoofer, a misconfigured
        driver): zero commands and an ERROR until there is one again."""
        duplicated = [topic for topic in self.guarded if self.count_publishers(topic) > 1]
        if duplicated and duplicated != self.duplicated:
            self.get_logger().error(f'more than one publisher on {duplicated}: sending zero commands')
        self.duplicated = duplicated

    @cached_property
    def planar_robots(self) -> frozenset[str]:
        """The fleet's robots steered through a look-ahead point."""
        return frozenset(name for name, m in self.models.items() if RobotModel(m).planar)

    @property
    def tracks(self) -> dict[str, Track]:
        return self.view.tracks

    @property
    def dropped(self) -> int:
        return self.view.dropped

    # -- parameters ----------------------------------------------------------------
    def _value(self, name: str) -> Any:
        return self.get_parameter(name).value

    @property
    def settings(self) -> NodeSettings:
        """What the run-time parameters mean now (see APPLIED_WHEN_SET)."""
        return NodeSettings(self.params, self.obstacles, self.limits, self._timeouts, self.offsets)

    @settings.setter
    def settings(self, settings: NodeSettings) -> None:
        self.params, self.obstacles, self.limits = settings.params, settings.obstacles, settings.limits
        self._timeouts, self.offsets = settings.timeouts, settings.offsets

    def _settings(self, changes: dict[str, Any] | None = None) -> tuple[NodeSettings | None, list[str]]:
        """The settings the parameters give, with ``changes`` (name: value) in place of the current values."""
        values = {name: self._value(name) for name in SETTINGS_INPUTS}
        values.update(changes or {})
        known = {name: m for name, m in self.models.items() if m in {r.value for r in RobotModel}}
        return settings_from_values(values, self._explicit | set(changes or {}), self.model, known)

    def _check_parameter_changes(self, changes: list[Any]) -> SetParametersResult:
        """A set of parameter changes, checked together with every other
        parameter (nothing is applied here: rclpy may still refuse the set)."""
        _, problems = self._settings({p.name: p.value for p in changes if p.name in SETTINGS_INPUTS})
        if problems:
            return SetParametersResult(successful=False, reason='; '.join(problems))
        return SetParametersResult(successful=True)

    def _apply_parameter_changes(self, changes: list[Any]) -> None:
        """The parameters just set, in effect from the next tick: the
        controller is rebuilt, the estimator starts again when an algorithm
        parameter changed, the message gate takes the new timeouts and
        speed bounds."""
        self._explicit |= {p.name for p in changes}
        settings, problems = self._settings()
        if settings is None:  # checked before the set: cannot happen
            self.get_logger().error(f'parameters set but not applied: {"; ".join(problems)}')
            return
        restart_estimator = settings.params != self.params
        self.settings = settings
        self.view.limits = self._view_limits()
        self.view.input_limit = self.params.input_limit
        self.frozen.input_limit = self.params.input_limit
        estimator = self.estimator
        self._reset_core()
        if not restart_estimator:
            self.estimator = estimator
        for warning in self._warnings():
            self.get_logger().warning(warning)
        self.get_logger().info(f'parameters changed: { {p.name: p.value for p in changes} }')

    def _warnings(self) -> list[str]:
        """What the parameters allow but a user should hear of: the checks'
        warnings, and walls that give the standoff ring no room anywhere."""
        warnings = list(check(self.params, len(self.obstacles)).warnings)
        if self.ring_room is not None and self.arena is not None:
            problem = room_problem(self.arena, self.controller.standoff_radius, max(self.offsets.values()))
            if problem:
                warnings.append(problem)
        return warnings

    def _view_limits(self) -> ViewLimits:
        return ViewLimits(**self._timeouts, speed_bounds=self._speed_bounds(),
                          heartbeat_period_s=self.transport.state_period_s)

    def _reset_core(self) -> None:
        car_like = self.model == RobotModel.CAR_LIKE
        self.controller = ConvoyController(self.params, self.obstacles, neighbour_capacity=max(1, len(self.fleet) - 1),
                                           fleet_size=len(self.fleet), own_offset=self.offsets[self.robot],
                                           body_offset=max(self.offsets.values()), arena=self.arena,
                                           min_turning_radius=self.limits.min_turning_radius if car_like else 0.0,
                                           can_reverse=self.limits.can_reverse,
                                           cars_only=all(m == RobotModel.CAR_LIKE for m in self.models.values()))
        # A new estimator starts again from the next target message.
        self.estimator = make_target_estimator(self.params)
        # Inside walls: the room (m, beyond the margin) the standoff ring needs around the target.
        self.ring_room = (ring_room(self.controller.standoff_radius, max(self.offsets.values()))
                          if self.arena is not None and self.params.standoff else None)

    def _watchdog(self) -> None:
        if self.schedule.due_on_timer(self._now_s()):
            self._tick()

    # -- control tick ----------------------------------------------------------------
    def _point(self, name: str) -> np.ndarray:
        """The point robot ``name``'s controller steers (its NID look-ahead if planar), m."""
        track = self.tracks[name]
        if name not in self.planar_robots:
            return track.position[:self.params.dimension].copy()
        return lookahead_point(track.position[:2], track.yaw, self.params.lookahead)

    _stop_requested: Callable[[], bool] = staticmethod(lambda: False)

    def watch_stop(self, requested: Callable[[], bool]) -> None:
        """Ask ``requested`` whether the process is stopping (run_node: SIGINT,
        SIGTERM); a node spun elsewhere is never asked to stop."""
        self._stop_requested = requested

    def stop_requested(self) -> bool:
        """Whether the process was asked to stop: then no tick runs and no message is taken."""
        return self._stop_requested()

    def _tick(self) -> None:
        if self.stop_requested():  # the last zero command follows from the shutdown
            return
        self._tick_ns = self.get_clock().now().nanoseconds
        now_s = self._tick_ns * 1e-9
        self.schedule.last_step_s = now_s
        self._report_due = self.state_schedule.due(now_s)
        ages = (self.view.own_age_s(now_s), self.view.target_age_s(now_s), self.dropped)
        hold = self._hold(now_s)
        if hold is not None:
            return self._stop(*hold, ages)
        own = self.tracks[self.robot]
        position = self._point(self.robot)
        points = {name: self._point(name) for name in self.view.known_neighbours()}
        seen = self.view.neighbours(self.params, now_s, points, self.offsets, self.car_like)
        stamp = self.get_clock().now().nanoseconds
        v_hat = self.estimator.velocity()
        target = self.estimator.predicted_target(stamp)
        try:
            result = self._control_step(own, position, seen, target, v_hat)
        except ConvoyError as exc:  # validated inputs: should not happen, never crash
            self.estimator.reset()  # whatever went wrong, the estimate starts again from the next pose
            return self._stop(NodeState.CONTROL_ERROR, DiagnosticLevel.ERROR, f'control step failed: {exc}', ages)
        if self.frozen.update(now_s, position, result.u):
            return self._stop(NodeState.FROZEN_ODOMETRY, DiagnosticLevel.ERROR,
                              'stopped: own odometry frozen while commanding motion', ages)
        if self.frozen.resumed:
            self.get_logger().info('own odometry moves again: resuming')
        self._set_state(NodeState.RUNNING, 'receiving odometry and target: convoying')
        self._send(*vehicle_command(self.model, result.u, own.yaw, self.params.lookahead, self.params.input_limit,
                                    self.limits))
        sent_s = self._now_s()
        self._last_u = result.u
        u_star = _padded(result.u)
        self.out.u_star.publish(write_vector(stamp, self.world_frame, u_star))
        self._send_fleet_state(now_s, u_star)
        if self._report_due:
            self.out.v_hat.publish(write_vector(stamp, self.world_frame, _padded(v_hat)))
        closest = seen.closest_body_m(own.position)
        room = needed = None
        if self.ring_room is not None and self.arena is not None:  # the worst wall's room, and what the ring needs
            room, needed = (float(x) for x in wall_room(self.arena, target, v_hat, self.ring_room,
                                                        self.params.barrier_gain))

        def values() -> dict[str, str]:  # built only when published
            return {**schema.diagnostic_values(result.slack, result.min_barrier, result.fallback, result.reason,
                                               result.status),
                    Key.CLOSEST_BODY_M: f'{closest:.4f}',
                    **({Key.TARGET_ROOM_M: f'{room:.3f}'} if room is not None else {}),
                    Key.STALE_NEIGHBOURS: ','.join(seen.stale), Key.NOT_COOPERATING: ','.join(seen.passive),
                    Key.ACTIVE: ','.join(result.active), Key.SOLVE_TIME_US: f'{result.solve_time_s * 1e6:.1f}',
                    **self._manoeuvre(),
                    # This tick's compute time, and how old the own odometry it used was when the command left.
                    Key.TICK_US: f'{(sent_s - now_s) * 1e6:.1f}',
                    Key.ODOM_TO_CMD_MS: f'{(sent_s - own.received_s) * 1e3:.3f}',
                    **({Key.FULL_RATE: ','.join(self.link.full_rate),
                        Key.FULL_RATE_SUBSCRIBERS: str(self.link.state_pub.get_subscription_count())}
                       if self.link.state_pub is not None and self.transport.summary_period_s else {})}
        verdict = self._verdict(result.fallback, result.reason, closest, seen.stale, room, needed)
        self._report(*verdict, ages, result.fallback, values)

    def _manoeuvre(self) -> dict[str, str]:
        """A car's: whether it is backing out of a standstill (.core.qp.backing_out); nothing for other robots."""
        return {Key.BACKING_OUT: 'true' if self.controller.backing_out else 'false'} if self._car else {}

    def _control_step(self, own: Track, position: np.ndarray, seen: Any, target: np.ndarray,
                      v_hat: np.ndarray) -> Any:
        """The controller's step on this tick's view of the fleet (``seen``: the fleet view's neighbours)."""
        return self.controller.step(position, seen.moving, target, v_hat, static_neighbours=seen.static,
                                    offsets=seen.offsets,
                                    centroid=seen.centroid(position) if self.params.standoff else None,
                                    static_velocities=seen.static_velocities, heading=own.yaw,
                                    neighbour_velocities=seen.moving_velocities, own_body=own.position,
                                    neighbour_bodies=seen.bodies, neighbour_reach=seen.reach,
                                    neighbour_headings=seen.headings, steered=seen.steered,
                                    # Only a car's tracking law uses it (a fit over 4 s of estimates).
                                    target_turn_rate=self.estimator.turn_rate() if self._car else 0.0)

    def _verdict(self, fallback: bool, reason: str, closest_body_m: float,
                 stale: list[str], room_m: float | None, needed_m: float | None) -> tuple[DiagnosticLevel, str]:
        """A running tick's level and message: a fallback's reason first, then
        bodies closer than r (parked too close, or after a lag: the body rows
        ask the bases to part), then a target too near the walls for the
        standoff ring (``room_m`` against ``needed_m``: .qp.standoff.wall_room),
        then stale neighbours."""
        r = self.params.collision_radius
        if fallback:
            return DiagnosticLevel.WARN, reason
        if closest_body_m < r:
            return DiagnosticLevel.WARN, f'bodies closer than r = {r} m: {closest_body_m:.3f} m, moving apart'
        if room_m is not None and needed_m is not None and room_m < needed_m:
            return DiagnosticLevel.WARN, (f'too little room: the target is {room_m:.2f} m from a wall (beyond '
                                          f'arena_margin), the formation needs {needed_m:.2f} m')
        if stale:
            return DiagnosticLevel.WARN, f'stale neighbours: {stale}'
        return DiagnosticLevel.OK, 'ok'

    def _hold(self, now_s: float) -> tuple[NodeState, DiagnosticLevel, str] | None:
        """Why this tick must send a zero command (state, level, message), or None."""
        if not self.enabled:
            return NodeState.DISABLED, DiagnosticLevel.OK, f'disabled: holding until true on {self.enable_topics}'
        stale_input = self.view.stale_input(now_s)
        if stale_input is not None:
            if (self.robot if stale_input == 'own odometry' else TARGET) not in self.tracks:  # never heard yet
                return NodeState.STARTING, DiagnosticLevel.OK, f'starting: waiting for {stale_input}'
            state = NodeState.STALE_ODOMETRY if stale_input == 'own odometry' else NodeState.STALE_TARGET
            return state, DiagnosticLevel.WARN, f'stopped: stale {stale_input}'
        conflicts = self.view.conflicts(now_s)
        if self.duplicated or conflicts:
            what = f'more than one publisher on {self.duplicated}' if self.duplicated else \
                f'conflicting messages from {conflicts} (two sources, or a clock far off)'
            return NodeState.UNTRUSTED_INPUT, DiagnosticLevel.ERROR, f'stopped: {what}'
        unheard = [name for name in self.fleet if name not in self.tracks]
        if self.startup.holding(unheard, now_s):
            return NodeState.STARTING, DiagnosticLevel.OK, f'starting: no pose yet from {unheard}'
        if unheard and not self._warned_unheard:  # (rclpy's once=True costs a caller lookup on every call)
            self._warned_unheard = True
            self.get_logger().warning(f'convoying without ever having heard {unheard}')
        return None

    def _set_state(self, state: NodeState, message: str) -> None:
        if state != self._state:
            # rclpy forbids one call site logging at two severities.
            if state is NodeState.RUNNING:
                self.get_logger().info(message)
            else:
                self.get_logger().warning(message)
            self._state = state

    def _stop(self, state: NodeState, level: DiagnosticLevel, message: str, ages: tuple[float, float, int]) -> None:
        self._set_state(state, f'{message}: sending zero commands')
        self.publish_stop()
        self._last_u = None
        self._send_fleet_state(now_s=self._now_s(), u=None)
        self._report(level, message, ages, False)

    def _send(self, vx: float, vy: float, vz: float, yaw_rate: float) -> None:
        linear, angular = (float(vx), float(vy), float(vz)), (0.0, 0.0, float(yaw_rate))
        if self.out.stamped:
            self.out.cmd.publish(write_twist_stamped(self.get_clock().now().nanoseconds,
                                                     schema.child_frame(self.robot), linear, angular))
        else:
            self.out.cmd.publish(write_twist(linear, angular))

    def publish_stop(self) -> None:
        """Send a zero command (watchdogs, shutdown)."""
        self._send(0.0, 0.0, 0.0, 0.0)
        self.frozen.commanded_stop()

    def _report(self, level: DiagnosticLevel, message: str, ages: tuple[float, float, int], fallback: bool,
                values: Callable[[], dict[str, str]] | None = None) -> None:
        """This tick's controller state on convoy/state (every state period,
        and at once when the state, level or message changes); counted for
        the summary. ages: the own odometry's and the target's (s), the
        messages dropped so far; values: the controller's key-values."""
        now_ns = self._tick_ns  # the state is the tick's
        self.summary.tick(level, message, fallback, now_ns * 1e-9)
        said = (self._state, level, message)
        if said != self._last_report:  # now, and the next one a state period from now
            self.state_schedule.last_s = self.schedule.last_step_s
        elif not self._report_due:
            return
        self._last_report = said
        odom_age_s, target_age_s, dropped = ages
        status = {Key.STATE: self._state.value, Key.ODOM_AGE_S: f'{odom_age_s:.3f}',
                  Key.TARGET_AGE_S: f'{target_age_s:.3f}', Key.DROPPED_MESSAGES: str(dropped),
                  **(values() if values is not None else {})}
        self.out.state.publish(write_diagnostics(now_ns, [(int(level), schema.DIAGNOSTIC_PREFIX + self.robot, message,
                                                           self.robot, status)]))

    def _publish_summary(self) -> None:
        self.out.summary.publish(self.summary.report(self.get_clock().now().to_msg(), self._now_s(), self._state,
                                                     self.enabled, self.dropped))

    def _publish_markers(self) -> None:  # built only while someone (RViz, Foxglove) subscribes
        viewers = [p for p in (self.out.markers, self.out.fleet_markers) if p.get_subscription_count() > 0]
        if self.robot in self.tracks and viewers:
            standoff = (self.controller.standoff_radius, self.controller.keepout_radius) if self.params.standoff \
                else None
            markers = view_markers(self.get_clock().now().to_msg(), self.world_frame, self.robot, self.tracks,
                                   self.fleet, TARGET, self._point(self.robot), self._last_u, self.params, standoff)
            for publisher in viewers:
                publisher.publish(markers)


def _padded(values: np.ndarray) -> tuple[float, float, float]:
    """Up to three values (m/s), zero-padded to a Vector3's."""
    padded = values.tolist() + [0.0] * (3 - len(values))
    return padded[0], padded[1], padded[2]


def main(args: Sequence[str] | None = None) -> int:
    def shutdown(node: Any) -> None:
        node.publish_stop()
        node.get_logger().info('shutting down: sent a last zero command')
    return run_node(ConvoyNode, args, on_shutdown=shutdown, events_executor=True)


if __name__ == '__main__':
    raise SystemExit(main())
