"""``virtual_target``: publishes the escorted target's pose (geometry_msgs/PoseStamped).

Paths as in the paper: 'static', 'line' (constant velocity) and 'circle'
(centre, radius, angular rate: speed = radius * omega; the paper's circle is
radius 2 m around [6, 10, 0] at 0.1 rad/s); 'waypoints' (driven at
``speeds``, standing ``dwell_s`` at each); and 'recorded': a real target's
path, from the samples ``times_s`` / ``positions`` or read from a rosbag2
recording (``recording``, ``recording_topic``, ``recording_type``,
``recording_start_s``: :mod:`..recording.target_path`). Time counts from the
node's start.
The true pose also goes to ``/target/ground_truth``, even while ``pause_at_s``
silences the pose stream (fault injection).
"""

from __future__ import annotations

import time
from typing import Any, Callable, Sequence

from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data

from ..core.errors import ConvoyError, NodeStartError
from ..core.scenario_checks import TARGET_KEYS
from ..core.scenarios import TargetMotion, target_motion
from ..recording import schema as topics
from ..recording.target_path import recorded_target
from .common import descriptor, run_node


class VirtualTarget(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__('virtual_target', **kwargs)
        d = self.declare_parameter
        d('motion', 'line', descriptor("'static', 'line', 'circle', 'waypoints' or 'recorded'", read_only=True))
        d('start', [0.0, 0.0, 0.0], descriptor('initial position (static, line)', unit='m', read_only=True))
        d('velocity', [0.06, 0.0, 0.0], descriptor('velocity (line)', unit='m/s', read_only=True))
        d('center', [6.0, 10.0, 0.0], descriptor('circle centre', unit='m', read_only=True))
        d('radius', 2.0, descriptor('circle radius', unit='m', low=0.0, read_only=True))
        d('angular_rate', 0.1, descriptor('circle angular rate', unit='rad/s', read_only=True))
        d('start_angle', 0.0, descriptor('circle initial angle', unit='rad', read_only=True))
        d('waypoints', [0.0], descriptor('waypoints, flattened [x, y, z, ...] (waypoints)', unit='m', read_only=True))
        d('speeds', [0.05], descriptor('speed of each leg, or one for all (waypoints)', unit='m/s', read_only=True))
        d('dwell_s', [0.0], descriptor('time standing at each waypoint, or one for all (waypoints)', unit='s',
                                       read_only=True))
        d('times_s', [0.0], descriptor("samples' times from the start (recorded, without recording)", unit='s',
                                       read_only=True))
        d('positions', [0.0], descriptor("samples' positions, flattened [x, y, z, ...] (recorded, without "
                                         'recording)', unit='m', read_only=True))
        d('recording', '', descriptor('recorded: a rosbag2 recording (directory or .mcap) to replay the path '
                                      'from', read_only=True))
        d('recording_topic', '', descriptor("recorded: the target's pose topic in the recording", read_only=True))
        d('recording_type', '', descriptor("recorded: its message type ('' for the recorded one)", read_only=True))
        d('recording_start_s', 0.0, descriptor('recorded: replay from this far into the pose stream', unit='s',
                                               low=0.0, read_only=True))
        d('rate_hz', 20.0, descriptor('publishing rate', unit='Hz', low=0.1, high=1000.0, read_only=True))
        d('topic', topics.TARGET_POSE_TOPIC, descriptor('output topic', read_only=True))
        d('world_frame', topics.WORLD_FRAME, descriptor('frame of the pose', read_only=True))
        d('pause_at_s', -1.0, descriptor('fault injection: stop publishing this long after start '
                                         '(the target keeps moving); negative: never', unit='s', read_only=True))
        d('pause_s', 2.0, descriptor('how long the pose stream stays silent', unit='s', low=0.0, read_only=True))
        d('overflow_at_s', -1.0, descriptor('fault injection: publish one pose with x = 1e308 this long after '
                                            'start; negative: never', unit='s', read_only=True))
        g = lambda name: self.get_parameter(name).value  # noqa: E731
        self.overflowed = False
        try:
            self.motion = self._motion(g)
        except ConvoyError as exc:
            raise NodeStartError(f'virtual_target: cannot start: {exc}') from None
        self.frame = g('world_frame')
        self.publisher = self.create_publisher(PoseStamped, g('topic'), qos_profile_sensor_data)
        self.truth = self.create_publisher(PoseStamped, topics.TARGET_TRUTH_TOPIC, qos_profile_sensor_data)
        self.started = time.monotonic()
        self.create_timer(1.0 / g('rate_hz'), self._publish)
        self.get_logger().info(f"virtual_target: {self.motion.motion} path on {g('topic')}")

    @staticmethod
    def _motion(g: Callable[[str], Any]) -> TargetMotion:
        """The path the parameters describe, validated by the scenario parser
        (in 3D: 2D paths padded with z = 0 pass)."""
        if g('motion') == 'recorded' and g('recording'):
            return recorded_target(g('recording'), g('recording_topic') or topics.TARGET_POSE_TOPIC,
                                   g('recording_type') or None, 3, g('recording_start_s'))
        triples = lambda name: [list(g(name)[i:i + 3]) for i in range(0, len(g(name)), 3)]  # noqa: E731
        one_or_all = lambda name: g(name)[0] if len(g(name)) == 1 else list(g(name))  # noqa: E731
        given = {'motion': g('motion'), 'start': list(g('start')), 'velocity': list(g('velocity')),
                 'center': list(g('center')), 'radius': g('radius'), 'angular_rate': g('angular_rate'),
                 'start_angle': g('start_angle'), 'waypoints': triples('waypoints'), 'speeds': one_or_all('speeds'),
                 'dwell_s': one_or_all('dwell_s'), 'times_s': list(g('times_s')), 'positions': triples('positions')}
        # Every path parameter is declared; the motion uses its own ones.
        return target_motion({key: value for key, value in given.items()
                              if key in TARGET_KEYS.get(g('motion'), given)}, 3)

    def _publish(self) -> None:
        elapsed = time.monotonic() - self.started
        pause_at = self.get_parameter('pause_at_s').value
        position = self.motion.position(elapsed)
        msg = PoseStamped()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.frame
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(x) for x in position)
        msg.pose.orientation.w = 1.0
        self.truth.publish(msg)
        if 0 <= pause_at <= elapsed < pause_at + self.get_parameter('pause_s').value:
            return  # the stream is lost; the target itself moves on
        overflow_at = self.get_parameter('overflow_at_s').value
        if 0 <= overflow_at <= elapsed and not self.overflowed:
            self.overflowed = True
            bad = PoseStamped()
            bad.header, bad.pose.orientation.w = msg.header, 1.0
            bad.pose.position.x = 1e308  # finite, and overflows whatever squares it
            self.publisher.publish(bad)
            return
        self.publisher.publish(msg)


def main(args: Sequence[str] | None = None) -> int:
    return run_node(VirtualTarget, args)


if __name__ == '__main__':
    raise SystemExit(main())
