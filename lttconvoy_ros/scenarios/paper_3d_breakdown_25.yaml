name: paper_3d_breakdown_25
description: "Sec. 4.2, Fig. Broken_3D_circle_trajectory (b): circle target, robots 2 and 5 break down at t = 0.5 s"
duration_s: 40
params: {dimension: 3, collision_radius: 1.5, sensing_radius: 4.0, eta1: 2.0, eta2: 2.5, input_limit: 6.0, control_rate_hz: 50.0}
robots:
  - {name: robot1, position: [-6.0, 7.0, 0.0]}
  - {name: robot2, position: [-5.0, 13.0, -2.0]}
  - {name: robot3, position: [-3.0, 9.0, 3.0]}
  - {name: robot4, position: [-4.0, 11.0, -3.0]}
  - {name: robot5, position: [-7.0, 10.0, 2.0]}
  - {name: robot6, position: [-2.0, 14.0, 1.0]}
target: {motion: circle, center: [6.0, 10.0, 0.0], radius: 2.0, angular_rate: 0.1, start_angle: 3.141592653589793}
breakdowns: [{robot: robot2, time_s: 0.5}, {robot: robot5, time_s: 0.5}]
