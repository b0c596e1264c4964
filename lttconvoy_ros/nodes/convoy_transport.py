"""The convoy node's compact fleet transport (``neighbour_transport:
fleet_state``): its own fleet state sent every fleet-state period (and
every summary period on convoy/fleet_summary), the other robots' taken in,
and with a fleet summary the choice of whom to hear at the full rate
(:class:`~lttconvoy_ros.core.full_rate.FullRateRange`): a subscription to
a robot's full-rate state is made when it comes near and destroyed when it
has gone."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import partial
from typing import Any, Callable

import numpy as np
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import MultiDOFJointState

from ..core.fleet_view import HEARTBEAT_PERIODS, FleetView
from ..core.full_rate import FullRateRange
from ..core.watchdogs import PublishSchedule
from ..recording import schema
from .convoy_intake import MessageIntake
from .convoy_io import FULL_RATE_CHECK_PERIOD_S, raw_callback
from .wire import WireFleetState, read_fleet_state, write_fleet_state


@dataclass(frozen=True)
class TransportConfig:
    """How the other robots are heard and this one is sent (read-only parameters)."""

    transport: str
    """neighbour_transport: 'odometry' or 'fleet_state'."""
    state_period_s: float
    """The fleet state's period (0: odometry transport), s."""
    summary_period_s: float
    """The fleet summary's period (0: none), s."""
    full_rate_margin_m: float

    @property
    def compact(self) -> bool:
        return self.transport == 'fleet_state'


def transport_config(transport: str, rate_hz: float, summary_hz: float, margin_m: float) -> TransportConfig:
    """The config of checked parameter values (see convoy_parameters.transport_problems)."""
    compact = transport == 'fleet_state'
    return TransportConfig(transport, 1.0 / rate_hz if compact and rate_hz > 0 else 0.0,
                           1.0 / summary_hz if compact and summary_hz > 0 else 0.0, margin_m)


