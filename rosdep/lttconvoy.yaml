# rosdep keys this package needs that rosdistro's rosdep/python.yaml does not
# have (checked against it: no osqp, daqp, mcap or dask distributed key; rosbags, quadprog,
# numpy, scipy, yaml, matplotlib, tqdm and pytest are there). Register once:
#   echo "yaml file://$(pwd)/rosdep/lttconvoy.yaml" | sudo tee /etc/ros/rosdep/sources.list.d/50-lttconvoy.list
#   rosdep update
# Versions the package is tested with (setup.py): osqp 1.1, daqp 0.11, mcap >= 1.1.
python3-osqp-pip:
  debian:
    pip:
      packages: [osqp]
  ubuntu:
    pip:
      packages: [osqp]
python3-daqp-pip:
  debian:
    pip:
      packages: [daqp]
  ubuntu:
    pip:
      packages: [daqp]
python3-mcap-pip:
  debian:
    pip:
      packages: [mcap]
  ubuntu:
    pip:
      packages: [mcap]
python3-distributed-pip:
  debian:
    pip:
      packages: [distributed]
  ubuntu:
    pip:
      packages: [distributed]
