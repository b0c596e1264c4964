# lttconvoy-batch --suite depot: fleets leaving the place where they were parked
# (lttconvoy_ros/experiments/depot.py): bodies r + gap_m apart on a row or a
# square lattice, headings random or all alike, the target away from the
# depot, standing or on a line. Every case is the product of these lists.
robots: [4, 6]
cars: [0, 1, 2]                # of them car-like (Hunter 1.0), the first ones
layouts: [row, lattice]
headings: [random, alike]
targets: [standing, line]
gap_m: [0.02, 0.3]            # drawn uniformly per seed, between neighbouring bodies beyond r
target_distance_m: [6.0, 10.0]  # from the depot's centre, drawn per seed, in a random direction
target_speed_mps: 0.06        # the line target's speed (the paper's 2D experiment), random direction
settle_s: 120.0
