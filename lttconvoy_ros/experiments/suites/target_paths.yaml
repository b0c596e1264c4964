# lttconvoy-batch --suite target_paths: real-like target paths (stop-and-go,
# 90-degree and U turns, speed ramps, zigzags, figure-eights) in 2D and 3D, on
# the node's defaults (lttconvoy_ros/experiments/target_paths.py says how each
# run is drawn). Each path starts with the target standing while the fleet
# approaches and ends with it standing; a run succeeds on every check of the
# batch and the formation settled in the last seconds of every standing phase.
paths: [stop_and_go, turn_90, u_turn, speed_ramp, zigzag, figure_eight]
# By dimension: the fleet (size range, model), the target's cruising speed
# (m/s, drawn per seed), the path's scale (m: a leg's length; a turn's or the
# figure-eight's radius is a third of it), the starts' distance from the
# target (m), and how long the target stands at a stop (s).
fleets:
  2: {robots: [3, 6], model: unicycle}
  3: {robots: [5, 8], model: holonomic}
speed_mps: {2: [0.03, 0.08], 3: [1.0, 3.0]}
leg_m: {2: [2.0, 4.0], 3: [15.0, 30.0]}
start_distance_m: {2: [3.0, 6.0], 3: [8.0, 15.0]}
stop_s: {2: 40.0, 3: 8.0}
# The approach's standing phase: 1.5 times the farthest start's distance over
# zeta, plus this (s); the last standing phase lasts this long too, long
# enough that the batch's 'converged within 80 % of the run' falls after the
# target has stopped (the default estimator lags a turn: docs/estimator.md).
settle_s: {2: 90.0, 3: 60.0}
# Judged: the centroid error over the last this many seconds of each standing phase.
settled_window_s: 5.0
