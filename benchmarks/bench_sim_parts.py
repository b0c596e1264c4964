"""Where one simulator run's time goes (``scripts/bench``).

One run of each of the bench's paper cases and of two of its fixed-density
fleets, with a wall-clock timer around
each part of the simulator's step: the target estimators, who sees whom,
the rows, the QP solves, the rest of the QP step (the nominal velocity,
the closed-form relaxation, the checks of every answer, the batch's
bookkeeping), the robots' motion and the recording. The timers are the
package's public hook (:mod:`lttconvoy_ros.core.profiling`): its marked
parts add their wall time while :func:`~lttconvoy_ros.core.profiling.collect`
runs, so the parts add up to a little more than an untimed run.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any

from lttconvoy_ros.core import profiling

# The parts, in the order of a step.
ESTIMATOR = 'target estimators'
SEEN = 'who sees whom (_seen)'
ROWS = 'rows (build_rows)'
SOLVES = 'QP solves (DAQP, one call per robot the relaxation leaves)'
QP_REST = 'rest of the QP step (nominal, relaxation, checks, bookkeeping)'
MOTION = 'motion (NID, vehicle limits, integration)'
RECORD = 'recording the step'
REST = 'rest of the step (target path, series, odometry velocities)'


def simulator_parts(quick: bool = False) -> list[dict[str, Any]]:
    """For each case (the paper's two one-run cases and, unless ``quick``,
    the fixed-density fleets the flatness goal compares): its robot-steps
    and the wall time (us per robot-step) of each part, and of the whole run."""
    from lttconvoy_ros.core.scenarios import load_builtin
    from lttconvoy_ros.core.simulator import simulate

    from .bench import FLAT_N, FLAT_REFERENCE_N, fixed_density_fleet, fleet_label

    cases = [('paper 2D (demo_2d, N=3, single integrator), one run', load_builtin('demo_2d'), 20.0),
             ('paper 3D (paper_3d_line_a, N=6), one run', load_builtin('paper_3d_line_a'), 5.0)]
    if not quick:
        cases += [(fleet_label(count), fixed_density_fleet(count), 2.0) for count in (FLAT_REFERENCE_N, FLAT_N)]
    out = []
    for label, scenario, duration_s in cases:
        scenario = replace(scenario, duration_s=duration_s,
                           robots=tuple(replace(r, model='holonomic') for r in scenario.robots))
        with profiling.collect() as totals:
            started = time.perf_counter()
            result = simulate(scenario)
            wall_s = time.perf_counter() - started
        robot_steps = len(result.times) * len(scenario.robots)
        parts = {ESTIMATOR: totals[profiling.ESTIMATOR], SEEN: totals[profiling.SEEN], ROWS: totals[profiling.ROWS],
                 SOLVES: totals[profiling.SOLVE],
                 QP_REST: totals[profiling.STEP] - totals[profiling.ROWS] - totals[profiling.SOLVE],
                 MOTION: totals[profiling.MOVE], RECORD: totals[profiling.RECORD]}
        parts[REST] = wall_s - sum(parts.values())
        out.append({'case': label, 'robot_steps': robot_steps, 'total_us': 1e6 * wall_s / robot_steps,
                    'us_per_robot_step': {part: 1e6 * seconds / robot_steps for part, seconds in parts.items()}})
    return out
