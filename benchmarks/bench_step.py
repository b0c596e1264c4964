"""The control step against an honest floor, timed interleaved (``scripts/bench``).

The floor is what a careful minimal implementation of the same QP costs:
the rows written with numpy into preallocated arrays and one direct
``daqp.solve``, nothing else. Against it, on the same instances:

* the package's QP step (``ConvoyController.step``: rows, the closed-form
  relaxation or DAQP, the answer's feasibility check);
* the package's node step: the target estimator's update, the QP step and
  the NID, as a convoy node runs them every tick;
* the node step with ``qp_solver=osqp`` (warm-started, certified);
* OSQP set up afresh each step, cvxpy (OSQP back-end, the problem built
  each step, as typical cvxpy code does) and quadprog called directly.

Every solver is timed over every instance in each of several passes, the
solvers taking turns pass by pass, so that a busy machine slows them alike
(the ratios are what to read); cvxpy in every pass. Each figure comes with
the CPU time of its passes and the load average. Every answer is compared
with an exact reference (quadprog on the floor's rows) and checked against
the barrier rows and the box. The instances use the paper's formulation
(the QP as the paper writes it).
"""

from __future__ import annotations

import math
import os
import sys
import time
from dataclasses import replace
from typing import Any, Callable

import numpy as np

from lttconvoy_ros.core.estimator import TargetVelocityEstimator
from lttconvoy_ros.core.nid import vehicle_command
from lttconvoy_ros.core.params import PAPER_2D, PAPER_3D, ConvoyParams
from lttconvoy_ros.core.qp import OSQP_SETTINGS, ConvoyController
from lttconvoy_ros.core.vehicles import model_limits

Instance = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]  # x, neighbours, target, v_hat
Solver = Callable[[Instance], np.ndarray]
FLOOR = 'floor: numpy rows + one daqp.solve'
NODE_STEP = 'package node step (estimator + QP + NID)'


def random_instances(params: ConvoyParams, neighbours: int, count: int, seed: int) -> list[Instance]:
    rng = np.random.default_rng(seed)
    n = params.dimension
    out = []
    for _ in range(count):
        x = rng.uniform(-4, 4, n)
        others: list[np.ndarray] = []
        while len(others) < neighbours:
            p = x + rng.uniform(-5, 5, n)
            if np.linalg.norm(p - x) >= params.collision_radius:
                others.append(p)
        out.append((x, np.array(others), rng.uniform(-4, 4, n), rng.uniform(-0.9, 0.9, n) * params.input_limit))
    return out


def recorded_instances(scenario_name: str, steps: int,
                       robots: int | None = None) -> tuple[ConvoyParams, list[Instance]]:
    """Consecutive QP inputs of robot 1 in a simulated scenario (a realistic warm start)."""
    from lttconvoy_ros.core.scenarios import load_builtin, scenario_from_dict
    from lttconvoy_ros.core.simulator import simulate

    if robots is None:
        scenario = load_builtin(scenario_name)
    else:  # a dense 3D fleet: every robot within R of robot 1 at the start
        scenario = scenario_from_dict({'params': {'dimension': 3, 'input_limit': 6.0, 'control_rate_hz': 50.0},
                                       'duration_s': 4.0, 'random_start': {'count': robots, 'seed': 3,
                                                                           'half_width': 4.0, 'min_separation': 1.6},
                                       'target': {'motion': 'line', 'start': [0, 0, 0], 'velocity': [1, 0, 0]}})
    scenario = replace(scenario, robots=tuple(replace(r, model='holonomic') for r in scenario.robots),
                       params=scenario.params.replace(formulation='faithful'))
    scenario = replace(scenario, duration_s=min(scenario.duration_s, steps * scenario.params.control_period_s))
    result = simulate(scenario)
    out = []
    for k in range(min(steps, len(result.times))):
        others = np.delete(result.points[k], 0, axis=0)
        out.append((result.points[k, 0], others, result.target[k], result.velocity_estimates[k, 0]))
    return scenario.params, out


