# lttconvoy-batch --suite wide: N unicycles over a lossy, range-limited
# network and, on the same seeds, with every robot hearing every other at once
# (lttconvoy_ros/experiments/wide_fleets.py).
counts: [30, 100]
target_speed_mps: 0.06     # along x, the paper's 2D experiment
settle_s: 90.0
area_per_robot_m2: 8.0
# The range-limited network: the fleet state at 10 Hz within R, a 2 Hz summary
# to all, 10 % of the messages lost, 50 ms late.
network: {fast_rate_hz: 10.0, summary_rate_hz: 2.0, loss: 0.1, delay_s: 0.05}
