# lttconvoy-batch --suite benchmark (the default): the cases of the success-rate batch.
# Every family is the product of its lists; a 'breakdown' case whose fleet
# cannot lose a robot and keep a hull is left out. Read by
# lttconvoy_ros/experiments/batch.py (all_cases); docs/batch.md has the results.
variants: [plain, obstacles, breakdown]
# With --blocked also: a robot breaks down in the target's way, so the target
# itself drives within keep-out + r of it.
opt_in_variant: breakdown-in-the-way
families:
  - {dimension: 2, robots: [3, 4, 5, 6, 7, 8], models: [holonomic, unicycle], targets: [line, circle]}
  - {dimension: 3, robots: [4, 5, 6, 7, 8], models: [holonomic], targets: [line, circle]}
# The paper's mixed fleet: Scouts with one or two Hunters (the first robots),
# at its 0.06 m/s, with and without walls.
mixed:
  {dimension: 2, robots: [3, 4, 5, 6], model: unicycle, cars: [1, 2], arena: [false, true], target: line,
   variant: plain}
