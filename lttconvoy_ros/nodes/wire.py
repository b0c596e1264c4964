"""The messages a convoy node hears and sends on every tick, as CDR bytes.

rclpy turns every message it delivers into Python objects: for an Odometry
that is a dozen nested messages, each built twice, and two 36-number
covariance arrays, which cost more CPU than the whole control step; a node
hearing six neighbours at 20 Hz spent most of its CPU on it (rosbags' CDR
reader is faster, but importing it and building its type store takes longer
than a node's whole start-up budget). So the convoy node subscribes to its
pose, target and neighbour topics raw (``raw=True``) and reads here only
what it uses: the stamp, the frame, the position and the
orientation, an Odometry target's linear velocity, a Vector3Stamped's vector,
a neighbour's fleet state (:func:`read_fleet_state`).
What it publishes every tick (cmd_vel, u*, v_hat, its DiagnosticArray, its
fleet state) is written here as bytes, which rclpy's ``publish`` sends as
they are.

The layout is ROS 2's CDR (XCDR1, as rclpy's serializer writes it with
rmw_fastrtps_cpp, the middleware installed here): a 4-byte encapsulation header whose second byte is 1 for little
endian and 0 for big endian, then the fields in order, each number aligned
to its own size counted from the end of that header, a string as a uint32
length (its terminating NUL included) and its bytes, fixed arrays inline.
Tested against rclpy's own serializer and reader, and rosbags' (``test_wire.py``).
Bytes that do not parse raise :class:`WireError`; the node drops and counts
the message like any other it refuses.
"""

from __future__ import annotations

import struct
from typing import NamedTuple

LAYOUTS = ('odometry', 'pose_with_covariance', 'pose')
"""What :func:`read_pose` reads: nav_msgs/Odometry, geometry_msgs/PoseWithCovarianceStamped,
geometry_msgs/PoseStamped."""

_HEADER_BYTES = 4
_COVARIANCE_BYTES = 36 * 8
_POSE_BYTES = 7 * 8
_TWIST_BYTES = 6 * 8
_STAMP = {endian: struct.Struct(endian + 'iI') for endian in '<>'}
_LENGTH = {endian: struct.Struct(endian + 'I') for endian in '<>'}
_POSE = {endian: struct.Struct(endian + '7d') for endian in '<>'}
_VECTOR = {endian: struct.Struct(endian + '3d') for endian in '<>'}
_DOUBLE = {endian: struct.Struct(endian + 'd') for endian in '<>'}
_LITTLE = b'\x00\x01\x00\x00'  # the encapsulation header this module writes
_PADDING = bytes(8)


class WireError(ValueError):
    """A message's bytes are not the CDR of its type."""


class Quaternion(NamedTuple):
    x: float
    y: float
    z: float
    w: float


class WirePose(NamedTuple):
    """What the convoy node uses of a stamped pose."""

    stamp_ns: int
    frame_id: str
    position: tuple[float, float, float]
    """m"""
    orientation: Quaternion
    linear_velocity: tuple[float, float, float] | None
    """m/s, an Odometry's twist.twist.linear (None for the other layouts)."""
    position_variances: tuple[float, float, float] | None = None
    """m^2: the position covariance's x, y, z diagonal entries (an
    Odometry's, a PoseWithCovarianceStamped's; None for a PoseStamped)."""
    twist_frame_id: str | None = None
    """An Odometry's child_frame_id, the frame its twist is given in (None for the other layouts)."""


class WireVector(NamedTuple):
    """A geometry_msgs/Vector3Stamped."""

    stamp_ns: int
    frame_id: str
    vector: tuple[float, float, float]


def read_pose(data: bytes, layout: str) -> WirePose:
    """The pose in ``data``, the CDR of a message of ``layout`` (:data:`LAYOUTS`)."""
    endian = _endian(data)
    try:
        stamp_ns, frame_id, offset = _header(data, endian)
        child_frame_id = None
        if layout == 'odometry':
            child_frame_id, offset = _string(data, offset, endian)
        offset = _aligned(offset, 8)
        values = _POSE[endian].unpack_from(data, offset)
        end = offset + _POSE_BYTES
        velocity = variance = None
        if layout in ('odometry', 'pose_with_covariance'):
            variance = tuple(_DOUBLE[endian].unpack_from(data, end + 8 * index)[0] for index in (0, 7, 14))
        if layout == 'odometry':
            twist = end + _COVARIANCE_BYTES
            velocity = _VECTOR[endian].unpack_from(data, twist)
            end = twist + _TWIST_BYTES + _COVARIANCE_BYTES
        elif layout == 'pose_with_covariance':
            end += _COVARIANCE_BYTES
        elif layout != 'pose':
            raise ValueError(f'unknown pose layout {layout!r}: one of {LAYOUTS}')
    except struct.error as exc:
        raise WireError(f'truncated {layout} message ({len(data)} bytes): {exc}') from None
    if len(data) < end:
        raise WireError(f'truncated {layout} message: {len(data)} bytes, at least {end} expected')
    return WirePose(stamp_ns, frame_id, values[:3], Quaternion(*values[3:]), velocity, variance, child_frame_id)


