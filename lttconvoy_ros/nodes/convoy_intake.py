"""The convoy node's message intake: every pose, fleet state and target
pose it hears is checked (frame, quaternion, then
:class:`~lttconvoy_ros.core.fleet_view.FleetView`'s gate) before the fleet
view keeps it; one that fails is dropped, counted and named in the
diagnostics. The intake decides; the node acts on what it returns."""

from __future__ import annotations

import math
from dataclasses import dataclass
from time import monotonic
from typing import Any, Callable

import numpy as np

from ..core.fleet_view import FleetView, RefusalKind
from ..core.geometry import quaternion_problem, rotated_by_quaternion, yaw_of_quaternion
from .convoy_reports import Summary
from .wire import WirePose

TARGET = 'target'  # the target's track in the fleet view
# A dropped message is logged at most once in this many seconds (each is counted and in the diagnostics).
DROP_LOG_PERIOD_S = 2.0


@dataclass(frozen=True)
class TargetSample:
    """A target pose the gate accepted, for the estimator."""

    stamp_ns: int
    position: np.ndarray
    """(n,) m."""
    velocity: np.ndarray | None
    """(n,) m/s in the world frame, the target's own twist when it publishes Odometry (rotated out of its
    child_frame_id); None otherwise."""
    restart: bool
    """The target's stream was re-anchored (its track follows a new source): start the estimate again."""
    position_variance: float | None = None
    """m^2, the message's (its covariance's position block, mean of the diagonal); None when it gives none."""


class MessageIntake:
    """The gate between the convoy node's subscriptions and its fleet view."""

    def __init__(self, view: FleetView, summary: Summary, world_frame: str, dimension: int, target_type: str,
                 clock_ns: Callable[[], int], logger: Any) -> None:
        """``clock_ns``: the node's clock (ns); ``logger``: the node's."""
        self.view, self.summary = view, summary
        self.world_frame, self.dimension, self.target_type = world_frame, dimension, target_type
        self.clock_ns, self.logger = clock_ns, logger
        self._drop_logged_s = -math.inf  # monotonic, s: when a dropped message was last logged

    def refuse(self, why: str) -> None:
        """A message refused before the fleet view saw it: counted there too."""
        self.view.drop()
        self.drop(why)

    def drop(self, why: str) -> None:
        """Log (at most once per DROP_LOG_PERIOD_S) and report a dropped message."""
        self._fault(f'dropped a message: {why}', f'dropped: {why}')

    def _fault(self, logged: str, reported: str) -> None:
        """Log ``logged`` (at most once per DROP_LOG_PERIOD_S) and report ``reported`` in the summary."""
        # The throttle is checked here: rclpy's own looks its caller up on the
        # disk on every call, about a millisecond, so that a flood of bad
        # messages would take a core from the node.
        now_s = monotonic()
        if now_s - self._drop_logged_s >= DROP_LOG_PERIOD_S:
            self._drop_logged_s = now_s
            self.logger.warning(logged)
        self.summary.fault(reported, self.clock_ns() * 1e-9)

    def accept_pose(self, name: str, pose: WirePose, now_ns: int | None = None) -> bool:
        """Robot ``name``'s pose into the fleet view (True), or dropped and
        counted; ``now_ns``: the node's clock, if the caller has read it."""
        if pose.frame_id != self.world_frame:
            self.refuse(f'{name} pose in frame {pose.frame_id!r}, expected {self.world_frame!r}')
            return False
        invalid = quaternion_problem(pose.orientation)
        if invalid is not None:
            self.refuse(f'{name} pose: {invalid}')
            return False
        if now_ns is None:
            now_ns = self.clock_ns()
        problem = self.view.accept_odometry(name, pose.stamp_ns, np.array(pose.position),
                                            yaw_of_quaternion(pose.orientation), now_ns * 1e-9, now_ns)
        if problem is not None:
            self.drop(problem.reason)
        return problem is None

    def target(self, pose: WirePose) -> TargetSample | None:
        """The target's pose through the gate, or None (dropped and counted)."""
        if pose.frame_id != self.world_frame:
            self.refuse(f'target in frame {pose.frame_id!r}, expected {self.world_frame!r}')
            return None
        n = self.dimension
        velocity = self._target_velocity(pose)
        clock = self.clock_ns()
        padded = np.zeros(3)
        padded[:n] = pose.position[:n]
        problem = self.view.accept_odometry(TARGET, pose.stamp_ns, padded, 0.0, clock * 1e-9, clock)
        restart = False
        if problem is not None:
            self.drop(problem.reason)
            if problem.kind is not RefusalKind.REANCHORED:
                return None
            restart = True
        track = self.view.tracks[TARGET]
        self.view.target_received_s = track.received_s
        # The covariance's position block in the robots' dimensions; all zeros (unknown, by ROS
        # convention) or anything not finite: the estimator's own noise parameter.
        variance = None if pose.position_variances is None else sum(pose.position_variances[:n]) / n
        variance = variance if variance is not None and math.isfinite(variance) and variance > 0 else None
        return TargetSample(track.stamp_ns, track.position[:n], velocity, restart, variance)

    def _target_velocity(self, pose: WirePose) -> np.ndarray | None:
        """(n,) m/s in the world frame: the target's own velocity from an
        Odometry's twist, or None (the estimator estimates it from the
        positions): for the other message types, a twist not finite, or one
        whose frame is unknown. nav_msgs/Odometry gives its twist in its
        child_frame_id: rotated into the world frame by the pose's
        orientation, unless child_frame_id is the world frame itself. An empty
        child_frame_id, or an orientation that is no rotation, leaves the
        twist's frame unknown: logged and reported (the summary's last fault)."""
        if self.target_type != 'odometry' or pose.linear_velocity is None \
                or not all(math.isfinite(v) for v in pose.linear_velocity):
            return None
        linear = pose.linear_velocity
        if pose.twist_frame_id != self.world_frame:
            problem = 'its child_frame_id is empty' if not pose.twist_frame_id else quaternion_problem(pose.orientation)
            if problem is not None:
                self._fault(f'target twist not used ({problem}): estimating its velocity from its positions',
                            f'target twist not used: {problem}')
                return None
            linear = rotated_by_quaternion(pose.orientation, linear)
        return np.array(linear[:self.dimension])
