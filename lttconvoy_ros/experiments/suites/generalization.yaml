# lttconvoy-batch --suite generalization: starts, targets and fleets drawn per
# seed the way real fleets meet them (lttconvoy_ros/experiments/generalization.py
# says how each is drawn). A case is (dimension, start layout, variant); the
# order of the lists is part of each run's seed.
layouts:
  2: [cluster, line, lattice]
  3: [cluster, line, lattice, coplanar]
variants: [plain, post, breakdown]
# How long a run goes on after the last event (approach, breakdown, post), s,
# by dimension: the 2D fleets (zeta = 0.2 m/s) take minutes to settle their spacing.
settle_s: {2: 120.0, 3: 20.0}
# With breakdowns or a post, at most this much longer (s) for the formation
# to pass over a wreck left inside it.
pass_cap_s: 300.0
