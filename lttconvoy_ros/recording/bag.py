"""Writing rosbag2 MCAP directories with rosbags (no rclpy needed).

The layout is what ``ros2 bag record -s mcap`` makes: a directory with
``metadata.yaml`` and one ``.mcap`` file, readable by ``ros2 bag info``,
Foxglove and :mod:`rosbags`.
"""

from __future__ import annotations

import math
import shutil
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from rosbags.rosbag2 import Writer
from rosbags.rosbag2.enums import StoragePlugin

from ..core.errors import RecordingError, RecordingExistsError
from .schema import SCENARIO_FILE, SCENARIO_KEY, TYPESTORE

STAMP_FORMAT = '%Y_%m_%d-%H_%M_%S'
"""rosbag2's: a recording without a name goes to rosbag2_<YYYY_MM_DD-HH_MM_SS>."""


def stamped_output(record_dir: str | Path, label: str, started_s: float | None = None) -> Path:
    """A new directory name ``<record_dir>/<label>_<YYYY_MM_DD-HH_MM_SS>``
    (local time of ``started_s``, default now), as ``ros2 bag record``
    names its recordings: every launch records afresh, and the recordings of
    one run (a robot's, the base station's) read together by their times
    (:func:`.reader.recording_runs`). A name taken in the same second gets
    ``_2``, ``_3``, ..."""
    stamp = time.strftime(STAMP_FORMAT, time.localtime(time.time() if started_s is None else started_s))
    base = Path(record_dir) / f'{label}_{stamp}'
    path, count = base, 1
    while path.exists():
        count += 1
        path = base.with_name(f'{base.name}_{count}')
    return path


def prepare_output(path: str | Path, overwrite: bool) -> Path:
    """Check (or clear, with ``overwrite``) the output directory of a recording."""
    path = Path(path)
    if path.exists():
        if not overwrite:
            raise RecordingExistsError(
                f'{path} already exists; choose another output or allow replacing it '
                '(--overwrite on the command line, -p overwrite:=true for the recorder node)')
        if path.is_dir():
            shutil.rmtree(path)
        else:
            path.unlink()
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


