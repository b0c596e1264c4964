name: paper_3d_obstacles
description: "Sec. 4.2, Fig. Obs_3D_line_trajectory: line target, two static balls at [2, 8, 0] (r 1.2 m) and [2, 13, 0] (r 1 m)"
duration_s: 20
params: {dimension: 3, collision_radius: 1.5, sensing_radius: 4.0, eta1: 2.0, eta2: 2.5, input_limit: 6.0, control_rate_hz: 50.0}
robots:
  - {name: robot1, position: [-6.0, 7.0, 0.0]}
  - {name: robot2, position: [-5.0, 13.0, -2.0]}
  - {name: robot3, position: [-3.0, 9.0, 3.0]}
  - {name: robot4, position: [-4.0, 11.0, -3.0]}
  - {name: robot5, position: [-7.0, 10.0, 2.0]}
  - {name: robot6, position: [-2.0, 14.0, 1.0]}
target: {motion: line, start: [0.0, 10.0, 0.0], velocity: [1.0, 0.0, 0.0]}
obstacles:
  - {center: [2.0, 8.0, 0.0], radius: 1.2}
  - {center: [2.0, 13.0, 0.0], radius: 1.0}
