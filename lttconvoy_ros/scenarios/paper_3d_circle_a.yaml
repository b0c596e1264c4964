name: paper_3d_circle_a
description: "Sec. 4.2: six robots in 3D, target on the paper's circle around [6, 10, 0], omega = 0.1 1/s (start set a, ours)"
duration_s: 40
params: {dimension: 3, collision_radius: 1.5, sensing_radius: 4.0, eta1: 2.0, eta2: 2.5, input_limit: 6.0, control_rate_hz: 50.0}
robots:
  - {name: robot1, position: [-5.0, 6.0, -2.0]}
  - {name: robot2, position: [-4.0, 14.0, 1.0]}
  - {name: robot3, position: [-6.0, 10.0, 3.0]}
  - {name: robot4, position: [-2.0, 5.0, 2.0]}
  - {name: robot5, position: [-3.0, 15.0, -2.0]}
  - {name: robot6, position: [-7.0, 12.0, -1.0]}
target: {motion: circle, center: [6.0, 10.0, 0.0], radius: 2.0, angular_rate: 0.1, start_angle: 3.141592653589793}
