from glob import glob

from setuptools import find_packages, setup

package_name = 'lttconvoy_ros'

setup(
    name=package_name,
    version='0.1.0',
    # benchmarks/ (timing, run from the checkout: scripts/bench) is not installed.
    packages=find_packages(exclude=['test', 'benchmarks', 'benchmarks.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config',
         glob('config/*.yaml') + glob('config/*.xml') + glob('config/*.rviz') + glob('config/*.json')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
        ('share/' + package_name + '/rosdep', glob('rosdep/*.yaml')),
    ],
    package_data={'lttconvoy_ros': ['scenarios/*.yaml', 'experiments/suites/*.yaml']},
    python_requires='>=3.10',
    # rclpy and the message packages come from ROS (apt) or, here, from the
    # pinned PyPI Jazzy wheels that scripts/setup installs.
    install_requires=[
        'numpy>=1.24',
        'scipy>=1.10',
        'osqp>=1.1,<1.2',
        'daqp>=0.11,<0.12',  # the default QP solver (README, Performance)
        'pyyaml>=6',
        'rosbags>=0.11,<0.12',
        'mcap>=1.1',
        'matplotlib>=3.7',
        'tqdm>=4.60',
    ],
    extras_require={
        'test': ['pytest>=8', 'quadprog>=0.1.13', 'rosdep>=0.25', 'ruff>=0.6', 'mypy>=1.10', 'colcon-core>=0.15',
                 'colcon-ros>=0.4', 'colcon-python-setup-py>=0.2', 'distributed>=2024.1'],
        # lttconvoy-batch --scheduler: batch studies on a Dask cluster (this machine and every worker).
        'cluster': ['distributed>=2024.1'],
        # Baselines of the timing benchmarks (scripts/bench) only; never needed at run time.
        'bench': ['cvxpy>=1.5', 'quadprog>=0.1.13'],
    },
    zip_safe=True,
    maintainer='lttconvoy_ros maintainers',
    maintainer_email='maintainers@lttconvoy.invalid',
    description='Ordering-flexible multi-robot target convoying for ROS 2 Jazzy',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'lttconvoy-sim = lttconvoy_ros.cli.sim:main',
            'lttconvoy-fleet = lttconvoy_ros.cli.fleet:main',
            'lttconvoy-analyze = lttconvoy_ros.cli.analyze:main',
            'lttconvoy-batch = lttconvoy_ros.cli.batch:main',
            'lttconvoy-faults = lttconvoy_ros.cli.faults:main',
            'lttconvoy-recover = lttconvoy_ros.cli.recover:main',
            'lttconvoy-preflight = lttconvoy_ros.nodes.preflight:main',
            'convoy_node = lttconvoy_ros.nodes.convoy_node:main',
            'fake_robot = lttconvoy_ros.nodes.fake_robot:main',
            'virtual_target = lttconvoy_ros.nodes.virtual_target:main',
            'recorder = lttconvoy_ros.nodes.recorder:main',
            'link_relay = lttconvoy_ros.nodes.link_relay:main',
            'discovery_server = lttconvoy_ros.cli.discovery_server:main',
        ],
    },
)
