"""When a robot steps, and when its own odometry has stopped telling the truth.

ROS-free decisions of the convoy node (see :mod:`.fleet_view`): the step
schedule on own odometry with a timer as watchdog, and the frozen-odometry
detector (also applied to neighbours, to tell whether their bases follow
their commands). Times in seconds (monotonic) or nanoseconds (stamps).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# A controlled point that moved less than this has not moved, metres.
FROZEN_MOTION_M = 0.01
# Frozen odometry is judged only while the command asks for at least this
# fraction of zeta (a robot told to creep may well not move).
FROZEN_COMMAND_RATIO = 0.25
# Own odometry may arrive this much earlier than one period after the last
# step and still trigger the next (stamps jitter).
SCHEDULE_EARLY_RATIO = 0.1
# A frozen odometry is retried (motion commanded again) after this many timeouts.
RETRY_PERIODS = 5.0
# The timer steps when own odometry has not for this many periods.
WATCHDOG_PERIODS = 1.5


@dataclass
class StepSchedule:
    """Steps on own odometry, once per control period on average whatever the
    odometry rate: each step is due one period after the previous one was due
    (``SCHEDULE_EARLY_RATIO`` early accepted: stamps jitter); far behind (a
    gap in odometry) the schedule restarts from the message."""

    period_s: float
    next_due_ns: int | None = None
    last_step_s: float = -math.inf

    def due_on_odometry(self, stamp_ns: int) -> bool:
        period_ns = int(self.period_s * 1e9)
        due = self.next_due_ns
        if due is not None and stamp_ns < due - int(period_ns * SCHEDULE_EARLY_RATIO):
            return False
        self.next_due_ns = stamp_ns + period_ns if due is None or stamp_ns - due > period_ns else due + period_ns
        return True

    def due_on_timer(self, now_s: float) -> bool:
        """True when own odometry has not triggered a step for ``WATCHDOG_PERIODS``."""
        return now_s - self.last_step_s > WATCHDOG_PERIODS * self.period_s


@dataclass
class PublishSchedule:
    """Something published from the control tick at a lower rate: due when a
    period (s) has passed since the last time, ``early_s`` early accepted
    (ticks jitter about their period); period 0: every tick."""

    period_s: float
    early_s: float
    last_s: float = -math.inf

    def due(self, now_s: float) -> bool:
        if now_s - self.last_s < self.period_s - self.early_s:
            return False
        self.last_s = now_s
        return True


@dataclass
class FrozenOdometryDetector:
    """Own controlled point that stays put (< ``FROZEN_MOTION_M``) for
    ``timeout_s`` although every command asked it to move at more than
    ``FROZEN_COMMAND_RATIO`` zeta; cleared when the odometry moves again.
    So that a freeze is never a halt for good (a base that stopped obeying
    for a while, a localization that came back), after ``RETRY_PERIODS``
    times the timeout it lets the node command motion for one more timeout,
    and freezes again if nothing moved. ``timeout_s`` 0 disables it."""

    timeout_s: float
    input_limit: float
    frozen_at: np.ndarray | None = None
    resumed: bool = False
    """True on the update that found the odometry moving again after a freeze."""
    _motion_start: tuple[float, np.ndarray] | None = None
    _frozen_since_s: float = 0.0

    def update(self, now_s: float, point: np.ndarray, u: np.ndarray) -> bool:
        """True while frozen (see ``resumed``)."""
        self.resumed = False
        if self.timeout_s <= 0:
            return False
        if self.frozen_at is not None:
            if math.dist(point.tolist(), self.frozen_at.tolist()) > FROZEN_MOTION_M:
                self.frozen_at, self.resumed = None, True
            elif now_s - self._frozen_since_s >= RETRY_PERIODS * self.timeout_s:
                self.frozen_at = None  # try again: one more window of commanded motion
                self._motion_start = (now_s, point.copy())
                return False
            else:
                return True
        if max(abs(c) for c in u.tolist()) < FROZEN_COMMAND_RATIO * self.input_limit:
            self._motion_start = None
            return False
        if self._motion_start is None or math.dist(point.tolist(), self._motion_start[1].tolist()) > FROZEN_MOTION_M:
            self._motion_start = (now_s, point.copy())
            return False
        if now_s - self._motion_start[0] >= self.timeout_s:
            self.frozen_at, self._motion_start, self._frozen_since_s = point.copy(), None, now_s
            return True
        return False

    def commanded_stop(self) -> None:
        """Standing still by order is not frozen odometry: the motion window restarts."""
        self._motion_start = None


class StartupWait:
    """At start-up, hold the robot still until every robot of the fleet has
    been heard, for at most ``wait_s`` seconds from the moment its own pose
    and the target were first both in: a neighbour whose pose has not
    arrived yet is invisible to the QP (seen: a node driving into a robot
    whose odometry came 0.3 s after its own). After the wait the node
    convoys without the robots never heard."""

    def __init__(self, wait_s: float) -> None:
        self.wait_s = float(wait_s)
        self.ready_since_s: float | None = None

    def holding(self, unheard: list[str], now_s: float) -> bool:
        """Whether to keep the robot still (``unheard``: fleet robots never heard)."""
        if not unheard:
            return False
        if self.ready_since_s is None:
            self.ready_since_s = now_s
        return now_s - self.ready_since_s < self.wait_s
