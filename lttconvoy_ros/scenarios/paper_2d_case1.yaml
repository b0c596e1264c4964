name: paper_2d_case1
description: "Sec. 4.1 experiment, case 1: Hunter 1.0 (car-like) + 2 Scout Mini (unicycle) inside the walls of a 5 m x 5 m arena, target at 0.06 m/s (initial positions ours: the paper gives none; the Hunter parked facing the direction of travel)"
duration_s: 40
params: {dimension: 2, collision_radius: 1.5, sensing_radius: 4.4, eta1: 2.0, eta2: 2.5, input_limit: 0.2, control_rate_hz: 20.0}
robot_model: unicycle
robots:
  - {name: robot1, position: [3.0, 0.6], heading: 0.0, model: car_like}
  - {name: robot2, position: [0.6, 0.8], heading: 0.0}
  - {name: robot3, position: [2.0, 4.4], heading: -1.57}
target: {motion: line, start: [0.8, 2.5], velocity: [0.06, 0.0]}
arena: {vertices: [[0.0, 0.0], [5.0, 0.0], [5.0, 5.0], [0.0, 5.0]], margin: 0.3}
