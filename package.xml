<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>lttconvoy_ros</name>
  <version>0.1.0</version>
  <description>
    Ordering-flexible multi-robot target convoying (long-term task execution with
    control barrier functions): one decentralized QP controller node per robot,
    a fake AMR, a virtual target, an MCAP recorder and bag-replay analysis.
  </description>
  <maintainer email="maintainers@lttconvoy.invalid">lttconvoy_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- Every key resolves with rosdep: ROS packages and rosdistro's python
       keys, plus the three pip keys of rosdep/lttconvoy.yaml (register that
       file first: README, "Install on a robot"). -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-osqp-pip</exec_depend>
  <exec_depend>python3-daqp-pip</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>rosgraph_msgs</test_depend>
  <test_depend>quadprog-pip</test_depend>
  <!-- Optional at run time: Dask distributed, for batch studies on a cluster. -->
  <test_depend>python3-distributed-pip</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
