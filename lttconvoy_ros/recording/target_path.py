"""A real target's path, read from any rosbag2 recording (MCAP or SQLite 3,
written by ``ros2 bag record``, rosbags, or this package) to replay it in the
simulator, the fleet runner and ``virtual_target``.

The target's pose stream is one topic of one of :data:`POSITION_OF`'s types.
Samples are taken at their header stamps (the log time where a stamp is 0),
in time order; samples with a non-finite position and repeats of a time are
dropped; all must be in one frame. The path is shifted in time so that the
sample at ``start_s`` seconds into the stream is the run's t = 0.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..core.errors import RecordingError
from ..core.scenarios import TargetMotion, target_motion

# Where each pose type keeps its position.
POSITION_OF: dict[str, Callable[[Any], Any]] = {
    'geometry_msgs/msg/PoseStamped': lambda m: m.pose.position,
    'geometry_msgs/msg/PoseWithCovarianceStamped': lambda m: m.pose.pose.position,
    'nav_msgs/msg/Odometry': lambda m: m.pose.pose.position,
    'geometry_msgs/msg/PointStamped': lambda m: m.point,
    'geometry_msgs/msg/TransformStamped': lambda m: m.transform.translation,
}


def _messages(path: Path, topic: str, msgtype: str | None) -> tuple[str, list[tuple[int, Any]]]:
    """(the topic's type, [(log time ns, message)]) of one topic, by rosbags."""
    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.rosbag2 import ReaderError
    from rosbags.typesys import Stores, get_typestore

    try:
        with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
            connections = [c for c in reader.connections if c.topic == topic]
            if not connections:
                topics = sorted({f'{c.topic} ({c.msgtype})' for c in reader.connections})
                raise RecordingError(f'{path}: no topic {topic}; it holds {", ".join(topics) or "no topics"}')
            found = connections[0].msgtype
            if msgtype is not None and found != msgtype:
                raise RecordingError(f'{path}: {topic} carries {found}, not {msgtype}')
            if found not in POSITION_OF:
                raise RecordingError(f'{path}: {topic} carries {found}; a target path is read from one of '
                                     f'{", ".join(sorted(POSITION_OF))}')
            return found, [(log_ns, reader.deserialize(raw, connection.msgtype))
                           for connection, log_ns, raw in reader.messages(connections=connections)]
    except (AnyReaderError, ReaderError, FileNotFoundError) as exc:
        raise RecordingError(f'{path}: cannot be read as a rosbag2 recording ({exc}); give its directory (with '
                             'metadata.yaml) or its .mcap file; an unfinalized one: lttconvoy-recover') from None


def recorded_target(path: str | Path, topic: str, msgtype: str | None = None, dimension: int = 2,
                    start_s: float = 0.0, frame: str | None = None) -> TargetMotion:
    """The target path ('recorded' :class:`TargetMotion`) on ``topic`` of
    the recording at ``path``: ``msgtype`` (default: the recorded one; named,
    it must be the recorded one), ``dimension`` 2 (x, y) or 3, from
    ``start_s`` s into the stream, in ``frame`` (default: whichever the
    first sample is in). Raises RecordingError, ScenarioError."""
    path = Path(path)
    if not path.exists():
        raise RecordingError(f'{path}: no such file or directory')
    found, messages = _messages(path, topic, msgtype)
    position_of = POSITION_OF[found]
    samples: dict[int, tuple[float, ...]] = {}
    frames: set[str] = set()
    for log_ns, message in messages:
        stamp = message.header.stamp
        stamp_ns = int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec) or int(log_ns)
        point = position_of(message)
        position = (float(point.x), float(point.y), float(point.z))[:dimension]
        if not all(math.isfinite(x) and abs(x) < 1e9 for x in position):
            continue
        frames.add(str(message.header.frame_id))
        samples.setdefault(stamp_ns, position)
    wanted = frame if frame is not None else next((str(m.header.frame_id) for _, m in messages), '')
    if frames - {wanted}:
        raise RecordingError(f'{path}: {topic} has poses in the frames {sorted(frames)}; a target path is read in '
                             f'one frame ({wanted!r}): record it in the world frame')
    stamps = np.array(sorted(samples), dtype=np.int64)
    if len(stamps) < 2:
        raise RecordingError(f'{path}: {topic} holds {len(stamps)} usable pose(s); a path needs two or more')
    times = (stamps - stamps[0]) / 1e9 - float(start_s)
    kept = times >= 0.0
    if kept.sum() < 2:
        raise RecordingError(f'{path}: {topic} lasts {times[-1] + start_s:.1f} s; nothing to replay from '
                             f'start_s {start_s:g} s')
    times = times[kept] - times[kept][0]
    positions = [list(samples[int(stamp)]) for stamp in stamps[kept]]
    return target_motion({'motion': 'recorded', 'times_s': times.tolist(), 'positions': positions}, dimension)