class BagWriter:
    """Append messages (objects or CDR bytes) to a new rosbag2 MCAP directory."""

    def __init__(self, path: str | Path, overwrite: bool = False) -> None:
        self.path = prepare_output(path, overwrite)
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._connections: dict[str, Any] = {}
        self.message_count = 0

    def _connection(self, topic: str, msgtype: str) -> Any:
        connection = self._connections.get(topic)
        if connection is None:
            connection = self._writer.add_connection(topic, msgtype, typestore=TYPESTORE)
            self._connections[topic] = connection
        elif connection.msgtype != msgtype:
            raise RecordingError(f'topic {topic} carries {connection.msgtype}, not {msgtype}')
        return connection

    def write(self, topic: str, msgtype: str, stamp_ns: int, message: Any) -> None:
        """Serialize a rosbags message object and append it (stamp in ns)."""
        self.write_cdr(topic, msgtype, stamp_ns, TYPESTORE.serialize_cdr(message, msgtype))

    def write_cdr(self, topic: str, msgtype: str, stamp_ns: int, data: bytes | memoryview) -> None:
        """Append already serialized CDR bytes (from a raw ROS subscription)."""
        self._writer.write(self._connection(topic, msgtype), int(stamp_ns), data)
        self.message_count += 1

    def flush(self) -> None:
        """Write the messages buffered so far to disk as a complete MCAP chunk.

        rosbags 0.11 closes a chunk only at 1 MiB; a file killed before its
        summary is written is read back up to its last complete chunk, so this
        bounds what a SIGKILL loses. Uses the MCAP storage's close_chunk (no
        public flush in rosbags 0.11; checked, a no-op if it is missing).
        """
        storage = getattr(self._writer, 'storage', None)
        chunk = getattr(storage, 'chunk', None)
        if storage is None or chunk is None or not hasattr(storage, 'close_chunk'):
            return
        if chunk.bio.tell():
            storage.close_chunk()
        storage.bio.flush()

    def set_scenario(self, scenario: Any) -> None:
        """Store the scenario (or its YAML text) in metadata.yaml, for the analysis."""
        import yaml

        from ..core.scenarios import scenario_to_dict
        text = scenario if isinstance(scenario, str) else yaml.safe_dump(scenario_to_dict(scenario), sort_keys=False)
        self._writer.set_custom_data(SCENARIO_KEY, text)
        (self.path / SCENARIO_FILE).write_text(text)

    def close(self) -> None:
        """Finalize the MCAP file and write metadata.yaml."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None  # type: ignore[assignment]

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# -- message builders (rosbags classes) -------------------------------------------
_types = TYPESTORE.types


def _time(stamp_ns: int) -> Any:
    return _types['builtin_interfaces/msg/Time'](sec=int(stamp_ns // 1_000_000_000),
                                                 nanosec=int(stamp_ns % 1_000_000_000))


def header(stamp_ns: int, frame_id: str) -> Any:
    return _types['std_msgs/msg/Header'](stamp=_time(stamp_ns), frame_id=frame_id)


def vector3(values: Sequence[float]) -> Any:
    padded = list(values) + [0.0] * (3 - len(values))
    return _types['geometry_msgs/msg/Vector3'](x=float(padded[0]), y=float(padded[1]),
                                               z=float(padded[2]))


def yaw_quaternion(yaw: float) -> Any:
    return _types['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=math.sin(yaw / 2),
                                                  w=math.cos(yaw / 2))


def pose(position: Sequence[float], yaw: float) -> Any:
    padded = list(position) + [0.0] * (3 - len(position))
    point = _types['geometry_msgs/msg/Point'](x=float(padded[0]), y=float(padded[1]),
                                              z=float(padded[2]))
    return _types['geometry_msgs/msg/Pose'](position=point, orientation=yaw_quaternion(yaw))


def twist(linear: Sequence[float], angular_z: float = 0.0) -> Any:
    return _types['geometry_msgs/msg/Twist'](linear=vector3(linear),
                                             angular=vector3([0.0, 0.0, angular_z]))


def odometry(stamp_ns: int, frame_id: str, child_frame_id: str, position: Sequence[float],
             yaw: float, linear: Sequence[float], angular_z: float) -> Any:
    """Odometry with the pose in ``frame_id`` and the twist in the child frame."""
    covariance = np.zeros(36)
    return _types['nav_msgs/msg/Odometry'](
        header=header(stamp_ns, frame_id), child_frame_id=child_frame_id,
        pose=_types['geometry_msgs/msg/PoseWithCovariance'](pose=pose(position, yaw),
                                                            covariance=covariance),
        twist=_types['geometry_msgs/msg/TwistWithCovariance'](twist=twist(linear, angular_z),
                                                              covariance=covariance.copy()))


def pose_stamped(stamp_ns: int, frame_id: str, position: Sequence[float], yaw: float = 0.0) -> Any:
    return _types['geometry_msgs/msg/PoseStamped'](header=header(stamp_ns, frame_id),
                                                   pose=pose(position, yaw))


def vector3_stamped(stamp_ns: int, frame_id: str, values: Sequence[float]) -> Any:
    return _types['geometry_msgs/msg/Vector3Stamped'](header=header(stamp_ns, frame_id),
                                                      vector=vector3(values))


def diagnostic_array(stamp_ns: int, statuses: Sequence[tuple[int, str, str, str, dict[str, str]]]) -> Any:
    """statuses: (level, name, message, hardware_id, key-values)."""
    status_type = _types['diagnostic_msgs/msg/DiagnosticStatus']
    key_value = _types['diagnostic_msgs/msg/KeyValue']
    return _types['diagnostic_msgs/msg/DiagnosticArray'](
        header=header(stamp_ns, ''),
        status=[status_type(level=int(level), name=name, message=message,
                            hardware_id=hardware_id,
                            values=[key_value(key=k, value=v) for k, v in values.items()])
                for level, name, message, hardware_id, values in statuses])
