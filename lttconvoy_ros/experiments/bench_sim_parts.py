"""Where one simulator run's time goes (``lttconvoy-bench``).

One run of each of the bench's paper cases and of two of its fixed-density
fleets, with a wall-clock timer around
each part of the simulator's step: the target estimators, who sees whom,
the rows, the QP solves, the rest of the QP step (the nominal velocity,
the closed-form relaxation, the checks of every answer, the batch's
bookkeeping), the robots' motion and the recording. The timers are put in
for this run only and taken out after it; they cost about a microsecond a
call, so the parts add up to a little more than an untimed run.
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import replace
from typing import Any, Callable, Iterator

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
    from ..core.scenarios import load_builtin
    from ..core.simulator import simulate
    from .bench import FLAT_N, FLAT_REFERENCE_N, fixed_density_fleet, fleet_label

    cases = [('paper 2D (demo_2d, N=3, single integrator), one run', load_builtin('demo_2d'), 20.0),
             ('paper 3D (paper_3d_line_a, N=6), one run', load_builtin('paper_3d_line_a'), 5.0)]
    if not quick:
        cases += [(fleet_label(count), fixed_density_fleet(count), 2.0) for count in (FLAT_REFERENCE_N, FLAT_N)]
    out = []
    for label, scenario, duration_s in cases:
        scenario = replace(scenario, duration_s=duration_s,
                           robots=tuple(replace(r, model='holonomic') for r in scenario.robots))
        with _timed_parts() as totals:
            started = time.perf_counter()
            result = simulate(scenario)
            wall_s = time.perf_counter() - started
        robot_steps = len(result.times) * len(scenario.robots)
        parts = {ESTIMATOR: totals['estimator'], SEEN: totals['seen'], ROWS: totals['rows'], SOLVES: totals['solve'],
                 QP_REST: totals['step'] - totals['rows'] - totals['solve'], MOTION: totals['move'],
                 RECORD: totals['record']}
        parts[REST] = wall_s - sum(parts.values())
        out.append({'case': label, 'robot_steps': robot_steps, 'total_us': 1e6 * wall_s / robot_steps,
                    'us_per_robot_step': {part: 1e6 * seconds / robot_steps for part, seconds in parts.items()}})
    return out


@contextmanager
def _timed_parts() -> Iterator[dict[str, float]]:
    """Timers (seconds, accumulated) around the simulator's parts while the block runs."""
    from ..core import simulator
    from ..core.estimator import TargetVelocityEstimator
    from ..core.qp import controller
    from ..core.qp.solvers import DenseSolver

    totals = dict.fromkeys(('estimator', 'seen', 'rows', 'solve', 'step', 'move', 'record'), 0.0)
    patches = [(TargetVelocityEstimator, 'update', 'estimator'), (simulator, '_seen', 'seen'),
               (controller, 'build_rows', 'rows'), (DenseSolver, 'solve', 'solve'),
               (controller.FleetController, 'step', 'step'), (simulator._Fleet, 'move', 'move'),
               (simulator, '_record', 'record')]
    originals = [(owner, attribute, getattr(owner, attribute)) for owner, attribute, _ in patches]
    try:
        for (owner, attribute, key), (_, _, original) in zip(patches, originals, strict=True):
            setattr(owner, attribute, _timer(original, key, totals))
        yield totals
    finally:
        for owner, attribute, original in originals:
            setattr(owner, attribute, original)


def _timer(function: Callable[..., Any], key: str, totals: dict[str, float]) -> Callable[..., Any]:
    def timed(*args: Any, **kwargs: Any) -> Any:
        started = time.perf_counter()
        try:
            return function(*args, **kwargs)
        finally:
            totals[key] += time.perf_counter() - started
    return timed
