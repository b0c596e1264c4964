"""``lttconvoy-bench``: the simulator's throughput and the report's tables.

The control step is measured against its floor in :mod:`.bench_step`.
The simulator's throughput is in robot-steps per CPU-second for the
paper's 2D (N = 3) and 3D (N = 6) scenarios, one run alone and 50 seeded
runs side by side (:func:`simulate_many`, as ``lttconvoy-batch`` runs
them), and a 2D fleet of fixed density for growing N. Last, six convoy
nodes over DDS (:mod:`.node_timing`).
"""

from __future__ import annotations

import math
import os
import sys
import time
from dataclasses import replace
from typing import Any

from ..fleet.runner import WIFI_SET_UP
from .bench_step import FLOOR, NODE_STEP

# The goals the tables are judged against.
FLOOR_RATIO_GOAL = 2.0      # the node step's median within this many times the floor's
SIMULATOR_GOAL = 50_000     # robot-steps per CPU-second, one run
IMPORT_GOAL_S = 0.3         # importing a node, s


def simulator_throughput(quick: bool) -> list[dict[str, Any]]:
    from ..core.scenarios import load_builtin, scenario_from_dict
    from ..core.simulator import simulate_many
    from .batch import Case, build_scenario

    rows = []
    runs = 10 if quick else 50
    single = lambda scenario: [scenario]  # noqa: E731
    cases = [('paper 2D (demo_2d, N=3, single integrator), one run', single(load_builtin('demo_2d')), 20.0),
             ('paper 3D (paper_3d_line_a, N=6), one run', single(load_builtin('paper_3d_line_a')), 5.0)]
    for formulation in ('faithful', 'standoff'):
        for case, duration in ((Case(2, 3, 'holonomic', 'line', 'plain'), 20.0),
                               (Case(3, 6, 'holonomic', 'line', 'plain'), 5.0)):
            cases.append((f'{case.name}, {formulation}, {runs} seeded runs side by side',
                          [build_scenario(case, seed, formulation) for seed in range(runs)], duration))
    for count in ((10, 30) if quick else (10, 30, 100, 300)):
        side = math.ceil(math.sqrt(count))
        # Fixed density: a grid 2 m apart, the target in the middle.
        positions = [[2.0 * (k % side), 2.0 * (k // side)] for k in range(count)]
        centre = [2.0 * (side - 1) / 2 + 1.0, 2.0 * (side - 1) / 2 + 1.0]
        scenario = scenario_from_dict({'params': {'dimension': 2}, 'duration_s': 2.0,
                                       'robots': [{'name': f'r{k}', 'position': p} for k, p in enumerate(positions)],
                                       'target': {'motion': 'static', 'start': centre}})
        cases.append((f'2D fleet N={count}, fixed density (2 m grid), one run', [scenario], 2.0))
    for label, scenarios, duration in cases:
        scenarios = [replace(scenario, duration_s=duration,
                             robots=tuple(replace(r, model='holonomic') for r in scenario.robots))
                     for scenario in scenarios]
        load = os.getloadavg()[0]
        started, cpu = time.perf_counter(), time.process_time()
        results = simulate_many(scenarios)
        wall_s, cpu_s = time.perf_counter() - started, time.process_time() - cpu
        robot_steps = sum(len(result.times) * len(result.scenario.robots) for result in results)
        rows.append({'case': label, 'robots': len(scenarios[0].robots), 'runs': len(scenarios),
                     'robot_steps': robot_steps, 'wall_s': wall_s, 'cpu_s': cpu_s,
                     'robot_steps_per_cpu_s': robot_steps / cpu_s, 'us_per_robot_step': 1e6 * cpu_s / robot_steps,
                     'load_average': load})
        print(f"{label:70s} {rows[-1]['robot_steps_per_cpu_s']:10.0f} robot-steps per CPU-second", file=sys.stderr)
    return rows


DIGEST_DURATION_S = 30.0  # of each built-in scenario's trajectories


def trajectory_digests(duration_s: float = DIGEST_DURATION_S) -> dict[str, str]:
    """Every built-in scenario simulated for ``duration_s`` (at most its own
    length): the first 16 hex digits of a SHA-256 over its controlled points,
    target and velocity estimates. A change meant to leave the simulator's
    arithmetic alone must leave them alone; compare on one machine (another
    CPU's BLAS may round differently)."""
    import hashlib

    from ..core.scenarios import builtin_names, load_builtin
    from ..core.simulator import simulate

    digests = {}
    for name in builtin_names():
        scenario = load_builtin(name)
        result = simulate(replace(scenario, duration_s=min(scenario.duration_s, duration_s)))
        digest = hashlib.sha256()
        for array in (result.points, result.target, result.velocity_estimates):
            digest.update(array.tobytes())
        digests[name] = digest.hexdigest()[:16]
    return digests


# The node-load goals: this many simulated neighbours (< 5 % of a core), and a
# fleet of FLEET_NEIGHBOURS (< 10 %), both with the WiFi set-up's transport.
LOAD_NEIGHBOURS = 6
FLEET_NEIGHBOURS = 30
WIFI_LOAD = {('transport' if key == 'neighbour_transport' else key): value for key, value in WIFI_SET_UP.items()}
LOAD_CASES = [(LOAD_NEIGHBOURS, {'transport': 'odometry'}), (LOAD_NEIGHBOURS, WIFI_LOAD),
              (FLEET_NEIGHBOURS, {'transport': 'odometry'}), (FLEET_NEIGHBOURS, WIFI_LOAD)]
"""(neighbours, node_load keyword arguments) of the node-load rows."""


def _wifi(row: dict[str, Any]) -> bool:
    return row.get('transport') == 'fleet_state' and row.get('state_rate_hz') == WIFI_LOAD['state_rate_hz']


def goals(report: dict[str, Any]) -> list[str]:
    """The goals' table: each goal, what was measured, met or not."""
    node = [g['results'][NODE_STEP] for g in report['control_step'] if 'median_us' in g['results'].get(NODE_STEP, {})]
    floor = [g['results'][FLOOR] for g in report['control_step'] if 'median_us' in g['results'].get(FLOOR, {})]
    rows = []
    if node and floor:
        ratios = [a['median_us'] / b['median_us'] for a, b in zip(node, floor, strict=True)]
        rows.append((f'node step median <= {FLOOR_RATIO_GOAL:.0f}x the floor', f'{min(ratios):.2f}-{max(ratios):.2f}x',
                     max(ratios) <= FLOOR_RATIO_GOAL))
        worst_p99 = max(result['p99_us'] for result in node)
        rows.append(('node step p99 < 300 us (idle machine)', f'{worst_p99:.0f} us', worst_p99 < 300))
        error = max(result['max_error_mps'] for result in node)
        rows.append(('u within 1e-9 m/s of the exact reference', f'{error:.1e}', error <= 1e-9))
    single = [row for row in report['simulator'] if row['case'].endswith('one run') and 'paper' in row['case']]
    if single:
        slowest = min(row['robot_steps_per_cpu_s'] for row in single)
        rows.append((f'one simulator run >= {SIMULATOR_GOAL:,} robot-steps per CPU-second (paper scenarios)',
                     f'{slowest:,.0f}', slowest >= SIMULATOR_GOAL))
    imports = report.get('imports', {})
    if imports:
        slowest_import = max(imports.values())
        rows.append((f'node import < {IMPORT_GOAL_S} s', f'{slowest_import:.3f} s', slowest_import < IMPORT_GOAL_S))
    loads = {row['neighbours']: row for row in report.get('node_load', []) if 'cpu_fraction' in row and _wifi(row)}
    if LOAD_NEIGHBOURS in loads:
        six = loads[LOAD_NEIGHBOURS]
        rows.append((f'odometry arrival -> cmd_vel arrival p99 < 5 ms (probe node, {LOAD_NEIGHBOURS} neighbours)',
                     f"{six['latency_p99_ms']:.2f} ms", six['latency_p99_ms'] < 5.0))
    for count, goal in ((LOAD_NEIGHBOURS, 5.0), (FLEET_NEIGHBOURS, 10.0)):
        if count in loads:
            cpu = 100 * loads[count]['cpu_fraction']
            rows.append((f'convoy node < {goal:g} % of a core at 20 Hz, {count} neighbours (WiFi set-up)',
                         f'{cpu:.1f} %', cpu < goal))
    lines = ['| goal | measured | |', '|---|---|---|']
    lines += [f"| {goal} | {measured} | {'met' if met else 'not met'} |" for goal, measured, met in rows]
    return lines


def markdown(report: dict[str, Any]) -> str:
    machine = report['machine']
    lines = goals(report) + ['',f"Machine: {machine['cpu']} ({machine['cores']} cores), Python {machine['python']}, "
             f"numpy {machine['numpy']}, osqp {machine['osqp']}, daqp {machine['daqp']}.", '',
             f'Each figure: every solver over every instance in each pass, the solvers taking turns pass by pass; '
             f'CPU: process time per solve over the same passes; load: the 1-minute load average before and '
             f'after the group. Goal: the node step within {FLOOR_RATIO_GOAL:.0f}x the floor.', '',
             '| instances | solver | median (us) | p99 (us) | CPU per solve (us) | vs floor (median) '
             '| max abs(u - u_ref) (m/s) | max violation | load |',
             '|---|---|---|---|---|---|---|---|---|']
    for group in report['control_step']:
        floor = group['results'].get(FLOOR, {})
        load = '{:.2f} / {:.2f}'.format(*group['load_average'])
        for name, result in group['results'].items():
            if 'missing' in result:
                lines.append(f"| {group['instances']} | {name} | not installed ({result['missing']}) | | | | | | |")
                continue
            ratio = result['median_us'] / floor['median_us'] if 'median_us' in floor else math.nan
            verdict = ''
            if name == NODE_STEP:
                verdict = ' (goal met)' if ratio <= FLOOR_RATIO_GOAL else ' (goal not met)'
            lines.append(f"| {group['instances']} | {name} | {result['median_us']:.1f} | {result['p99_us']:.1f} "
                         f"| {result['cpu_us_per_solve']:.1f} | {ratio:.2f}x{verdict} "
                         f"| {result['max_error_mps']:.1e} | {result['max_violation']:.1e} | {load} |")
    imports = report.get('imports')
    if imports:
        lines += ['', 'Importing a node (fresh interpreter, its bytecode cached as after a first start, median of 5; '
                  f'goal < {IMPORT_GOAL_S} s):', '', '| module | import (s) |', '|---|---|']
        lines += [f'| {name} | {value:.3f} |' for name, value in imports.items()]
    breakdown = report.get('step_breakdown')
    if breakdown:
        lines += ['', f"Where the step's time goes ({breakdown['instances']}; medians, the same passes):", '',
                  '| part | median (us) |', '|---|---|']
        lines += [f'| {name} | {value:.1f} |' for name, value in breakdown['median_us'].items()]
    lines += ['', f'Simulator goal: one run at {SIMULATOR_GOAL:,} robot-steps per CPU-second or more.', '',
              '| simulator case | robots | robot-steps per CPU-second | CPU us per robot-step | load |',
              '|---|---|---|---|---|']
    for row in report['simulator']:
        lines.append(f"| {row['case']} | {row['robots']} | {row['robot_steps_per_cpu_s']:.0f} "
                     f"| {row['us_per_robot_step']:.1f} | {row['load_average']:.2f} |")
    lines += _digest_lines(report.get('digests', {})) + _node_load_lines(report.get('node_load', []))
    fleet = report.get('fleet')
    if fleet and 'error' not in fleet:
        lines += ['', f"ROS fleet: {fleet['nodes']} convoy nodes at 20 Hz over DDS for {fleet['duration_s']:.0f} s "
                      f"({fleet['ticks']} ticks):", '',
                  '| step rate (Hz, slowest node) | tick compute p50 / p99 (ms) '
                  '| odometry callback -> cmd_vel publish, in the node, p50 / p99 (ms) '
                  '| odometry sent -> cmd_vel received, probe node, p50 / p99 (ms) '
                  '| CPU per node mean / max |',
                  '|---|---|---|---|---|',
                  f"| {fleet['step_rate_hz_min']:.2f} "
                  f"| {fleet['tick_compute_p50_ms']:.2f} / {fleet['tick_compute_p99_ms']:.2f} "
                  f"| {fleet['odom_to_cmd_p50_ms']:.1f} / {fleet['odom_to_cmd_p99_ms']:.1f} "
                  f"| {fleet.get('probe_p50_ms', math.nan):.2f} / {fleet.get('probe_p99_ms', math.nan):.2f} "
                  f"({fleet.get('probe_commands', 0)} commands) "
                  f"| {100 * fleet['cpu_per_convoy_node_mean']:.1f} % "
                  f"/ {100 * fleet['cpu_per_convoy_node_max']:.1f} % |"]
    elif fleet:
        lines += ['', f"ROS fleet measurement failed: {fleet['error']}"]
    return '\n'.join(lines)


def _digest_lines(digests: dict[str, str]) -> list[str]:
    if not digests:
        return []
    lines = ['', f'Simulator trajectories ({DIGEST_DURATION_S:.0f} s of each built-in scenario; SHA-256 of the '
                 'controlled points, the target and the estimates, first 16 hex digits; '
                 '`lttconvoy-bench --digests` prints them alone):', '', '| scenario | digest |', '|---|---|']
    return lines + [f'| {name} | `{digest}` |' for name, digest in digests.items()]


def _node_load_lines(loads: list[dict[str, Any]]) -> list[str]:
    if not loads:
        return []
    lines = ['', 'One convoy node (the real executable) with simulated neighbours at 20 Hz '
                 "(experiments/node_load.py): CPU from /proc over the window; latency from robot1's odometry "
                 "arriving at a probe node's subscription to the next cmd_vel arriving there. Transport: "
                 "odometry (each neighbour's Odometry and u*, the state every tick), or the WiFi set-up "
                 '(docs/scale.md: the fleet state at 10 Hz from the neighbours near, a 2 Hz summary from all, the '
                 'state at 1 Hz).', '',
             '| neighbours | transport | commands per s | CPU (% of a core) | latency p50 / p99 / max (ms) |',
             '|---|---|---|---|---|']
    for row in loads:
        transport = 'WiFi set-up' if _wifi(row) else row.get('transport', 'odometry')
        if 'cpu_fraction' not in row:
            lines.append(f"| {row['neighbours']} | {transport} | failed: {row.get('error', '')[:200]} | | |")
            continue
        lines.append(f"| {row['neighbours']} | {transport} | {row['commands_per_s']:.1f} "
                     f"| {100 * row['cpu_fraction']:.1f} "
                     f"| {row['latency_p50_ms']:.2f} / {row['latency_p99_ms']:.2f} / {row['latency_max_ms']:.2f} |")
    return lines
