"""The convoy node's compact fleet transport (``neighbour_transport:
fleet_state``; a mixin of :class:`~lttconvoy_ros.nodes.convoy_node.ConvoyNode`):
its own fleet state sent every fleet-state period (and every summary
period on convoy/fleet_summary), the other robots' taken in, and with a
fleet summary the choice of whom to hear at the full rate
(:class:`~lttconvoy_ros.core.full_rate.FullRateRange`): a subscription to
a robot's full-rate state is made when it comes near and destroyed when it
has gone."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..core.fleet_view import HEARTBEAT_PERIODS
from ..core.full_rate import FullRateRange
from ..core.watchdogs import PublishSchedule
from ..recording import schema
from .convoy_io import subscribe_full_rate
from .convoy_parameters import transport_problems
from .wire import WireFleetState, write_fleet_state


class FleetTransport:
    """The fleet-state half of the convoy node (the node's attributes are its)."""

    view: Any
    params: Any
    own_pose_topic: str
    duplicated: list[str]

    def _transport(self) -> list[str]:
        """How the other robots are heard and this one is sent (neighbour_transport, fleet_state_rate_hz,
        fleet_summary_rate_hz, full_rate_margin_m), and what is wrong with it."""
        g = self._value
        self.neighbour_transport, rate_hz, summary_hz = (g('neighbour_transport'), g('fleet_state_rate_hz'),
                                                         g('fleet_summary_rate_hz'))
        self.full_rate_margin_m = g('full_rate_margin_m')
        compact = self.neighbour_transport == 'fleet_state'
        half_tick_s = 0.5 * self.params.control_period_s  # half a period early is on time: ticks jitter
        self.fleet_state_schedule = PublishSchedule(1.0 / rate_hz if compact and rate_hz > 0 else 0.0, half_tick_s)
        self.summary_period_s = 1.0 / summary_hz if compact and summary_hz > 0 else 0.0
        self.summary_schedule = PublishSchedule(self.summary_period_s, half_tick_s)
        return transport_problems(self.neighbour_transport, rate_hz, self.params.control_rate_hz,
                                  g('neighbour_timeout_s'), summary_hz, self.full_rate_margin_m)

    def _send_fleet_state(self, now_s: float, u: tuple[float, float, float] | None) -> None:
        """This robot's pose (as last heard) and u* for the others, every
        fleet-state period (neighbour_transport fleet_state); None: no
        controller steers the robot (holding, stopped)."""
        own = self.tracks.get(self.robot)
        # Only a newer pose: the others refuse a stamp they have had (a replay), and
        # several refusals would mark this robot's stream as conflicting.
        if self.fleet_state_pub is None or own is None or own.stamp_ns <= self._fleet_state_stamp_ns \
                or not self.fleet_state_schedule.due(now_s) or self._own_pose_untrusted(now_s):
            return
        self._fleet_state_stamp_ns = own.stamp_ns
        half_yaw = 0.5 * own.yaw
        state = write_fleet_state(own.stamp_ns, self.world_frame, schema.child_frame(self.robot),
                                  _three(own.position), (0.0, 0.0, math.sin(half_yaw), math.cos(half_yaw)), u)
        self.fleet_state_pub.publish(state)
        if self.fleet_summary_pub is not None and self.summary_schedule.due(now_s):
            self.fleet_summary_pub.publish(state)  # a copy: a robot hearing both takes the stamp once

    def _own_pose_untrusted(self, now_s: float) -> bool:
        """Two sources on this robot's own pose (a second publisher, or
        messages that conflict): its track may follow either, so it sends no
        pose at all. The others then keep it where they last heard it, and
        it stands (this node holds it); with the pose they would take
        whichever source the track follows, and could drive into the real
        robot."""
        return self.own_pose_topic in self.duplicated or self.robot in self.view.conflicts(now_s)

    def _on_fleet_state(self, name: str, state: WireFleetState, summary: bool = False) -> None:
        """A neighbour's pose and, while its controller steers it, its u*
        (``summary``: from its fleet summary)."""
        if state.body_frame != schema.child_frame(name):
            return self._refuse(f'{name} fleet state for {state.body_frame!r}, expected {schema.child_frame(name)!r}')
        now = self.get_clock().now().nanoseconds
        track = self.tracks.get(name)
        # With a summary, a state may come on both topics: the copy of one taken is ignored.
        copy = bool(self.summary_period_s) and track is not None and state.pose.stamp_ns == track.stamp_ns
        if not (copy or self._accept_pose(name, state.pose, now)):
            return
        if self.summary_period_s and not summary:  # heard at the full rate: its own windows again
            self.full_rate_heard_s[name] = now * 1e-9
            self.view.summary_heard.pop(name, None)
        if not copy and state.u is not None:
            self._heard(name, state.u, now * 1e-9)

    def _on_fleet_summary(self, name: str, state: WireFleetState) -> None:
        """A robot's fleet summary: taken while its full-rate state is not heard."""
        heard_s = self.full_rate_heard_s.get(name)
        now_s = self._now_s()
        if heard_s is not None and now_s - heard_s <= HEARTBEAT_PERIODS * self.fleet_state_schedule.period_s:
            return
        self.view.summary_heard[name] = self.summary_period_s
        self._on_fleet_state(name, state, summary=True)

    def _update_full_rate(self) -> None:
        """Hear the robots near this one at the full fleet-state rate, the others in their summary."""
        own = self.tracks.get(self.robot)
        if own is None:
            return
        reach = FullRateRange.for_fleet(self.params.sensing_radius, self.full_rate_margin_m, max(self.offsets.values()))
        others = {name: self.tracks[name].position for name in self.view.known_neighbours()}
        start, stop = reach.changes(own.position, others, self.full_rate)
        for name in start:
            subscribe_full_rate(self, name)
        for name in stop:
            self.destroy_subscription(self.full_rate.pop(name))
            self.full_rate_heard_s.pop(name, None)
            self.view.summary_heard[name] = self.summary_period_s
        if start or stop:
            change = (f' (now also {start})' if start else '') + (f' (no longer {stop})' if stop else '')
            self.get_logger().info(f'hearing at the full rate: {sorted(self.full_rate)}{change}')


def _three(values: np.ndarray) -> tuple[float, float, float]:
    x, y, z = values.tolist()
    return x, y, z
