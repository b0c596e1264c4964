"""The convoy node's message intake: what it does with each pose, fleet
state, u*, target pose and enable message it hears (a mixin of
:class:`~lttconvoy_ros.nodes.convoy_node.ConvoyNode`). Every message is
checked (frame, quaternion, then :class:`~lttconvoy_ros.core.fleet_view.FleetView`'s
gate); one that fails is dropped, counted and named in the diagnostics."""

from __future__ import annotations

import math
from time import monotonic
from typing import Any

import numpy as np
from std_msgs.msg import Bool

from ..core.fleet_view import RefusalKind
from ..core.geometry import quaternion_problem, yaw_of_quaternion
from .wire import WirePose

TARGET = 'target'  # the target's track in the fleet view
# A dropped message is logged at most once in this many seconds (each is counted and in the diagnostics).
DROP_LOG_PERIOD_S = 2.0


class MessageIntake:
    """The convoy node's subscription callbacks (the node's attributes are its)."""

    view: Any
    summary: Any
    _drop_logged_s = -math.inf  # monotonic, s: when a dropped message was last logged

    def _refuse(self, why: str) -> None:
        """A message refused before the fleet view saw it: counted there too."""
        self.view.drop()
        self._drop(why)

    def _drop(self, why: str) -> None:
        # The throttle is checked here: rclpy's own looks its caller up on the
        # disk on every call, about a millisecond, so that a flood of bad
        # messages would take a core from the node.
        now_s = monotonic()
        if now_s - self._drop_logged_s >= DROP_LOG_PERIOD_S:
            self._drop_logged_s = now_s
            self.get_logger().warning(f'dropped a message: {why}')
        self.summary.fault(f'dropped: {why}', self._now_s())

    def _on_pose(self, name: str, pose: WirePose) -> None:
        if self._accept_pose(name, pose) and name == self.robot:
            self.summary.odometry += 1
            if self.schedule.due_on_odometry(pose.stamp_ns):
                self._tick()

    def _accept_pose(self, name: str, pose: WirePose, now: int | None = None) -> bool:
        """Robot ``name``'s pose into the fleet view, or dropped and counted
        (False); ``now``: the node's clock (ns), if the caller has read it."""
        if pose.frame_id != self.world_frame:
            self._refuse(f'{name} pose in frame {pose.frame_id!r}, expected {self.world_frame!r}')
            return False
        invalid = quaternion_problem(pose.orientation)
        if invalid is not None:
            self._refuse(f'{name} pose: {invalid}')
            return False
        if now is None:
            now = self.get_clock().now().nanoseconds
        problem = self.view.accept_odometry(name, pose.stamp_ns, np.array(pose.position),
                                            yaw_of_quaternion(pose.orientation), now * 1e-9, now)
        if problem is not None:
            self._drop(problem.reason)
        return problem is None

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

    def _on_target(self, pose: WirePose) -> None:
        if pose.frame_id != self.world_frame:
            return self._refuse(f'target in frame {pose.frame_id!r}, expected {self.world_frame!r}')
        n = self.params.dimension
        position = np.array(pose.position[:n])
        velocity = None
        if self.target_type == 'odometry' and pose.linear_velocity is not None:
            velocity = np.array(pose.linear_velocity[:n])
            velocity = velocity if np.all(np.isfinite(velocity)) else None
        stamp, clock = pose.stamp_ns, self.get_clock().now().nanoseconds
        padded = np.zeros(3)
        padded[:n] = position
        problem = self.view.accept_odometry(TARGET, stamp, padded, 0.0, clock * 1e-9, clock)
        if problem is not None:
            self._drop(problem.reason)
            if problem.kind is not RefusalKind.REANCHORED:
                return
            self.estimator.reset()  # the target stream was re-anchored: start the estimate again
        self.summary.target += 1
        track = self.view.tracks[TARGET]
        self.estimator.update(track.stamp_ns, track.position[:n], known_velocity=velocity)
        self.view.target_received_s = track.received_s
