"""``scripts/bench``: the simulator's throughput and the report's tables.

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

from lttconvoy_ros.fleet.runner import WIFI_SET_UP

from .bench_step import (
    ESTIMATOR_PART,
    FLOOR,
    FLOOR_ROWS_PART,
    NID_PART,
    NODE_ROWS_PART,
    NODE_STEP,
    QP_STEP_PART,
)
from .node_timing import FLOOR_SUFFIX

# The goals the tables are judged against.
FLOOR_RATIO_GOAL = 2.0      # the node step's median within this many times the floor's
SIMULATOR_GOAL = 50_000     # robot-steps per CPU-second, one run
IMPORT_GOAL_S = 0.3         # importing a node, s


def simulator_throughput(quick: bool) -> list[dict[str, Any]]:
    from lttconvoy_ros.core.scenarios import load_builtin
    from lttconvoy_ros.core.simulator import simulate_many
    from lttconvoy_ros.experiments.batch import Case, build_scenario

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
    for count in ((10, 30) if quick else FLEET_SIZES):
        cases.append((fleet_label(count), [fixed_density_fleet(count)], 2.0))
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


FLEET_SIZES = (10, 30, 100, 300, 1000)
# Cost per robot-step flat: at the largest fleet at most this many times the reference fleet's.
FLAT_N, FLAT_REFERENCE_N, FLAT_RATIO_GOAL = 1000, 100, 1.25


def fleet_label(count: int) -> str:
    return f'2D fleet N={count}, fixed density (2 m grid), one run'


def fixed_density_fleet(count: int) -> Any:
    """A 2D fleet of ``count`` on a grid 2 m apart, a static target in the middle, 2 s."""
    from lttconvoy_ros.core.scenarios import scenario_from_dict

    side = math.ceil(math.sqrt(count))
    positions = [[2.0 * (k % side), 2.0 * (k // side)] for k in range(count)]
    centre = [2.0 * (side - 1) / 2 + 1.0, 2.0 * (side - 1) / 2 + 1.0]
    return scenario_from_dict({'params': {'dimension': 2}, 'duration_s': 2.0,
                               'robots': [{'name': f'r{k}', 'position': p} for k, p in enumerate(positions)],
                               'target': {'motion': 'static', 'start': centre}})


DIGEST_DURATION_S = 30.0  # of each built-in scenario's trajectories


def trajectory_digests(duration_s: float = DIGEST_DURATION_S) -> dict[str, str]:
    """Every built-in scenario simulated for ``duration_s`` (at most its own
    length): the first 16 hex digits of a SHA-256 over its controlled points,
    target and velocity estimates. A change meant to leave the simulator's
    arithmetic alone must leave them alone; compare on one machine (another
    CPU's BLAS may round differently)."""
    import hashlib

    from lttconvoy_ros.core.scenarios import builtin_names, load_builtin
    from lttconvoy_ros.core.simulator import simulate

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
              (LOAD_NEIGHBOURS, {**WIFI_LOAD, 'floor': True}),
              (FLEET_NEIGHBOURS, {'transport': 'odometry'}), (FLEET_NEIGHBOURS, WIFI_LOAD)]
"""(neighbours, node_load keyword arguments) of the node-load rows; ``floor``:
the transport floor (:mod:`.node_floor`) in the convoy node's place."""
# The CPU goal's rows (the WiFi set-up with LOAD_NEIGHBOURS, the node and its
# floor) are measured in this many windows, taking turns: on a shared machine
# one window's figure moves by a percent of a core from one run to the next.
CPU_GOAL_WINDOWS = 3


def goal_rows(cases: list[tuple[int, dict[str, Any]]]) -> list[int]:
    """The indices in ``cases`` of the CPU goal's rows (CPU_GOAL_WINDOWS windows each)."""
    return [index for index, (count, how) in enumerate(cases)
            if count == LOAD_NEIGHBOURS and how.get('transport') == WIFI_LOAD['transport']
            and how.get('state_rate_hz') == WIFI_LOAD['state_rate_hz']]


