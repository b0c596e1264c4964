"""The convoy node's CDR reader against rclpy's serializer and rosbags' (no DDS)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message

from lttconvoy_ros.nodes.wire import WireError, read_pose, read_vector

FRAMES = ['', 'm', 'map', 'mapx', 'world_frame_7', 'kartta-ö']  # every padding length, and UTF-8


def _stamp(msg, sec, nanosec):
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec


def _message(layout, rng, frame):
    msg = {'odometry': Odometry, 'pose_with_covariance': PoseWithCovarianceStamped, 'pose': PoseStamped}[layout]()
    _stamp(msg, int(rng.integers(-2**31, 2**31)), int(rng.integers(0, 10**9)))
    msg.header.frame_id = frame
    pose = msg.pose.pose if layout != 'pose' else msg.pose
    pose.position.x, pose.position.y, pose.position.z = (float(v) for v in rng.normal(0, 100, 3))
    q = rng.normal(0, 1, 4)
    pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = (float(v) for v in q)
    if layout != 'pose':
        msg.pose.covariance = rng.normal(0, 1, 36)
    if layout == 'odometry':
        msg.child_frame_id = frame[::-1] + 'x' * int(rng.integers(0, 9))
        msg.twist.twist.linear.x, msg.twist.twist.linear.y, msg.twist.twist.linear.z = \
            (float(v) for v in rng.normal(0, 1, 3))
        msg.twist.twist.angular.z = 0.5
        msg.twist.covariance = rng.normal(0, 1, 36)
    return msg, pose


@pytest.mark.parametrize('layout', ['odometry', 'pose_with_covariance', 'pose'])
def test_a_pose_reads_as_rclpy_wrote_it(layout):
    rng = np.random.default_rng(3)
    for k in range(60):
        frame = FRAMES[k % len(FRAMES)]
        msg, pose = _message(layout, rng, frame)
        read = read_pose(bytes(serialize_message(msg)), layout)
        assert read.stamp_ns == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        assert read.frame_id == frame
        assert read.position == (pose.position.x, pose.position.y, pose.position.z)
        o = pose.orientation
        assert tuple(read.orientation) == (o.x, o.y, o.z, o.w) and read.orientation.w == o.w
        if layout == 'odometry':
            t = msg.twist.twist.linear
            assert read.linear_velocity == (t.x, t.y, t.z) and read.twist_frame_id == msg.child_frame_id
        else:
            assert read.linear_velocity is None and read.twist_frame_id is None
        if layout == 'pose':
            assert read.position_variances is None
        else:  # the position block's diagonal of the pose covariance (row-major 6 x 6)
            assert read.position_variances == tuple(float(msg.pose.covariance[i]) for i in (0, 7, 14))


def test_a_vector_reads_as_rclpy_wrote_it_and_nan_passes_through_to_the_node():
    for frame in FRAMES:
        msg = Vector3Stamped()
        _stamp(msg, 12, 345)
        msg.header.frame_id = frame
        msg.vector.x, msg.vector.y, msg.vector.z = 0.25, -1.5, math.nan
        read = read_vector(bytes(serialize_message(msg)))
        assert (read.stamp_ns, read.frame_id, read.vector[:2]) == (12 * 10**9 + 345, frame, (0.25, -1.5))
        assert math.isnan(read.vector[2])  # the node's own check refuses it


def test_big_endian_cdr_reads_too():
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    Time, Header = store.types['builtin_interfaces/msg/Time'], store.types['std_msgs/msg/Header']
    geometry = {name: store.types[f'geometry_msgs/msg/{name}'] for name in
                ('Point', 'Quaternion', 'Pose', 'PoseStamped', 'Vector3', 'Vector3Stamped')}
    pose = geometry['PoseStamped'](Header(Time(7, 8), 'map'), geometry['Pose'](
        geometry['Point'](1.0, 2.0, 3.0), geometry['Quaternion'](0.0, 0.0, 0.6, 0.8)))
    for little in (True, False):
        data = bytes(store.serialize_cdr(pose, 'geometry_msgs/msg/PoseStamped', little_endian=little))
        assert data[1] == (1 if little else 0)
        read = read_pose(data, 'pose')
        assert (read.stamp_ns, read.frame_id, read.position, tuple(read.orientation)) == \
            (7 * 10**9 + 8, 'map', (1.0, 2.0, 3.0), (0.0, 0.0, 0.6, 0.8))
        vector = geometry['Vector3Stamped'](Header(Time(1, 2), 'odom'), geometry['Vector3'](4.0, 5.0, 6.0))
        read_v = read_vector(bytes(store.serialize_cdr(vector, 'geometry_msgs/msg/Vector3Stamped',
                                                       little_endian=little)))
        assert read_v == (10**9 + 2, 'odom', (4.0, 5.0, 6.0))


@pytest.mark.parametrize('layout', ['odometry', 'pose_with_covariance', 'pose'])
def test_bytes_that_are_not_the_message_raise_wire_error_and_nothing_else(layout):
    msg, _ = _message(layout, np.random.default_rng(5), 'map')
    data = bytes(serialize_message(msg))
    bad = [b'', b'\x00', b'\x01\x01\x00\x00' + data[4:], b'\x00\x07\x00\x00' + data[4:]]
    bad += [data[:cut] for cut in range(4, len(data) - 3, 7)]  # truncated anywhere
    huge_length = bytearray(data)
    huge_length[12:16] = (2**31).to_bytes(4, 'little')  # frame_id says 2 GB
    no_nul = bytearray(data)
    no_nul[16 + 3] = ord('x')  # 'map' + its NUL: the NUL overwritten
    not_utf8 = bytearray(data)
    not_utf8[16] = 0xff
    bad_nanoseconds = bytearray(data)
    bad_nanoseconds[8:12] = (10**9).to_bytes(4, 'little')
    bad += [bytes(huge_length), bytes(no_nul), bytes(not_utf8), bytes(bad_nanoseconds)]
    for data in bad:
        with pytest.raises(WireError):
            read_pose(data, layout)
    rng = np.random.default_rng(6)
    for _ in range(300):  # random bytes behind a valid header: WireError or a pose, never anything else
        noise = b'\x00\x01\x00\x00' + rng.integers(0, 256, int(rng.integers(0, 800)), dtype=np.uint8).tobytes()
        try:
            read_pose(noise, layout)
        except WireError:
            pass
        try:
            read_vector(noise)
        except WireError:
            pass


def test_what_the_node_writes_reads_back_with_rclpy():
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Twist, TwistStamped
    from rclpy.serialization import deserialize_message

    from lttconvoy_ros.nodes.wire import write_diagnostics, write_twist, write_twist_stamped, write_vector

    for frame in FRAMES:
        stamp_ns = 1_734_000_000_123_456_789
        vector = deserialize_message(write_vector(stamp_ns, frame, (0.5, -0.25, 1e-300)), Vector3Stamped)
        assert (vector.header.stamp.sec, vector.header.stamp.nanosec) == divmod(stamp_ns, 10**9)
        assert vector.header.frame_id == frame and (vector.vector.x, vector.vector.y, vector.vector.z) == \
            (0.5, -0.25, 1e-300)
        stamped = deserialize_message(write_twist_stamped(stamp_ns, frame, (0.1, 0.0, 0.0), (0.0, 0.0, -0.3)),
                                      TwistStamped)
        assert stamped.header.frame_id == frame and stamped.twist.linear.x == 0.1 and stamped.twist.angular.z == -0.3
        statuses = [(2, f'lttconvoy: {frame}', 'stopped: ö', frame, {'state': 'running', frame: '', 'ä': 'x' * 7}),
                    (0, '', '', '', {})]
        array = deserialize_message(write_diagnostics(stamp_ns, statuses), DiagnosticArray)
        assert array.header.stamp.sec == stamp_ns // 10**9 and len(array.status) == 2
        for status, (level, name, message, hardware_id, values) in zip(array.status, statuses, strict=True):
            assert (status.level, status.name, status.message, status.hardware_id) == \
                (bytes([level]), name, message, hardware_id)
            assert {kv.key: kv.value for kv in status.values} == values
    twist = deserialize_message(write_twist((0.2, 0.0, 0.1), (0.0, 0.0, 0.4)), Twist)
    assert (twist.linear.x, twist.linear.z, twist.angular.z) == (0.2, 0.1, 0.4)
    assert read_vector(write_vector(5, 'map', (1.0, 2.0, 3.0))) == (5, 'map', (1.0, 2.0, 3.0))


def _fleet_state(rng, frame, body, with_twist):
    from geometry_msgs.msg import Transform, Twist
    from sensor_msgs.msg import MultiDOFJointState

    msg = MultiDOFJointState()
    _stamp(msg, int(rng.integers(-2**31, 2**31)), int(rng.integers(0, 10**9)))
    msg.header.frame_id = frame
    msg.joint_names = [body]
    transform = Transform()
    transform.translation.x, transform.translation.y, transform.translation.z = (float(v) for v in rng.normal(0, 50, 3))
    transform.rotation.x, transform.rotation.y, transform.rotation.z, transform.rotation.w = \
        (float(v) for v in rng.normal(0, 1, 4))
    msg.transforms = [transform]
    if with_twist:
        twist = Twist()
        twist.linear.x, twist.linear.y, twist.linear.z = (float(v) for v in rng.normal(0, 1, 3))
        msg.twist = [twist]
    return msg


def test_a_fleet_state_reads_as_rclpy_wrote_it_and_what_the_node_writes_reads_back_with_rclpy():
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import MultiDOFJointState

    from lttconvoy_ros.nodes.wire import read_fleet_state, write_fleet_state

    rng = np.random.default_rng(11)
    for k in range(72):
        frame, body, with_twist = FRAMES[k % len(FRAMES)], FRAMES[(k // 6) % len(FRAMES)] + '/base_link', k % 2 == 0
        msg = _fleet_state(rng, frame, body, with_twist)
        read = read_fleet_state(bytes(serialize_message(msg)))
        t = msg.transforms[0]
        assert read.pose.stamp_ns == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        assert (read.pose.frame_id, read.body_frame) == (frame, body)
        assert read.pose.position == (t.translation.x, t.translation.y, t.translation.z)
        assert tuple(read.pose.orientation) == (t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w)
        assert read.u == ((msg.twist[0].linear.x, msg.twist[0].linear.y, msg.twist[0].linear.z) if with_twist
                          else None)
        written = write_fleet_state(read.pose.stamp_ns, frame, body, read.pose.position, tuple(read.pose.orientation),
                                    read.u)
        assert deserialize_message(written, MultiDOFJointState) == msg
        assert read_fleet_state(written) == read


def test_a_big_endian_fleet_state_reads_too():
    from rosbags.typesys import Stores, get_typestore

    from lttconvoy_ros.nodes.wire import read_fleet_state

    store = get_typestore(Stores.ROS2_JAZZY)
    t = store.types
    Time, Header = t['builtin_interfaces/msg/Time'], t['std_msgs/msg/Header']
    Vector3, Quaternion = t['geometry_msgs/msg/Vector3'], t['geometry_msgs/msg/Quaternion']
    transform = t['geometry_msgs/msg/Transform'](Vector3(1.0, 2.0, 3.0), Quaternion(0.0, 0.0, 0.6, 0.8))
    twist = t['geometry_msgs/msg/Twist'](Vector3(0.1, -0.2, 0.0), Vector3(0.0, 0.0, 0.0))
    msg = t['sensor_msgs/msg/MultiDOFJointState'](Header(Time(7, 8), 'map'), ['robot2/base_link'], [transform],
                                                   [twist], [])
    for little in (True, False):
        read = read_fleet_state(bytes(store.serialize_cdr(msg, 'sensor_msgs/msg/MultiDOFJointState',
                                                          little_endian=little)))
        assert (read.pose.stamp_ns, read.pose.frame_id, read.body_frame, read.pose.position, read.u) == \
            (7 * 10**9 + 8, 'map', 'robot2/base_link', (1.0, 2.0, 3.0), (0.1, -0.2, 0.0))


def test_a_fleet_state_of_other_shape_or_bytes_that_are_not_one_raise_wire_error_and_nothing_else():
    from lttconvoy_ros.nodes.wire import read_fleet_state

    rng = np.random.default_rng(12)
    msg = _fleet_state(rng, 'map', 'robot2/base_link', True)
    data = bytes(serialize_message(msg))
    two_robots = _fleet_state(rng, 'map', 'a', True)
    two_robots.joint_names = ['a', 'b']
    no_transform = _fleet_state(rng, 'map', 'a', True)
    no_transform.transforms = []
    two_twists = _fleet_state(rng, 'map', 'a', True)
    two_twists.twist = two_twists.twist * 2
    bad = [b'', b'\x00\x01\x00', b'\x01\x01\x00\x00' + data[4:]] + [data[:cut] for cut in range(4, len(data), 5)]
    bad += [bytes(serialize_message(m)) for m in (two_robots, no_transform, two_twists)]
    for wrong in bad:
        with pytest.raises(WireError):
            read_fleet_state(wrong)
    for _ in range(300):
        noise = b'\x00\x01\x00\x00' + rng.integers(0, 256, int(rng.integers(0, 300)), dtype=np.uint8).tobytes()
        try:
            read_fleet_state(noise)
        except WireError:
            pass
