# The paper's 3D simulations (Sec. 4.2): six holonomic robots, zeta = 6 m/s.
# Use (each robot in its namespace; the robot's name is its last part):
#   ros2 run lttconvoy_ros convoy_node --ros-args -r __ns:=/robot4 --params-file paper_3d_simulation.yaml
/**:
  ros__parameters:
    fleet: [robot1, robot2, robot3, robot4, robot5, robot6]
    world_frame: map
    dimension: 3
    robot_model: holonomic
    collision_radius: 1.5
    sensing_radius: 4.0
    eta1: 2.0
    eta2: 2.5
    input_limit: 6.0
    max_speed: 20.0
    control_rate_hz: 50.0
