# lttconvoy-batch --suite paper_fleet: the paper's own kind of fleet, Hunters
# (car-like, the first robots) and Scouts (unicycles), on the node's default
# parameters (lttconvoy_ros/experiments/paper_fleet.py says how each run is
# drawn). Every case is a fleet, a target and one of its variants.
fleets: [[3, 1], [4, 1], [5, 1], [6, 1], [4, 2], [5, 2], [6, 2], [3, 3], [4, 4]]   # [N, Hunters]
targets:
  line: [plain, breakdown, post, walls]
  standing: [plain]
  circle: [plain, walls]
speed_mps: [0.04, 0.06]        # the target's, drawn per seed (the paper's experiment: 0.06)
circle_room_m: [0.5, 2.0]      # a circle's radius beyond R_min + rho, drawn per seed
start_distance_m: [3.0, 8.0]   # from the target's start to the start box's centre
start_box_m: 5.0               # the starts' square, m a side
spacing_extra_m: [0.002, 0.3]  # controlled points r + 2 l plus this apart, drawn per seed
breakdown_s: [20.0, 60.0]      # when the one robot breaks down
post_s: [30.0, 60.0]           # when the target reaches the post on its path (up to twice later, see the module)
post_radius_m: [0.2, 0.6]
wall_room_m: 0.5               # beyond what the ring needs (rho + l) from the target's path to each wall
wall_margin_m: 0.3             # arena_margin: base_link this far inside the walls
settle_s: 120.0                # after the approach and the last event