class FloorRows:
    """The QP's rows G z <= h (target row with slack, then the collision rows
    of the neighbours within R) and bounds, written with numpy into arrays
    allocated once: the least a step must compute. Bounds first, as DAQP
    takes them: z = [u, delta], |u|_inf <= zeta, delta >= 0."""

    def __init__(self, params: ConvoyParams, capacity: int) -> None:
        n = self.n = params.dimension
        self.params = params
        self.gamma = 2 * params.input_limit / params.eta2
        self.matrix = np.zeros((1 + capacity, n + 1))
        self.matrix[0, n] = -1.0
        self.upper = np.empty(n + 2 + capacity)
        self.lower = np.full(n + 2 + capacity, -1e30)
        self.upper[:n], self.upper[n] = params.input_limit, 1e30
        self.lower[:n], self.lower[n] = -params.input_limit, 0.0
        self.linear = np.zeros(n + 1)

    def build(self, instance: Instance) -> int:
        """Fill the arrays for one instance; the number of collision rows."""
        x, others, target, v_hat = instance
        n, params = self.n, self.params
        offset = x - target
        d_target = math.sqrt(offset @ offset)
        a = offset / d_target if d_target > 1e-9 else np.eye(n)[0]
        away = x - others
        distances = np.sqrt(np.einsum('ij,ij->i', away, away))
        near = distances <= params.sensing_radius
        count = int(near.sum())
        e = away[near] / distances[near, None]
        self.matrix[0, :n] = a
        self.matrix[1:1 + count, :n] = -e
        self.upper[n + 1] = a @ v_hat - params.eta1 * d_target
        self.upper[n + 2:n + 2 + count] = self.gamma * (distances[near] - params.collision_radius) - e @ v_hat
        self.linear[:n] = -2.0 * v_hat
        return count


def floor_solver(params: ConvoyParams, neighbours: int) -> Solver:
    import daqp

    n = params.dimension
    rows = FloorRows(params, neighbours)
    hessian = np.diag(np.r_[np.full(n, 2.0), 2.0 * params.slack_weight])
    sense = np.zeros(n + 2 + neighbours, dtype=np.intc)

    def run(instance: Instance) -> np.ndarray:
        count = rows.build(instance)
        size = n + 2 + count
        z, _, _, _ = daqp.solve(hessian, rows.linear, rows.matrix[:1 + count], rows.upper[:size],
                                rows.lower[:size], sense[:size])
        return z[:n]
    return run


def reference(params: ConvoyParams, instance: Instance) -> np.ndarray:
    """The exact optimum (quadprog, Goldfarb-Idnani) on the floor's rows."""
    import quadprog

    n = params.dimension
    rows = FloorRows(params, len(instance[1]))
    count = rows.build(instance)
    matrix, upper = rows.matrix[:1 + count], rows.upper[n + 1:n + 2 + count]
    hessian = np.diag(np.r_[np.full(n, 2.0), 2.0 * params.slack_weight])
    box = np.hstack([np.eye(n), np.zeros((n, 1))])
    constraints = np.vstack([-matrix, -box, box, np.r_[np.zeros(n), 1.0][None]])
    bounds = np.concatenate([-upper, np.full(2 * n, -params.input_limit), [0.0]])
    return quadprog.solve_qp(hessian, -rows.linear, constraints.T, bounds)[0][:n]


def violation(params: ConvoyParams, instance: Instance, u: np.ndarray) -> float:
    """Worst violation of the collision rows and the box by u (scaled as the
    controller's own check; the target row has a slack and always holds)."""
    if not np.all(np.isfinite(u)):
        return math.inf
    n = params.dimension
    rows = FloorRows(params, len(instance[1]))
    count = rows.build(instance)
    upper = rows.upper[n + 2:n + 2 + count]
    residual = rows.matrix[1:1 + count, :n] @ u - upper
    box = (float(np.max(np.abs(u))) - params.input_limit) / max(1.0, params.input_limit)
    return max(0.0, float(np.max(residual / np.maximum(1.0, np.abs(upper)), initial=0.0)), box)