class WireFleetState(NamedTuple):
    """A robot's compact state (sensor_msgs/MultiDOFJointState, :func:`write_fleet_state`)."""

    pose: WirePose
    """Its base's pose (linear_velocity None)."""
    body_frame: str
    """The one joint name: the robot's base frame, ``<robot>/base_link``."""
    u: tuple[float, float, float] | None
    """The velocity its controller commands its controlled point (u*), m/s;
    None while no controller steers the robot."""


def read_fleet_state(data: bytes) -> WireFleetState:
    """The fleet state in ``data`` (the CDR of a sensor_msgs/MultiDOFJointState
    of one robot: one joint name, one transform, at most one twist; wrenches
    are skipped)."""
    endian = _endian(data)
    length = _LENGTH[endian]
    try:
        stamp_ns, frame_id, offset = _header(data, endian)
        counts = []
        offset = _aligned(offset, 4)
        (names,) = length.unpack_from(data, offset)
        if names != 1:
            raise WireError(f'a fleet state names one robot, not {names}')
        body_frame, offset = _string(data, offset + 4, endian)
        for what, size in (('transforms', _POSE_BYTES), ('twists', _TWIST_BYTES)):
            offset = _aligned(offset, 4)
            (count,) = length.unpack_from(data, offset)
            counts.append(count)
            offset = _aligned(offset + 4, 8) if count else offset + 4
            if count == 1 and what == 'transforms':
                values = _POSE[endian].unpack_from(data, offset)
            elif count == 1:
                u = _VECTOR[endian].unpack_from(data, offset)
            offset += count * size
        offset = _aligned(offset, 4)
        (wrenches,) = length.unpack_from(data, offset)
        offset = _aligned(offset + 4, 8) + wrenches * _TWIST_BYTES if wrenches else offset + 4
    except struct.error as exc:
        raise WireError(f'truncated fleet state ({len(data)} bytes): {exc}') from None
    if counts[0] != 1 or counts[1] > 1:
        raise WireError(f'a fleet state holds one transform and at most one twist, not {counts[0]} and {counts[1]}')
    if len(data) < offset:
        raise WireError(f'truncated fleet state: {len(data)} bytes, at least {offset} expected')
    pose = WirePose(stamp_ns, frame_id, values[:3], Quaternion(*values[3:]), None)
    return WireFleetState(pose, body_frame, u if counts[1] else None)


def read_vector(data: bytes) -> WireVector:
    """The Vector3Stamped in ``data`` (its CDR)."""
    endian = _endian(data)
    try:
        stamp_ns, frame_id, offset = _header(data, endian)
        vector = _VECTOR[endian].unpack_from(data, _aligned(offset, 8))
    except struct.error as exc:
        raise WireError(f'truncated Vector3Stamped message ({len(data)} bytes): {exc}') from None
    return WireVector(stamp_ns, frame_id, vector)


def _endian(data: bytes) -> str:
    if len(data) < _HEADER_BYTES or data[0] != 0 or data[1] not in (0, 1):
        raise WireError(f'not a CDR message: encapsulation header {bytes(data[:4]).hex()!r}')
    return '<' if data[1] == 1 else '>'


def _header(data: bytes, endian: str) -> tuple[int, str, int]:
    """std_msgs/Header at the start: (stamp ns, frame_id, the offset after it)."""
    sec, nanosec = _STAMP[endian].unpack_from(data, _HEADER_BYTES)
    if nanosec >= 1_000_000_000:
        raise WireError(f'stamp nanoseconds {nanosec} >= 1e9')
    frame_id, offset = _string(data, _HEADER_BYTES + 8, endian)
    return sec * 1_000_000_000 + nanosec, frame_id, offset


