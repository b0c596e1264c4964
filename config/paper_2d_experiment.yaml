# The paper's 2D experiment (Sec. 4.1): three AMRs, r = 1.5 m, R = 4 m,
# eta1 = 2, eta2 = 2.5, zeta = 0.2 m/s, NID look-ahead 0.2 m.
# Use (each robot in its namespace; the robot's name is its last part):
#   ros2 run lttconvoy_ros convoy_node --ros-args -r __ns:=/robot1 --params-file paper_2d_experiment.yaml
/**:
  ros__parameters:
    fleet: [robot1, robot2, robot3]
    # robot1 is the Hunter 1.0: every robot must know which ones are car-like.
    fleet_models: [car_like, unicycle, unicycle]
    world_frame: map
    dimension: 2
    collision_radius: 1.5
    sensing_radius: 4.4   # >= r + 2 lookahead + eta2: r holds between the bodies
    eta1: 2.0
    eta2: 2.5
    input_limit: 0.2
    slack_weight: 2.0
    chi1: 2.0
    chi2: 1.0
    lookahead: 0.2
    control_rate_hz: 20.0
/robot1/convoy_node:
  ros__parameters: {robot_model: car_like, min_turning_radius: 1.37}
/robot2/convoy_node:
  ros__parameters: {robot_model: unicycle}
/robot3/convoy_node:
  ros__parameters: {robot_model: unicycle}