class FleetLink:
    """This robot's fleet state out and the others' in (``neighbour_transport: fleet_state``)."""

    def __init__(self, node: Node, robot: str, fleet: list[str], world_frame: str, config: TransportConfig,
                 control_period_s: float, view: FleetView, intake: MessageIntake,
                 robot_topic: Callable[[str, str], str],
                 heard: Callable[[str, tuple[float, float, float], float], None],
                 stop_requested: Callable[[], bool]) -> None:
        """``robot_topic(name, topic)``: a robot's topic; ``heard(name, u*, now_s)``: a neighbour's
        controller spoke; ``stop_requested``: whether the process is stopping (no more messages taken)."""
        self.node, self.robot, self.world_frame, self.config = node, robot, world_frame, config
        self.view, self.intake, self.robot_topic, self.heard = view, intake, robot_topic, heard
        self.stop_requested = stop_requested
        half_tick_s = 0.5 * control_period_s  # half a period early is on time: ticks jitter
        self.state_schedule = PublishSchedule(config.state_period_s, half_tick_s)
        self.summary_schedule = PublishSchedule(config.summary_period_s, half_tick_s)
        self.full_rate: dict[str, Any] = {}  # name -> the subscription to its full-rate fleet state
        self.full_rate_heard_s: dict[str, float] = {}  # name -> when its full-rate state was last heard (s)
        self._sent_stamp_ns = -1  # the own pose's stamp in the last fleet state sent
        self.guarded: list[str] = []  # the topics only the fleet may publish on
        self.state_pub = self.summary_pub = None
        if not config.compact:
            return
        # Best effort, as the poses: over WiFi an old state is better lost than resent.
        self.state_pub = node.create_publisher(MultiDOFJointState, schema.FLEET_STATE, qos_profile_sensor_data)
        if config.summary_period_s:
            self.summary_pub = node.create_publisher(MultiDOFJointState, schema.FLEET_SUMMARY,
                                                     qos_profile_sensor_data)
        for name in fleet:
            if name == robot:
                continue
            self.guarded.append(robot_topic(name, schema.FLEET_STATE))
            if config.summary_period_s:  # the full rate while near (FullRateRange), this always
                self.guarded.append(node.create_subscription(
                    MultiDOFJointState, robot_topic(name, schema.FLEET_SUMMARY),
                    self._raw(f'{name} fleet summary', partial(self.on_fleet_summary, name)),
                    qos_profile_sensor_data, raw=True).topic_name)
            else:
                self._subscribe_full_rate(name)

    def start_full_rate_review(self, reach: Callable[[], FullRateRange]) -> None:
        """With a fleet summary: review whom to hear at the full rate every
        FULL_RATE_CHECK_PERIOD_S (``reach``: the range now, from the parameters)."""
        if self.config.summary_period_s:
            self.node.create_timer(FULL_RATE_CHECK_PERIOD_S, lambda: self.update_full_rate(reach()))

    def _raw(self, what: str, handle: Callable[[WireFleetState], None]) -> Callable[[bytes], None]:
        return raw_callback(what, read_fleet_state, handle, self.intake.refuse, self.stop_requested)

    def _subscribe_full_rate(self, name: str) -> None:
        self.full_rate[name] = self.node.create_subscription(
            MultiDOFJointState, self.robot_topic(name, schema.FLEET_STATE),
            self._raw(f'{name} fleet state', partial(self.on_fleet_state, name)), qos_profile_sensor_data, raw=True)

    def send(self, now_s: float, u: tuple[float, float, float] | None,
             own_pose_untrusted: Callable[[float], bool]) -> None:
        """This robot's pose (as last heard) and u* for the others, every
        fleet-state period; None: no controller steers the robot (holding,
        stopped). ``own_pose_untrusted(now_s)``: two sources on the own pose
        (the track may follow either): no pose is sent at all, and the others
        keep the robot where they last heard it while this node holds it
        (asked only when a state is due)."""
        own = self.view.tracks.get(self.robot)
        # Only a newer pose: the others refuse a stamp they have had (a replay), and
        # several refusals would mark this robot's stream as conflicting.
        if self.state_pub is None or own is None or own.stamp_ns <= self._sent_stamp_ns \
                or not self.state_schedule.due(now_s) or own_pose_untrusted(now_s):
            return
        self._sent_stamp_ns = own.stamp_ns
        half_yaw = 0.5 * own.yaw
        state = write_fleet_state(own.stamp_ns, self.world_frame, schema.child_frame(self.robot),
                                  _three(own.position), (0.0, 0.0, math.sin(half_yaw), math.cos(half_yaw)), u)
        self.state_pub.publish(state)
        if self.summary_pub is not None and self.summary_schedule.due(now_s):
            self.summary_pub.publish(state)  # a copy: a robot hearing both takes the stamp once

    def on_fleet_state(self, name: str, state: WireFleetState, summary: bool = False) -> None:
        """A neighbour's pose and, while its controller steers it, its u*
        (``summary``: from its fleet summary)."""
        if state.body_frame != schema.child_frame(name):
            return self.intake.refuse(f'{name} fleet state for {state.body_frame!r}, '
                                      f'expected {schema.child_frame(name)!r}')
        now = self.intake.clock_ns()
        track = self.view.tracks.get(name)
        # With a summary, a state may come on both topics: the copy of one taken is ignored.
        copy = bool(self.config.summary_period_s) and track is not None and state.pose.stamp_ns == track.stamp_ns
        if not (copy or self.intake.accept_pose(name, state.pose, now)):
            return
        if self.config.summary_period_s and not summary:  # heard at the full rate: its own windows again
            self.full_rate_heard_s[name] = now * 1e-9
            self.view.summary_heard.pop(name, None)
        if not copy and state.u is not None:
            self.heard(name, state.u, now * 1e-9)

    def on_fleet_summary(self, name: str, state: WireFleetState) -> None:
        """A robot's fleet summary: taken while its full-rate state is not heard."""
        heard_s = self.full_rate_heard_s.get(name)
        now_s = self.intake.clock_ns() * 1e-9
        if heard_s is not None and now_s - heard_s <= HEARTBEAT_PERIODS * self.config.state_period_s:
            return
        self.view.summary_heard[name] = self.config.summary_period_s
        self.on_fleet_state(name, state, summary=True)

    def update_full_rate(self, reach: FullRateRange) -> None:
        """Hear the robots near this one at the full fleet-state rate, the others in their summary."""
        own = self.view.tracks.get(self.robot)
        if own is None:
            return
        tracks = self.view.tracks
        others = {name: tracks[name].position for name in self.view.known_neighbours()}
        start, stop = reach.changes(own.position, others, self.full_rate)
        for name in start:
            self._subscribe_full_rate(name)
        for name in stop:
            self.node.destroy_subscription(self.full_rate.pop(name))
            self.full_rate_heard_s.pop(name, None)
            self.view.summary_heard[name] = self.config.summary_period_s
        if start or stop:
            change = (f' (now also {start})' if start else '') + (f' (no longer {stop})' if stop else '')
            self.node.get_logger().info(f'hearing at the full rate: {sorted(self.full_rate)}{change}')


def _three(values: np.ndarray) -> tuple[float, float, float]:
    x, y, z = values.tolist()
    return x, y, z
