# The paper's 3D simulations (Sec. 4.2): six holonomic robots, zeta = 6 m/s.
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
convoy_robot1: {ros__parameters: {robot_name: robot1}}
convoy_robot2: {ros__parameters: {robot_name: robot2}}
convoy_robot3: {ros__parameters: {robot_name: robot3}}
convoy_robot4: {ros__parameters: {robot_name: robot4}}
convoy_robot5: {ros__parameters: {robot_name: robot5}}
convoy_robot6: {ros__parameters: {robot_name: robot6}}