def _string(data: bytes, offset: int, endian: str) -> tuple[str, int]:
    """The string at ``offset`` (aligned first) and the offset after it."""
    offset = _aligned(offset, 4)
    (length,) = _LENGTH[endian].unpack_from(data, offset)
    start = offset + 4
    end = start + length
    if end > len(data):
        raise WireError(f'string of {length} bytes runs past the end of a {len(data)}-byte message')
    if length == 0:  # no bytes, not even the NUL: taken as the empty string
        return '', end
    if data[end - 1] != 0:
        raise WireError('string without its terminating NUL')
    try:
        return bytes(data[start:end - 1]).decode('utf-8'), end
    except UnicodeDecodeError as exc:
        raise WireError(f'string is not UTF-8: {exc}') from None


def _aligned(offset: int, size: int) -> int:
    """``offset`` moved on to a multiple of ``size`` counted from the end of the encapsulation header."""
    return offset + (-(offset - _HEADER_BYTES)) % size


def write_vector(stamp_ns: int, frame_id: str, vector: tuple[float, float, float]) -> bytes:
    """A geometry_msgs/Vector3Stamped."""
    out = _Writer()
    out.header(stamp_ns, frame_id)
    out.doubles(vector)
    return out.done()


def write_twist(linear: tuple[float, float, float], angular: tuple[float, float, float]) -> bytes:
    """A geometry_msgs/Twist."""
    out = _Writer()
    out.doubles(linear + angular)
    return out.done()


def write_twist_stamped(stamp_ns: int, frame_id: str, linear: tuple[float, float, float],
                        angular: tuple[float, float, float]) -> bytes:
    """A geometry_msgs/TwistStamped."""
    out = _Writer()
    out.header(stamp_ns, frame_id)
    out.doubles(linear + angular)
    return out.done()


def write_fleet_state(stamp_ns: int, frame_id: str, body_frame: str, position: tuple[float, float, float],
                      orientation: tuple[float, float, float, float], u: tuple[float, float, float] | None) -> bytes:
    """A sensor_msgs/MultiDOFJointState of one robot: its base's pose in
    ``frame_id`` (the transform of joint ``body_frame``) and, unless None,
    its u* (m/s) as the twist's linear part; no wrench."""
    out = _Writer()
    out.header(stamp_ns, frame_id)
    out.length(1)
    out.string(body_frame)
    out.length(1)
    out.doubles(position + orientation)
    out.length(0 if u is None else 1)
    if u is not None:
        out.doubles(u + (0.0, 0.0, 0.0))
    out.length(0)  # wrenches
    return out.done()


def write_diagnostics(stamp_ns: int, statuses: list[tuple[int, str, str, str, dict[str, str]]]) -> bytes:
    """A diagnostic_msgs/DiagnosticArray of (level, name, message, hardware_id, {key: value}) statuses."""
    out = _Writer()
    out.header(stamp_ns, '')
    out.length(len(statuses))
    for level, name, message, hardware_id, values in statuses:
        out.octet(level)
        for text in (name, message, hardware_id):
            out.string(text)
        out.length(len(values))
        for key, value in values.items():
            out.string(key)
            out.string(value)
    return out.done()


class _Writer:
    """Little-endian CDR, appended piece by piece."""

    def __init__(self) -> None:
        self._data = bytearray(_LITTLE)

    def _align(self, alignment: int) -> None:
        pad = -(len(self._data) - _HEADER_BYTES) % alignment
        if pad:
            self._data += _PADDING[:pad]

    def header(self, stamp_ns: int, frame_id: str) -> None:
        self._align(4)
        self._data += _STAMP['<'].pack(*divmod(int(stamp_ns), 1_000_000_000))
        self.string(frame_id)

    def string(self, text: str) -> None:
        encoded = text.encode('utf-8')
        self._align(4)
        self._data += _LENGTH['<'].pack(len(encoded) + 1)
        self._data += encoded
        self._data.append(0)

    def length(self, count: int) -> None:
        self._align(4)
        self._data += _LENGTH['<'].pack(count)

    def octet(self, value: int) -> None:
        self._data.append(value)

    def doubles(self, values: tuple[float, ...]) -> None:
        self._align(8)
        self._data += struct.pack(f'<{len(values)}d', *values)

    def done(self) -> bytes:
        return bytes(self._data)
