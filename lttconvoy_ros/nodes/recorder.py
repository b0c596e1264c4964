"""``recorder``: writes the fleet's topics to a rosbag2 MCAP directory.

Readable by ``ros2 bag info``, Foxglove and :mod:`rosbags`. The fleet's
topics are subscribed at start-up, so nothing is missed while discovery runs,
with QoS that matches their publishers: best effort for odometry and the
target (matches reliable and best-effort bases), reliable for what the convoy
nodes publish reliably. ``extra_topics`` are subscribed like ``ros2 bag record``
does, once a publisher is discovered, reliable if every publisher is. Per
robot of ``fleet``: odom, ground_truth, cmd_vel, convoy/desired_velocity,
convoy/fleet_state, convoy/target_velocity_estimate and convoy/state; plus /target/pose, /diagnostics and any
``extra_topics`` ("topic:package/msg/Type"). On a fleet over WiFi, one
recorder per robot (``fleet`` that robot, ``shared_topics`` false) keeps
each robot's topics off the air; the analysis reads a directory of such
recordings as one. Messages are stored as received
(serialized CDR), stamped with their receive time, like ``ros2 bag record``.

On SIGINT/SIGTERM the file is finalized, so nothing received is lost. Every
``flush_period_s`` what was received is written to disk as a complete MCAP
chunk, so a SIGKILL (or a power cut) loses at most that much: the analysis
reads a file without its summary up to its last complete chunk. Without an
``output``, every start records to a new directory
``<record_dir>/<label>_<YYYY_MM_DD-HH_MM_SS>`` (rosbag2's naming), so a
relaunch never finds its recording taken; an ``output`` that exists is refused
unless ``overwrite`` is true.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Sequence

from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from ..core.errors import ConvoyError, NodeStartError
from ..fleet import status
from ..recording import schema as topics
from ..recording.bag import BagWriter, stamped_output
from .common import descriptor, message_class, run_node

RECORD_DEPTH = 1000
DEFAULT_RECORD_DIR = 'lttconvoy_recordings'
DEFAULT_LABEL = 'rosbag2'  # rosbag2's own name for a recording nobody named


def fleet_topics(fleet: Sequence[str], cmd_vel_type: str = topics.TWIST,
                 shared: bool = True) -> dict[str, tuple[str, bool]]:
    """topic -> (message type, reliable) of everything a fleet run publishes:
    each robot's topics, and (``shared``) the target's and /diagnostics."""
    result = {topics.TARGET_POSE_TOPIC: (topics.POSE_STAMPED, False),
              topics.TARGET_TRUTH_TOPIC: (topics.POSE_STAMPED, False),
              topics.DIAGNOSTICS_TOPIC: (topics.DIAGNOSTIC_ARRAY, True)} if shared else {}
    for robot in fleet:
        result[topics.odom_topic(robot)] = (topics.ODOMETRY, False)
        result[topics.ground_truth_topic(robot)] = (topics.ODOMETRY, False)
        result[topics.cmd_vel_topic(robot)] = (cmd_vel_type, True)
        result[topics.desired_velocity_topic(robot)] = (topics.VECTOR3_STAMPED, True)
        result[topics.velocity_estimate_topic(robot)] = (topics.VECTOR3_STAMPED, True)
        result[topics.fleet_state_topic(robot)] = (topics.MULTI_DOF_JOINT_STATE, False)
        result[topics.controller_state_topic(robot)] = (topics.DIAGNOSTIC_ARRAY, True)
    return result


class Recorder(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__('recorder', **kwargs)
        d = self.declare_parameter
        d('output', '', descriptor("output directory of the rosbag2 MCAP recording; '' for a new one, "
                                   '<record_dir>/<label>_<YYYY_MM_DD-HH_MM_SS>', read_only=True))
        d('record_dir', DEFAULT_RECORD_DIR, descriptor("where recordings without an output go, one new directory per "
                                                       'start', read_only=True))
        d('label', DEFAULT_LABEL, descriptor('the first part of a new recording\'s name: the robot, or base for '
                                             'the base station', read_only=True))
        d('overwrite', False, descriptor('replace an existing output (a given one: a new one never exists)',
                                         read_only=True))
        d('fleet', [''], descriptor('robot names whose topics are recorded', read_only=True))
        d('cmd_vel_stamped', False, descriptor('cmd_vel is TwistStamped', read_only=True))
        d('extra_topics', [''], descriptor('more topics as "topic:package/msg/Type"', read_only=True))
        d('shared_topics', True, descriptor("also record the target's topics and /diagnostics; false for a "
                                            "recorder on a robot that keeps only that robot's own topics (they "
                                            'then never leave the robot)', read_only=True))
        d('scenario_yaml', '', descriptor('scenario (YAML text) stored in metadata.yaml for the analysis',
                                          read_only=True))
        d('flush_period_s', 1.0, descriptor('write what was received to disk at least this often: a SIGKILL '
                                            'loses at most this much (0: only when 1 MiB is buffered)',
                                            unit='s', low=0.0, read_only=True))
        g = lambda name: self.get_parameter(name).value  # noqa: E731
        output = g('output') or str(self._new_output(g('record_dir'), g('label')))
        fleet = [name for name in g('fleet') if name]
        known = fleet_topics(fleet, topics.TWIST_STAMPED if g('cmd_vel_stamped') else topics.TWIST,
                             bool(g('shared_topics')))
        extra: dict[str, str] = {}
        for entry in (e for e in g('extra_topics') if e):
            topic, _, msgtype = entry.partition(':')
            if msgtype.count('/') != 2:
                raise NodeStartError(f'recorder: extra_topics entry {entry!r} must be "topic:package/msg/Type"')
            extra[topic] = msgtype
        wanted = {topic: msgtype for topic, (msgtype, _) in known.items()} | extra
        try:
            classes = {topic: message_class(msgtype) for topic, msgtype in wanted.items()}
        except (ImportError, AttributeError, NodeStartError) as exc:
            raise NodeStartError(f'recorder: unknown message type: {exc}') from None
        try:
            self.writer: BagWriter | None = BagWriter(output, overwrite=bool(g('overwrite')))
        except ConvoyError as exc:
            raise NodeStartError(f'recorder: cannot start: {exc}') from None
        if g('scenario_yaml'):
            self.writer.set_scenario(g('scenario_yaml'))
        self.wanted = extra
        self.classes = classes
        self.subscribed: set[str] = set()
        self.heard: set[str] = set()    # topics a message has arrived on (logged once)
        self.last_message_s = 0.0       # monotonic s of the last message: the shutdown drains until they stop
        self.exit_code = 0
        for topic, (msgtype, reliable) in known.items():
            self._subscribe(topic, msgtype, reliable)
        self._subscribe_to_publishers()
        self.create_timer(0.2, self._subscribe_to_publishers)
        if g('flush_period_s') > 0:
            self.create_timer(g('flush_period_s'), self._flush)
        self.get_logger().info(f'recording {len(wanted)} topics to {output}')
        status.announce(self.get_name(), status.Event.RECORDING, output=str(output))

    @staticmethod
    def _new_output(record_dir: str, label: str) -> Path:
        if not record_dir or not label or '/' in label:
            raise NodeStartError(f'recorder: cannot start: with no output, record_dir and label name the new '
                                 f"recording (got record_dir={record_dir!r}, label={label!r}; a label has no '/'): "
                                 'e.g. -p record_dir:=runs -p label:=hunter1')
        return stamped_output(record_dir, label)

    def _subscribe_to_publishers(self) -> None:
        for topic, msgtype in self.wanted.items():
            if topic in self.subscribed:
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue
            reliable = all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in publishers)
            self._subscribe(topic, msgtype, reliable)

    def _subscribe(self, topic: str, msgtype: str, reliable: bool) -> None:
        qos = QoSProfile(depth=RECORD_DEPTH, reliability=(ReliabilityPolicy.RELIABLE if reliable
                                                         else ReliabilityPolicy.BEST_EFFORT))
        self.create_subscription(self.classes[topic], topic,
                                 lambda data, t=topic, m=msgtype: self._on_message(t, m, data), qos, raw=True)
        self.subscribed.add(topic)
        self.get_logger().info(f'subscribed to {topic} ({"reliable" if reliable else "best effort"})')

    def _on_message(self, topic: str, msgtype: str, data: bytes) -> None:
        self.last_message_s = time.monotonic()  # the shutdown drains until the messages stop
        if topic not in self.heard:
            self.heard.add(topic)
            self.get_logger().info(f'first message on {topic}')
            status.announce(self.get_name(), status.Event.FIRST_MESSAGE, topic=topic)
        if self.writer is not None:
            try:
                self.writer.write_cdr(topic, msgtype, self.get_clock().now().nanoseconds, data)
            except OSError as exc:
                self._fail(exc)

    def _flush(self) -> None:
        if self.writer is not None:
            try:
                self.writer.flush()
            except OSError as exc:
                self._fail(exc)

    def _fail(self, exc: OSError) -> None:
        """A write failed (a full disk): say so in one line, keep what is on
        disk (lttconvoy-recover makes it a valid recording) and stop."""
        path = self.writer.path if self.writer is not None else '?'
        self.get_logger().error(f'recorder: cannot write {path}: {exc.strerror or exc}; what was written before '
                                f'is kept: lttconvoy-recover {path} <new directory> makes it readable')
        self.writer = None  # no close: finalizing would write again
        self.exit_code = 1
        self.context.try_shutdown()

    def finalize(self) -> None:
        if self.writer is not None:
            count = self.writer.message_count
            try:
                self.writer.close()
            except OSError as exc:
                self._fail(exc)
                return
            self.get_logger().info(f'recording finalized: {count} messages in {self.writer.path}')
            self.writer = None


def main(args: Sequence[str] | None = None) -> int:
    # Half a second of draining: what is already on the wire gets recorded.
    return run_node(Recorder, args, on_shutdown=lambda node: node.finalize(), drain_s=0.5)


if __name__ == '__main__':
    raise SystemExit(main())
