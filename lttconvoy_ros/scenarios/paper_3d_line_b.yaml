name: paper_3d_line_b
description: "Sec. 4.2: six robots in 3D, zeta = 6 m/s, target on a line at 1 m/s (start set b, ours)"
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
