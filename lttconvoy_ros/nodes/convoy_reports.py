"""What a convoy node reports: the per-tick controller state on its own topic
and a summary on /diagnostics about once a second.

The per-tick DiagnosticStatus (``convoy/state``) carries the keys of
:class:`~lttconvoy_ros.recording.schema.DiagnosticKey` the analysis reads.
The summary (``/diagnostics``, for rqt_robot_monitor and the diagnostic
aggregator) says, over the last period: the state, whether the robot is
enabled, how often odometry, target and commands came, how many messages
were dropped in all, how many QP fallbacks, and the last fault with its
time, at the worst level seen in the period.
"""

from __future__ import annotations

from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from ..recording import schema
from ..recording.schema import DiagnosticKey as Key
from ..recording.schema import DiagnosticLevel, NodeState


def status_message(robot: str, level: DiagnosticLevel, message: str, values: dict[str, str]) -> DiagnosticStatus:
    return DiagnosticStatus(level=bytes([int(level)]), name=schema.DIAGNOSTIC_PREFIX + robot, message=message,
                            hardware_id=robot, values=[KeyValue(key=k, value=v) for k, v in values.items()])


@dataclass
class Summary:
    """Counts over one reporting period (node-clock seconds)."""

    robot: str
    started_s: float
    odometry: int = 0
    target: int = 0
    commands: int = 0
    fallbacks: int = 0
    worst: DiagnosticLevel = DiagnosticLevel.OK
    last_fault: str = ''
    last_message: str = 'starting'

    def tick(self, level: DiagnosticLevel, message: str, fallback: bool, now_s: float) -> None:
        """One control tick's outcome (a command was sent, zero or not)."""
        self.commands += 1
        self.fallbacks += int(fallback)
        self.last_message = message
        self.worst = max(self.worst, level)
        if level >= DiagnosticLevel.WARN:
            self.last_fault = f'{message} (at {now_s:.2f} s)'

    def fault(self, message: str, now_s: float) -> None:
        """A dropped message or another fault outside a tick."""
        self.last_fault = f'{message} (at {now_s:.2f} s)'
        self.worst = max(self.worst, DiagnosticLevel.WARN)

    def report(self, stamp: object, now_s: float, state: NodeState, enabled: bool,
               dropped_total: int) -> DiagnosticArray:
        """The period's DiagnosticArray; starts the next period."""
        elapsed = max(now_s - self.started_s, 1e-9)
        values = {Key.STATE: state.value, Key.ENABLED: 'true' if enabled else 'false',
                  Key.ODOM_HZ: f'{self.odometry / elapsed:.1f}', Key.TARGET_HZ: f'{self.target / elapsed:.1f}',
                  Key.COMMAND_HZ: f'{self.commands / elapsed:.1f}', Key.FALLBACKS: str(self.fallbacks),
                  Key.DROPPED_MESSAGES: str(dropped_total), Key.LAST_FAULT: self.last_fault}
        array = DiagnosticArray()
        array.header.stamp = stamp
        array.status = [status_message(self.robot, self.worst, self.last_message, values)]
        self.started_s = now_s
        self.odometry = self.target = self.commands = self.fallbacks = 0
        self.worst = DiagnosticLevel.OK
        return array
