"""lttconvoy_ros: ordering-flexible multi-robot target convoying for ROS 2 Jazzy.

The algorithm lives in :mod:`lttconvoy_ros.core` (numpy/scipy/osqp only, no
rclpy); :mod:`lttconvoy_ros.recording` is the one place that knows topic names
and message layouts; the ROS nodes and the command-line tools sit on top.
"""

import os as _os

# Every matrix here is tiny (at most a few dozen rows): BLAS worker threads
# only cost. Measured: with OpenBLAS's default thread pool, three convoy nodes
# on two cores spent 40 % of a core each and a 4x4 expm took 21 ms instead of
# 13 us, starving DDS callbacks. Set before numpy is imported; a value the
# user already set wins.
for _name in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS'):
    _os.environ.setdefault(_name, '1')

__version__ = '0.1.0'