def quadprog_direct(params: ConvoyParams, neighbours: int) -> Solver:
    return lambda instance: reference(params, instance)


def package_qp(params: ConvoyParams, neighbours: int) -> Solver:
    controller = ConvoyController(params, neighbour_capacity=max(1, neighbours))
    return lambda instance: controller.step(*instance).u


def package_node_step(params: ConvoyParams, neighbours: int, solver: str = 'daqp') -> Solver:
    """What a node's tick computes, in the node's calls: the target
    estimator's update (one target message per tick), its velocity and the
    target predicted to the tick, the QP step and the NID with the vehicle
    limits (a unicycle in 2D, holonomic in 3D)."""
    params = params.replace(qp_solver=solver)
    controller = ConvoyController(params, neighbour_capacity=max(1, neighbours))
    estimator = TargetVelocityEstimator(params)
    model = 'unicycle' if params.dimension == 2 else 'holonomic'
    limits = model_limits(model, params.input_limit, params.dimension)
    period_ns = int(params.control_period_s * 1e9)
    clock = {'ns': 0}

    def run(instance: Instance) -> np.ndarray:
        x, others, target, v_hat = instance
        clock['ns'] += period_ns
        estimator.update(clock['ns'], target)
        estimator.velocity()
        estimator.predicted_target(clock['ns'] + period_ns // 10)
        # The instance's target and v_hat, so that the QP is the floor's.
        result = controller.step(x, others, target, v_hat)
        vehicle_command(model, result.u, 0.3, params.lookahead, params.input_limit, limits)
        return result.u
    return run


def osqp_fresh(params: ConvoyParams, neighbours: int) -> Solver:
    import osqp
    import scipy.sparse as sparse

    n = params.dimension
    settings = {k: v for k, v in OSQP_SETTINGS.items() if k != 'algebra'}
    rows = FloorRows(params, neighbours)
    hessian = sparse.diags(np.r_[np.full(n, 2.0), 2.0 * params.slack_weight], format='csc')

    def run(instance: Instance) -> np.ndarray:
        count = rows.build(instance)
        constraints = sparse.csc_matrix(np.vstack([np.eye(n + 1), rows.matrix[:1 + count]]))
        solver = osqp.OSQP(algebra='builtin')
        solver.setup(P=hessian, q=rows.linear, A=constraints, l=rows.lower[:n + 2 + count],
                     u=rows.upper[:n + 2 + count], **settings)
        return np.asarray(solver.solve(raise_error=False).x[:n])
    return run


def cvxpy_baseline(params: ConvoyParams, neighbours: int) -> Solver:
    import cvxpy as cp

    n = params.dimension
    rows = FloorRows(params, neighbours)

    def run(instance: Instance) -> np.ndarray:
        count = rows.build(instance)
        z = cp.Variable(n + 1)
        objective = cp.Minimize(cp.sum_squares(z[:n]) + params.slack_weight * cp.square(z[n])
                                + rows.linear[:n] @ z[:n])
        constraints = [rows.matrix[:1 + count] @ z <= rows.upper[n + 1:n + 2 + count],
                       cp.abs(z[:n]) <= params.input_limit, z[n] >= 0]
        cp.Problem(objective, constraints).solve(solver=cp.OSQP, eps_abs=1e-9, eps_rel=1e-9,
                                                 adaptive_rho_interval=25, max_iter=20000)
        return np.asarray(z.value[:n])
    return run


SOLVERS: dict[str, tuple[Callable[..., Solver], str]] = {
    FLOOR: (floor_solver, 'daqp'),
    NODE_STEP: (package_node_step, ''),
    'package QP step (ConvoyController.step)': (package_qp, ''),
    'package node step, qp_solver=osqp': (lambda p, k: package_node_step(p, k, 'osqp'), ''),
    'OSQP set up afresh each step': (osqp_fresh, 'osqp'),
    'cvxpy + OSQP': (cvxpy_baseline, 'cvxpy'),
    'quadprog called directly': (quadprog_direct, 'quadprog'),
}


def time_interleaved(solvers: dict[str, Solver], instances: list[Instance], passes: int) -> dict[str, dict[str, Any]]:
    """Every solver over every instance, ``passes`` times, taking turns pass
    by pass; per solver the wall times (s) of every solve, the answers of the
    last pass and the CPU time (s) of its passes."""
    out: dict[str, dict[str, Any]] = {name: {'times': [], 'cpu_s': 0.0, 'answers': []} for name in solvers}
    for _ in range(passes):
        for name, run in solvers.items():
            record = out[name]
            answers, times = [], record['times']
            cpu = time.process_time()
            for instance in instances:
                start = time.perf_counter()
                answers.append(run(instance))
                times.append(time.perf_counter() - start)
            record['cpu_s'] += time.process_time() - cpu
            record['answers'] = answers
    return out


def control_step_groups(quick: bool) -> list[dict[str, Any]]:
    """Every solver on every instance set, interleaved, with the error
    against the exact reference and the ratio to the floor."""
    count, passes, steps = (100, 2, 100) if quick else (400, 5, 400)
    faithful_2d, faithful_3d = PAPER_2D.replace(formulation='faithful'), PAPER_3D.replace(formulation='faithful')
    sets = [('random 2D, 2 neighbours', faithful_2d, random_instances(faithful_2d, 2, count, 1), 2),
            ('random 3D, 5 neighbours', faithful_3d, random_instances(faithful_3d, 5, count, 2), 5),
            ('random 3D, 30 neighbours', faithful_3d, random_instances(faithful_3d, 30, count, 3), 30)]
    for label, name, robots, neighbours in (('recorded paper_2d_case2 (2 neighbours)', 'paper_2d_case2', None, 2),
                                            ('recorded paper_3d_line_a (5 neighbours)', 'paper_3d_line_a', None, 5),
                                            ('recorded 3D dense fleet (30 neighbours)', '', 31, 30)):
        params, instances = recorded_instances(name, steps if robots is None else steps // 2, robots)
        sets.append((label, params, instances, neighbours))
    groups = []
    for label, params, instances, neighbours in sets:
        references = [reference(params, instance) for instance in instances]
        solvers, missing = {}, {}
        for name, (make, module) in SOLVERS.items():
            try:
                if module:
                    __import__(module)
            except ImportError:
                missing[name] = f'pip install {module}'
                continue
            solvers[name] = make(params, neighbours)
        load_before = os.getloadavg()[0]
        timed = time_interleaved(solvers, instances, passes)
        results: dict[str, Any] = {name: {'missing': why} for name, why in missing.items()}
        for name, record in timed.items():
            microseconds = np.array(record['times']) * 1e6
            errors = [float(np.max(np.abs(u - r))) if np.all(np.isfinite(u)) else math.inf
                      for u, r in zip(record['answers'], references, strict=True)]
            results[name] = {'median_us': float(np.median(microseconds)),
                             'p99_us': float(np.percentile(microseconds, 99)),
                             'cpu_us_per_solve': 1e6 * record['cpu_s'] / len(microseconds),
                             'max_error_mps': max(errors),
                             'max_violation': max(violation(params, i, u)
                                                  for i, u in zip(instances, record['answers'], strict=True)),
                             'solves': len(microseconds)}
            print(f'{label:42s} {name:44s} median {results[name]["median_us"]:8.1f} us  p99 '
                  f'{results[name]["p99_us"]:8.1f} us  max err {results[name]["max_error_mps"]:.1e}', file=sys.stderr)
        groups.append({'instances': label, 'count': len(instances), 'passes': passes, 'results': results,
                       'load_average': [load_before, os.getloadavg()[0]]})
    return groups


# The parts of the step breakdown the goals' table explains the node step by.
ESTIMATOR_PART = 'target estimator (update, velocity, prediction)'
NID_PART = 'NID and vehicle limits (vehicle_command)'
NODE_ROWS_PART = "package rows (one_robot_rows, the node's)"
FLOOR_ROWS_PART = 'floor rows (numpy)'
QP_STEP_PART = 'package QP step (ConvoyController.step)'


def step_breakdown(quick: bool) -> list[dict[str, Any]]:
    """Where the node step's time goes, layer by layer (interleaved like the
    solvers), on the recorded paper_3d_line_a instances (5 neighbours) and
    the recorded dense 3D fleet (30): the floor's rows alone, the floor, the
    package's rows alone (the node's builder and the simulator's), its step
    of a batch of one (rows, solve, checks), the one-robot wrapper, the
    estimator's part of a tick and the NID's, and the whole node step."""
    steps = 100 if quick else 400
    return [_breakdown(label, *recorded_instances(name, steps if robots is None else steps // 2, robots), quick)
            for label, name, robots in (('recorded paper_3d_line_a (5 neighbours)', 'paper_3d_line_a', None),
                                        ('recorded 3D dense fleet (30 neighbours)', '', 31))]


def _breakdown(label: str, params: ConvoyParams, instances: list[Instance], quick: bool) -> dict[str, Any]:
    from lttconvoy_ros.core.qp.one_robot import one_robot_rows
    from lttconvoy_ros.core.qp.rows import build_rows
    from lttconvoy_ros.core.vocabulary import NeighbourKind

    neighbours = len(instances[0][1])
    controller = ConvoyController(params, neighbour_capacity=neighbours)
    fleet = controller.fleet
    kinds = np.full((1, neighbours), NeighbourKind.MOVING, dtype=np.int8)
    estimator = TargetVelocityEstimator(params)
    limits = model_limits('holonomic', params.input_limit, params.dimension)
    period_ns = int(params.control_period_s * 1e9)
    clock = {'ns': 0}

    def estimate(instance: Instance) -> None:  # as package_node_step's
        clock['ns'] += period_ns
        estimator.update(clock['ns'], instance[2])
        estimator.velocity()
        estimator.predicted_target(clock['ns'] + period_ns // 10)

    def rows_only(instance: Instance) -> None:
        x, others, target, v_hat = instance
        one_robot_rows(params, x, others, kinds[0], target, v_hat, fleet.surroundings, None)

    def batched_rows(instance: Instance) -> None:
        x, others, target, v_hat = instance
        build_rows(params, x[None], others, kinds, target, v_hat[None], fleet.surroundings, None)

    def batched(instance: Instance) -> None:
        x, others, target, v_hat = instance
        fleet.step(x[None], others, kinds, target, v_hat[None], check_inputs=False)

    parts: dict[str, Solver] = {
        FLOOR_ROWS_PART: FloorRows(params, neighbours).build, FLOOR: floor_solver(params, neighbours),
        NODE_ROWS_PART: rows_only,
        "package rows (build_rows, the simulator's batched builder)": batched_rows,
        'package step of a batch of one (FleetController.step)': batched,
        QP_STEP_PART: lambda instance: controller.step(*instance).u,
        ESTIMATOR_PART: estimate,
        NID_PART: lambda instance: vehicle_command('holonomic', instance[3], 0.0, params.lookahead,
                                                   params.input_limit, limits),
        NODE_STEP: package_node_step(params, neighbours)}
    timed = time_interleaved(parts, instances, 2 if quick else 5)
    return {'instances': label,
            'median_us': {name: float(np.median(record['times'])) * 1e6 for name, record in timed.items()}}
