"""Recordings this package did not write, for the tests that replay a
target's path: a tag's pose stream written with rosbags' own writer."""

import numpy as np


def write_pose_bag(path, storage: str, samples, frame: str = 'map', msgtype: str = 'PoseWithCovarianceStamped',
                   topic: str = '/tag/pose'):
    """A recording this package did not write: rosbags' own writer, a
    tag's pose stream. ``samples``: [(stamp s, x, y)]."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    t = store.types
    name = f'geometry_msgs/msg/{msgtype}'
    with Writer(path, version=9, storage_plugin=StoragePlugin[storage]) as writer:
        connection = writer.add_connection(topic, name, typestore=store)
        for stamp_s, x, y in samples:
            header = t['std_msgs/msg/Header'](stamp=t['builtin_interfaces/msg/Time'](
                sec=int(stamp_s), nanosec=int(round((stamp_s % 1) * 1e9))), frame_id=frame)
            pose = t['geometry_msgs/msg/Pose'](position=t['geometry_msgs/msg/Point'](x=x, y=y, z=0.0),
                                               orientation=t['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0,
                                                                                             w=1.0))
            if msgtype == 'PoseWithCovarianceStamped':
                message = t[name](header=header, pose=t['geometry_msgs/msg/PoseWithCovariance'](
                    pose=pose, covariance=np.zeros(36)))
            else:
                message = t[name](header=header, pose=pose)
            writer.write(connection, int(stamp_s * 1e9) + 5_000_000, store.serialize_cdr(message, name))


# A tag walking east at 0.04 m/s, then north, sampled at 10 Hz, with 5 mm of noise.
_RNG = np.random.default_rng(11)
TAG = [(1_700_000_000.0 + 0.1 * k, 10.0 + (0.004 * k if k < 500 else 2.0) + _RNG.normal(0, 0.005),
        -5.0 + (0.0 if k < 500 else 0.004 * (k - 500)) + _RNG.normal(0, 0.005)) for k in range(1000)]
