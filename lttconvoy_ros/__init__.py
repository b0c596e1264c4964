"""lttconvoy_ros: ordering-flexible multi-robot target convoying for ROS 2 Jazzy.

The algorithm lives in :mod:`lttconvoy_ros.core` (numpy/scipy/osqp only, no
rclpy); :mod:`lttconvoy_ros.recording` is the one place that knows topic names
and message layouts; the ROS nodes and the command-line tools sit on top.
"""

__version__ = '0.1.0'