def merged_windows(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """One node-load row of several windows of the same case: the median
    window's figures (by CPU), and every window's CPU (``cpu_windows``)."""
    measured = [row for row in rows if 'cpu_fraction' in row]
    if not measured:
        return rows[0]
    ordered = sorted(measured, key=lambda row: row['cpu_fraction'])
    return {**ordered[(len(ordered) - 1) // 2], 'cpu_windows': [row['cpu_fraction'] for row in measured]}


def _windows(row: dict[str, Any]) -> str:
    """' (median of 3 windows: 4.5-5.5 %)', or '' for one window."""
    windows = row.get('cpu_windows') or []
    if len(windows) < 2:
        return ''
    return f' (median of {len(windows)} windows: {100 * min(windows):.1f}-{100 * max(windows):.1f} %)'


def _wifi(row: dict[str, Any]) -> bool:
    return (row.get('transport') == 'fleet_state' and row.get('state_rate_hz') == WIFI_LOAD['state_rate_hz']
            and not row.get('floor'))


def goals(report: dict[str, Any]) -> list[str]:
    """The goals' table: each goal, what was measured, met or not, and for a
    goal not met its cause as this run measured it.

    Long because each goal is one short paragraph of the same table."""
    node = [g['results'][NODE_STEP] for g in report['control_step'] if 'median_us' in g['results'].get(NODE_STEP, {})]
    floor = [g['results'][FLOOR] for g in report['control_step'] if 'median_us' in g['results'].get(FLOOR, {})]
    rows = []
    if node and floor:
        ratios = [a['median_us'] / b['median_us'] for a, b in zip(node, floor, strict=True)]
        rows.append((f'node step median <= {FLOOR_RATIO_GOAL:.0f}x the floor', f'{min(ratios):.2f}-{max(ratios):.2f}x',
                     max(ratios) <= FLOOR_RATIO_GOAL, _step_cause(report)))
        worst_p99 = max(result['p99_us'] for result in node)
        loads = [load for g in report['control_step'] for load in g.get('load_average', [])]
        floor_tail = max(result['p99_us'] / result['median_us'] for result in floor)
        rows.append(('node step p99 < 300 us (idle machine)', f'{worst_p99:.0f} us', worst_p99 < 300,
                     f"the floor's own p99 is up to {floor_tail:.1f}x its median in the same passes: the tail is "
                     f"the machine's (1-minute load {min(loads, default=math.nan):.2f}-"
                     f"{max(loads, default=math.nan):.2f})"))
        error = max(result['max_error_mps'] for result in node)
        rows.append(('u within 1e-9 m/s of the exact reference', f'{error:.1e}', error <= 1e-9, ''))
    single = [row for row in report['simulator'] if row['case'].endswith('one run') and 'paper' in row['case']]
    if single:
        slowest = min(single, key=lambda row: row['robot_steps_per_cpu_s'])
        rows.append((f'one simulator run >= {SIMULATOR_GOAL:,} robot-steps per CPU-second (paper scenarios)',
                     f"{slowest['robot_steps_per_cpu_s']:,.0f}", slowest['robot_steps_per_cpu_s'] >= SIMULATOR_GOAL,
                     _simulator_cause(report, slowest['case'])))
    per_step = {row['case']: row['us_per_robot_step'] for row in report['simulator'] if 'us_per_robot_step' in row}
    if fleet_label(FLAT_N) in per_step and fleet_label(FLAT_REFERENCE_N) in per_step:
        big, reference = per_step[fleet_label(FLAT_N)], per_step[fleet_label(FLAT_REFERENCE_N)]
        rows.append((f'cost per robot-step flat to N = {FLAT_N} (at most {FLAT_RATIO_GOAL}x N = {FLAT_REFERENCE_N}\'s)',
                     f'{big:.1f} us against {reference:.1f} us ({big / reference:.2f}x)',
                     big <= FLAT_RATIO_GOAL * reference, _flat_cause(report)))
    imports = {name: s for name, s in report.get('imports', {}).items() if not name.endswith(FLOOR_SUFFIX)}
    if imports:
        slowest = max(imports, key=imports.get)
        floor_s = report['imports'].get(slowest + FLOOR_SUFFIX)
        cause = '' if floor_s is None else (
            f'{slowest}: its numpy, rclpy and message modules alone take {floor_s:.3f} s in this run, the '
            f'package\'s own modules the other {imports[slowest] - floor_s:.3f} s')
        rows.append((f'node import < {IMPORT_GOAL_S} s', f'{imports[slowest]:.3f} s', imports[slowest] < IMPORT_GOAL_S,
                     cause))
    loads = {row['neighbours']: row for row in report.get('node_load', []) if 'cpu_fraction' in row and _wifi(row)}
    floors = [row for row in report.get('node_load', []) if row.get('floor') and 'cpu_fraction' in row]
    if LOAD_NEIGHBOURS in loads:
        six = loads[LOAD_NEIGHBOURS]
        cause = ''
        if floors:
            cause = (f"the transport floor (the same messages in and out, callbacks doing nothing): p99 "
                     f"{floors[0]['latency_p99_ms']:.2f} ms; the node's Python between the odometry and its command "
                     f"adds the rest (p50 {floors[0]['latency_p50_ms']:.2f} -> {six['latency_p50_ms']:.2f} ms)")
        rows.append((f'odometry arrival -> cmd_vel arrival p99 < 5 ms (probe node, {LOAD_NEIGHBOURS} neighbours)',
                     f"{six['latency_p99_ms']:.2f} ms", six['latency_p99_ms'] < 5.0, cause))
    for count, goal in ((LOAD_NEIGHBOURS, 5.0), (FLEET_NEIGHBOURS, 10.0)):
        if count in loads:
            cpu = 100 * loads[count]['cpu_fraction']
            cause = ''
            if floors and count == LOAD_NEIGHBOURS:
                rclpy_share = 100 * floors[0]['cpu_fraction']
                cause = (f'the transport floor (rclpy and DDS, the same messages): {rclpy_share:.1f} % of a core'
                         f'{_windows(floors[0])}; '
                         f"the package's Python in the callbacks: the other {cpu - rclpy_share:.1f} %"
                         + _callbacks_cause(report.get('node_callbacks')))
            rows.append((f'convoy node < {goal:g} % of a core at 20 Hz, {count} neighbours (WiFi set-up)',
                         f'{cpu:.1f} %{_windows(loads[count])}', cpu < goal, cause))
    lines = ['| goal | measured | | measured cause of a shortfall |', '|---|---|---|---|']
    lines += [f"| {goal} | {measured} | {'met' if met else 'not met'} | {'' if met else cause} |"
              for goal, measured, met, cause in rows]
    return lines


# The callbacks a node-load cause names, most CPU first.
CALLBACKS_NAMED = 3


def _callbacks_cause(instrumented: dict[str, Any] | None) -> str:
    """The instrumented window's callbacks (benchmarks.node_callbacks), most CPU first."""
    if not instrumented or not instrumented.get('callbacks'):
        return ''
    rows = instrumented['callbacks']
    named = '; '.join(f"{row['callback']}: {row['median_us']:.0f} us per call, {row['core_percent']:.2f} %"
                      for row in rows[:CALLBACKS_NAMED])
    rest = sum(row['core_percent'] for row in rows[CALLBACKS_NAMED:])
    return (f". Each callback's thread CPU in the running node (one more window, "
            f"{100 * instrumented['cpu_fraction']:.1f} % in all): {named}; the other {len(rows) - CALLBACKS_NAMED} "
            f"callbacks {rest:.2f} %. The node runs its defaults, the standoff formulation and its IMM filter; "
            "the node-step rows above time the paper's QP and its observer, the floor's QP")


def _step_cause(report: dict[str, Any]) -> str:
    """The node step over its floor, part by part (the step breakdown)."""
    groups = report.get('step_breakdown') or []
    if not groups:
        return ''
    few = groups[0]['median_us']
    text = (f"{groups[0]['instances']}: over the floor's {few[FLOOR]:.0f} us, the estimator's part of a tick "
            f"{few[ESTIMATOR_PART]:.0f} us, the NID's {few[NID_PART]:.0f} us and the QP step "
            f"{few[QP_STEP_PART]:.0f} us, of which the rows {few[NODE_ROWS_PART]:.0f} us (the floor's "
            f"{few[FLOOR_ROWS_PART]:.0f} us), the rest the solve, the check of the answer and the result objects")
    if len(groups) > 1:
        many = groups[1]['median_us']
        text += (f"; {groups[1]['instances']}: the QP step {many[QP_STEP_PART]:.0f} us, of which the rows "
                 f"{many[NODE_ROWS_PART]:.0f} us against the floor's {many[FLOOR_ROWS_PART]:.0f} us (numpy from 10 "
                 "neighbours within R, each row also with its pair's kind, the pair in full and its bound against "
                 f"the measured velocity), the estimator {many[ESTIMATOR_PART]:.0f} us, "
                 f"the NID {many[NID_PART]:.0f} us")
    return text


def _flat_cause(report: dict[str, Any]) -> str:
    """What grows per robot-step from the reference fleet to the largest (the simulator parts)."""
    from .bench_sim_parts import ROWS, SEEN

    parts = {row['case']: row['us_per_robot_step'] for row in report.get('simulator_parts', [])}
    big, reference = parts.get(fleet_label(FLAT_N)), parts.get(fleet_label(FLAT_REFERENCE_N))
    if big is None or reference is None:
        return ''
    return (f'per robot-step, who sees whom {reference[SEEN]:.0f} -> {big[SEEN]:.0f} us and the rows '
            f'{reference[ROWS]:.0f} -> {big[ROWS]:.0f} us from N = {FLAT_REFERENCE_N} to {FLAT_N}: every pair of '
            'robots is looked at (there is no grid or k-d tree)')


def _simulator_cause(report: dict[str, Any], case: str) -> str:
    """Where the slowest one-run case's time went (the simulator parts)."""
    from .bench_sim_parts import QP_REST, ROWS, SOLVES

    parts = {row['case']: row for row in report.get('simulator_parts', [])}.get(case)
    if parts is None:
        return ''
    us = parts['us_per_robot_step']
    budget = 1e6 / SIMULATOR_GOAL
    return (f"{case}: {parts['total_us']:.0f} us per robot-step (the goal leaves {budget:.0f}): the DAQP solves "
            f"{us[SOLVES]:.0f} us, the rows {us[ROWS]:.0f} us, the rest of the QP step {us[QP_REST]:.0f} us, the "
            f"rest {parts['total_us'] - us[SOLVES] - us[ROWS] - us[QP_REST]:.0f} us: numpy calls on arrays of a few "
            'robots. In Python floats they would round differently from numpy, and the trajectories must stay '
            'bit-identical')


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
    lines += _breakdown_lines(report.get('step_breakdown') or [])
    lines += _simulator_parts_lines(report.get('simulator_parts', []))
    lines += ['', f'Simulator goal: one run at {SIMULATOR_GOAL:,} robot-steps per CPU-second or more.', '',
              '| simulator case | robots | robot-steps per CPU-second | CPU us per robot-step | load |',
              '|---|---|---|---|---|']
    for row in report['simulator']:
        lines.append(f"| {row['case']} | {row['robots']} | {row['robot_steps_per_cpu_s']:.0f} "
                     f"| {row['us_per_robot_step']:.1f} | {row['load_average']:.2f} |")
    lines += _digest_lines(report.get('digests', {})) + _node_load_lines(report.get('node_load', [])) \
        + _callback_lines(report.get('node_callbacks'))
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


def _breakdown_lines(breakdowns: list[dict[str, Any]]) -> list[str]:
    if not breakdowns:
        return []
    header = ' | '.join(f"{group['instances']} (us)" for group in breakdowns)
    lines = ['', "Where the node step's time goes (medians, every part timed alone over the same instances, "
                 'interleaved):', '', f'| part | {header} |', '|---|' + '---|' * len(breakdowns)]
    return lines + [f'| {part} | ' + ' | '.join(f"{group['median_us'][part]:.1f}" for group in breakdowns) + ' |'
                    for part in breakdowns[0]['median_us']]


def _simulator_parts_lines(cases: list[dict[str, Any]]) -> list[str]:
    if not cases:
        return []
    lines = ['', "Where one simulator run's time goes (wall time per robot-step, a timer around each part; "
                 'benchmarks/bench_sim_parts.py):', '',
             '| part | ' + ' | '.join(f"{case['case']} (us)" for case in cases) + ' |', '|---|' + '---|' * len(cases)]
    lines += [f'| {part} | ' + ' | '.join(f"{case['us_per_robot_step'][part]:.1f}" for case in cases) + ' |'
              for part in cases[0]['us_per_robot_step']]
    return lines + ['| whole run | ' + ' | '.join(f"{case['total_us']:.1f}" for case in cases) + ' |']


def _digest_lines(digests: dict[str, str]) -> list[str]:
    if not digests:
        return []
    lines = ['', f'Simulator trajectories ({DIGEST_DURATION_S:.0f} s of each built-in scenario; SHA-256 of the '
                 'controlled points, the target and the estimates, first 16 hex digits; '
                 '`scripts/bench --digests` prints them alone):', '', '| scenario | digest |', '|---|---|']
    return lines + [f'| {name} | `{digest}` |' for name, digest in digests.items()]


def _callback_lines(instrumented: dict[str, Any] | None) -> list[str]:
    if not instrumented or not instrumented.get('callbacks'):
        return []
    lines = ['', f"Where the convoy node's CPU goes ({LOAD_NEIGHBOURS} neighbours, WiFi set-up; one more window, "
                 f"{100 * instrumented['cpu_fraction']:.1f} % of a core in all): each subscription's and timer's "
                 'callback timed by the CPU time of the thread that runs it (benchmarks/node_callbacks.py); '
                 'the rest of the process is rclpy\'s executor and the DDS threads.', '',
             '| callback | calls | median per call (us) | p90 (us) | % of a core |', '|---|---|---|---|---|']
    lines += [f"| {row['callback']} | {row['calls']} | {row['median_us']:.0f} | {row['p90_us']:.0f} "
              f"| {row['core_percent']:.2f} |" for row in instrumented['callbacks']]
    return lines


def _node_load_lines(loads: list[dict[str, Any]]) -> list[str]:
    if not loads:
        return []
    lines = ['', 'One convoy node (the real executable) with simulated neighbours at 20 Hz '
                 "(benchmarks/node_load.py): CPU from /proc over the window; latency from robot1's odometry "
                 "arriving at a probe node's subscription to the next cmd_vel arriving there. Transport: "
                 "odometry (each neighbour's Odometry and u*, the state every tick), or the WiFi set-up "
                 '(docs/scale.md: the fleet state at 10 Hz from the neighbours near, a 2 Hz summary from all, the '
                 'state at 1 Hz). The transport floor (benchmarks/node_floor.py) runs in the convoy node\'s place '
                 'with its subscriptions and publishes, its callbacks doing nothing else.', '',
             '| neighbours | transport | commands per s | CPU (% of a core) | latency p50 / p99 / max (ms) |',
             '|---|---|---|---|---|']
    for row in loads:
        transport = 'WiFi set-up' if _wifi(row) else row.get('transport', 'odometry')
        if row.get('floor'):
            transport = 'transport floor, WiFi set-up'
        if 'cpu_fraction' not in row:
            lines.append(f"| {row['neighbours']} | {transport} | failed: {row.get('error', '')[:200]} | | |")
            continue
        lines.append(f"| {row['neighbours']} | {transport} | {row['commands_per_s']:.1f} "
                     f"| {100 * row['cpu_fraction']:.1f}{_windows(row)} "
                     f"| {row['latency_p50_ms']:.2f} / {row['latency_p99_ms']:.2f} / {row['latency_max_ms']:.2f} |")
    return lines
