# A real fleet: one Hunter 1.0 and two Scout Mini on one WiFi LAN, every pose
# in one shared `map` frame (a common localization).
#
# Each robot's nodes run in the robot's namespace (/hunter1, /scout2, /scout3;
# or nested, e.g. /lab/hunter1). On hunter1's Jetson:
#   ros2 launch lttconvoy_ros robot.launch.py robot:=hunter1 params_file:=real_fleet_example.yaml
# or
#   ros2 run lttconvoy_ros convoy_node --ros-args -r __ns:=/hunter1 --params-file real_fleet_example.yaml
#
# The AgileX drivers use the absolute topics /cmd_vel and /odom, and their
# odometry is in their own `odom` frame. Run the driver in the robot's
# namespace with its command remapped there (-r /cmd_vel:=/hunter1/cmd_vel),
# and give the convoy the localization's map-frame pose instead of the
# driver's odometry: pose_type pose_with_covariance reads
# /hunter1/pose (geometry_msgs/PoseWithCovarianceStamped; remap your
# localization's output, e.g. amcl_pose, onto it). One publisher per topic:
# the node stops the robot when it sees two.
#
# Nothing moves until enabled: ros2 topic pub --once /convoy/enable
# std_msgs/msg/Bool "{data: true}" (every robot), or /hunter1/convoy/enable
# (one robot). The same with false stops them (latched: a node started later
# hears it too).
/**:
  ros__parameters:
    fleet: [hunter1, scout2, scout3]
    # Every robot must know which ones are car-like: a Scout keeps its pair
    # with the Hunter in full (the Hunter cannot always move sideways).
    fleet_models: [car_like, unicycle, unicycle]
    world_frame: map
    pose_type: pose_with_covariance
    # formulation 'standoff' reaches the paper's three objectives
    # (docs/formulation.md); 'faithful' is the paper's QP as written.
    formulation: standoff
    qp_solver: daqp
    collision_radius: 1.5
    sensing_radius: 4.4   # >= r + 2 lookahead + eta2: r holds between the bodies
    input_limit: 0.2
    odom_timeout_s: 0.5
    target_timeout_s: 0.5
    # Over WiFi (docs/scale.md; every robot the same): each robot's pose and
    # u* in one small fleet state at 10 Hz, heard at that rate only by the
    # robots near it, by the others in a 2 Hz summary; convoy/state once a
    # second (a change at once). With a discovery server on the base station:
    # robot.launch.py discovery_server:=<base IP>:11811.
    neighbour_transport: fleet_state
    fleet_state_rate_hz: 10.0
    fleet_summary_rate_hz: 2.0
    state_rate_hz: 1.0
    # The lab's walls (x1, y1, x2, y2, ... in the map frame, a convex polygon):
    # every base_link keeps arena_margin inside them.
    arena: [0.0, 0.0, 5.0, 0.0, 5.0, 5.0, 0.0, 5.0]
    arena_margin: 0.3
/hunter1/convoy_node:
  ros__parameters: {robot_model: car_like, min_turning_radius: 1.37, max_speed: 1.5, allow_reversing: true}
/scout2/convoy_node:
  ros__parameters: {robot_model: unicycle, max_speed: 2.7, max_yaw_rate: 2.0}
/scout3/convoy_node:
  ros__parameters: {robot_model: unicycle, max_speed: 2.7, max_yaw_rate: 2.0}
