"""The control-step benchmark's instruments: the floor solves the package's QP, the
package's step matches the exact reference, and the goals table says what was met."""

import numpy as np
import pytest

from benchmarks.bench import WIFI_LOAD, goals
from benchmarks.bench_step import (
    FLOOR,
    NODE_STEP,
    floor_solver,
    package_node_step,
    package_qp,
    random_instances,
    reference,
    time_interleaved,
    violation,
)
from lttconvoy_ros.core.params import PAPER_2D, PAPER_3D


@pytest.mark.parametrize('params,neighbours', [(PAPER_2D, 2), (PAPER_3D, 5), (PAPER_3D, 30)],
                         ids=['2D, 2 neighbours', '3D, 5 neighbours', '3D, 30 neighbours'])
def test_the_floor_and_the_package_step_solve_the_same_qp_exactly(params, neighbours):
    params = params.replace(formulation='faithful')
    instances = random_instances(params, neighbours, 60, 7)
    solvers = {'floor': floor_solver(params, neighbours), 'qp': package_qp(params, neighbours),
               'node': package_node_step(params, neighbours)}
    for instance in instances:
        exact = reference(params, instance)
        for name, run in solvers.items():
            u = run(instance)
            assert np.max(np.abs(u - exact)) <= 1e-9, name
            assert violation(params, instance, u) <= 1e-9, name


def test_interleaved_timing_times_every_solver_on_every_instance_in_every_pass():
    params = PAPER_2D.replace(formulation='faithful')
    instances = random_instances(params, 2, 5, 1)
    timed = time_interleaved({'floor': floor_solver(params, 2), 'qp': package_qp(params, 2)}, instances, 3)
    for record in timed.values():
        assert len(record['times']) == 15 and all(t > 0 for t in record['times'])
        assert len(record['answers']) == 5 and record['cpu_s'] > 0


def _group(node_us, floor_us, error=1e-15):
    result = {'median_us': node_us, 'p99_us': 2 * node_us, 'max_error_mps': error}
    return {'results': {NODE_STEP: result, FLOOR: {'median_us': floor_us, 'p99_us': floor_us,
                                                    'max_error_mps': 0.0}}}


def test_the_goals_table_says_met_only_where_every_instance_set_meets_the_goal():
    report = {'control_step': [_group(30.0, 20.0), _group(50.0, 20.0)],
              'simulator': [{'case': 'paper 2D (demo_2d), one run', 'robot_steps_per_cpu_s': 60_000.0}],
              'imports': {'convoy_node': 0.35},
              'node_load': [{'neighbours': 6, 'cpu_fraction': 0.09, 'latency_p99_ms': 1.0, 'transport': 'odometry'},
                            {'neighbours': 6, 'cpu_fraction': 0.04, 'latency_p99_ms': 5.5, **WIFI_LOAD},
                            {'neighbours': 30, 'cpu_fraction': 0.2, 'latency_p99_ms': 1.0, **WIFI_LOAD}]}
    table = '\n'.join(goals(report))
    assert '| node step median <= 2x the floor | 1.50-2.50x | not met |' in table
    assert 'robot-steps per CPU-second (paper scenarios) | 60,000 | met |' in table
    assert '| node import < 0.3 s | 0.350 s | not met |' in table
    # The goals are the WiFi set-up's; the odometry transport's row is in the node-load table only.
    assert '| convoy node < 5 % of a core at 20 Hz, 6 neighbours (WiFi set-up) | 4.0 % | met |' in table
    assert '| convoy node < 10 % of a core at 20 Hz, 30 neighbours (WiFi set-up) | 20.0 % | not met |' in table
    assert '(probe node, 6 neighbours) | 5.50 ms | not met |' in table


def test_a_goal_not_met_comes_with_its_cause_as_the_run_measured_it():
    from benchmarks import bench_sim_parts as parts
    from benchmarks.bench import fleet_label
    from benchmarks.bench_step import (
        ESTIMATOR_PART,
        FLOOR_ROWS_PART,
        NID_PART,
        NODE_ROWS_PART,
        QP_STEP_PART,
    )
    from benchmarks.node_timing import FLOOR_SUFFIX

    breakdown = {FLOOR: 40.0, FLOOR_ROWS_PART: 25.0, NODE_ROWS_PART: 12.0, QP_STEP_PART: 60.0, ESTIMATOR_PART: 11.0,
                 NID_PART: 3.0}
    case = 'paper 2D (demo_2d), one run'
    fake, convoy = 'lttconvoy_ros.nodes.fake_robot', 'lttconvoy_ros.nodes.convoy_node'
    group = _group(100.0, 40.0)
    group['results'][NODE_STEP]['p99_us'] = 350.0
    group['results'][FLOOR]['p99_us'] = 120.0
    report = {'control_step': [{**group, 'load_average': [0.9, 1.1]}],
              'step_breakdown': [{'instances': 'five', 'median_us': breakdown},
                                 {'instances': 'thirty', 'median_us': {**breakdown, NODE_ROWS_PART: 50.0}}],
              'imports': {fake: 0.31, fake + FLOOR_SUFFIX: 0.2, convoy: 0.25, convoy + FLOOR_SUFFIX: 0.3},
              'simulator': [{'case': case, 'robot_steps_per_cpu_s': 7_000.0},
                            {'case': fleet_label(100), 'us_per_robot_step': 30.0},
                            {'case': fleet_label(1000), 'us_per_robot_step': 60.0}],
              'simulator_parts': [{'case': case, 'total_us': 140.0,
                                   'us_per_robot_step': {parts.SOLVES: 15.0, parts.ROWS: 35.0, parts.QP_REST: 40.0}},
                                  {'case': fleet_label(100), 'us_per_robot_step': {parts.SEEN: 3.0, parts.ROWS: 9.0}},
                                  {'case': fleet_label(1000),
                                   'us_per_robot_step': {parts.SEEN: 12.0, parts.ROWS: 30.0}}],
              'node_load': [{'neighbours': 6, 'cpu_fraction': 0.062, 'latency_p50_ms': 1.2, 'latency_p99_ms': 5.2,
                             **WIFI_LOAD},
                            {'neighbours': 6, 'cpu_fraction': 0.016, 'latency_p50_ms': 0.9, 'latency_p99_ms': 2.8,
                             **WIFI_LOAD, 'floor': True}]}
    rows = {line.split(' | ')[0].lstrip('| '): line for line in goals(report)}
    step = rows['node step median <= 2x the floor']
    assert "| not met | five: over the floor's 40 us, the estimator's part of a tick 11 us, the NID's 3 us" in step
    assert "thirty: the QP step 60 us, of which the rows 50 us against the floor's 25 us" in step
    assert 'the estimator 11 us, the NID 3 us' in step
    tail = rows['node step p99 < 300 us (idle machine)']
    assert "p99 is up to 3.0x its median in the same passes: the tail is the machine's (1-minute load 0.90" in tail
    assert ('140 us per robot-step (the goal leaves 20): the DAQP solves 15 us, the rows 35 us, the rest of the QP '
            'step 40 us, the rest 50 us') in rows['one simulator run >= 50,000 robot-steps per CPU-second (paper '
                                                  'scenarios)']
    assert 'transport floor (rclpy and DDS, the same messages): 1.6 % of a core' in step.join(rows.values())
    assert "the package's Python in the callbacks: the other 4.6 %" in rows[
        'convoy node < 5 % of a core at 20 Hz, 6 neighbours (WiFi set-up)']
    assert 'p99 2.80 ms' in rows['odometry arrival -> cmd_vel arrival p99 < 5 ms (probe node, 6 neighbours)']
    assert rows['u within 1e-9 m/s of the exact reference'].endswith('| met |  |')  # met: no cause
    assert ('| 0.310 s | not met | lttconvoy_ros.nodes.fake_robot: its numpy, rclpy and message modules alone take '
            "0.200 s in this run, the package's own modules the other 0.110 s |") in rows['node import < 0.3 s']
    flat = rows["cost per robot-step flat to N = 1000 (at most 1.25x N = 100's)"]
    assert '| 60.0 us against 30.0 us (2.00x) | not met | per robot-step, who sees whom 3 -> 12 us' in flat
    assert 'the rows 9 -> 30 us from N = 100 to 1000' in flat


def test_the_simulator_parts_add_up_to_the_run_and_the_timers_stop_after_it():
    from benchmarks.bench_sim_parts import SOLVES, simulator_parts
    from lttconvoy_ros.core import profiling

    cases = simulator_parts(quick=True)
    # The 3-robot batch goes to DAQP; the larger one may find the closed-form relaxation exact throughout.
    assert cases[0]['us_per_robot_step'][SOLVES] > 0
    for case in cases:
        us = case['us_per_robot_step']
        assert case['robot_steps'] > 0 and us[SOLVES] >= 0
        assert sum(us.values()) == pytest.approx(case['total_us'])
        assert all(value >= 0 for name, value in us.items() if not name.startswith('rest of the step'))
    assert profiling._totals is None  # no longer collecting: marked calls cost only their check


def test_the_node_load_feeder_places_the_fleet_on_its_standoff_circle():
    from benchmarks.node_load import ring, robot_names

    points = ring(6)
    assert robot_names(6) == [f'robot{k}' for k in range(1, 8)] and points.shape == (7, 2)
    radii = np.hypot(points[:, 0], points[:, 1])
    assert np.allclose(radii[1:], radii[1]) and radii[0] == pytest.approx(radii[1] + 0.5)
    gaps = np.hypot(*(points[2:] - points[1:-1]).T)
    assert gaps.min() > 1.5  # neighbours r apart: the node starts from a feasible place


def test_each_command_is_timed_from_the_last_odometry_before_it():
    from benchmarks.node_timing import command_latencies_ms
    odometry = [1_000_000, 51_000_000, 101_000_000]
    commands = [500_000, 2_000_000, 53_500_000, 60_000_000, 150_000_000]
    latencies = command_latencies_ms(odometry, commands)
    assert np.allclose(latencies, [1.0, 2.5, 9.0, 49.0])   # the first command came before any odometry


def test_trajectory_digests_are_reproducible_and_see_a_changed_trajectory(monkeypatch):
    import lttconvoy_ros.core.scenarios as scenarios
    from benchmarks.bench import trajectory_digests

    monkeypatch.setattr(scenarios, 'builtin_names', lambda: ['demo_2d'])
    first, again = trajectory_digests(1.0), trajectory_digests(1.0)
    assert first == again and set(first) == {'demo_2d'} and len(first['demo_2d']) == 16
    assert trajectory_digests(1.5)['demo_2d'] != first['demo_2d']  # a longer run: other trajectories


def test_the_cpu_goal_is_judged_on_the_median_of_its_windows_and_shows_their_spread():
    from benchmarks.bench import LOAD_CASES, goal_rows, merged_windows
    # The goal's rows are the WiFi set-up's node and floor with 6 neighbours, nothing else.
    assert [LOAD_CASES[i][1].get('floor', False) for i in goal_rows(LOAD_CASES)] == [False, True]
    windows = [{'neighbours': 6, 'cpu_fraction': cpu, 'latency_p50_ms': p50, 'latency_p99_ms': 2.0, **WIFI_LOAD}
               for cpu, p50 in ((0.055, 1.0), (0.045, 2.0), (0.048, 3.0))]
    node = merged_windows(windows)
    assert node['cpu_fraction'] == 0.048 and node['latency_p50_ms'] == 3.0   # the median window's figures
    assert merged_windows([{'neighbours': 6, 'error': 'no commands'}])['error'] == 'no commands'
    floor = merged_windows([{'neighbours': 6, 'cpu_fraction': cpu, 'latency_p50_ms': 0.9, 'latency_p99_ms': 2.0,
                             **WIFI_LOAD, 'floor': True} for cpu in (0.016, 0.015, 0.014)])
    report = {'control_step': [_group(30.0, 20.0)], 'imports': {'convoy_node': 0.2},
              'simulator': [{'case': 'paper 2D (demo_2d), one run', 'robot_steps_per_cpu_s': 60_000.0}],
              'node_load': [node, floor]}
    rows = {line.split(' | ')[0].lstrip('| '): line for line in goals(report)}
    cpu = rows['convoy node < 5 % of a core at 20 Hz, 6 neighbours (WiFi set-up)']
    assert '| 4.8 % (median of 3 windows: 4.5-5.5 %) | met |' in cpu


def test_a_callbacks_cpu_is_its_threads_not_the_time_it_waits():
    import time

    from benchmarks.node_callbacks import CallbackTimes

    times = CallbackTimes()

    def busy() -> None:  # 20 ms of this thread's CPU, however long that takes on a busy machine
        started = time.thread_time_ns()
        while time.thread_time_ns() - started < 20_000_000:
            pass

    times.timed('busy', busy)()
    times.timed('waits', lambda: time.sleep(0.05))()
    (at_busy, busy_ns), = times.calls['busy']
    (_, waits_ns), = times.calls['waits']
    assert busy_ns >= 20_000_000 and waits_ns < 10_000_000 and at_busy <= time.monotonic_ns()


def test_the_callbacks_are_summed_over_the_measured_window_only_and_named_in_the_cause(tmp_path):

    from benchmarks.node_callbacks import CallbackTimes, summary

    out = tmp_path / 'callbacks.json'
    second = 1_000_000_000
    calls = {'subscription odom': [[k * second // 20, 1_000_000] for k in range(400)],  # 20 s at 20 Hz, 1 ms each
             'subscription /target/pose': [[k * second // 20, 500_000] for k in range(400)],
             'timer 1 s _check_publishers': [[k * second, 200_000] for k in range(20)]}
    times = CallbackTimes()
    times.calls = {name: entries[:200] for name, entries in calls.items()}
    times.write(out)                                                  # the first 10 s, then the rest
    times.calls = calls
    times.write(out)
    rows = summary(out, 10.0, 20.0)                                                      # the last 10 s
    assert [row['callback'] for row in rows] == ['subscription odom', 'subscription /target/pose',
                                                 'timer 1 s _check_publishers']
    assert rows[0]['calls'] == 200 and rows[0]['median_us'] == pytest.approx(1000.0)
    assert rows[0]['core_percent'] == pytest.approx(2.0) and rows[2]['core_percent'] == pytest.approx(0.02)
    report = {'control_step': [_group(30.0, 20.0)], 'simulator': [],
              'node_load': [{'neighbours': 6, 'cpu_fraction': 0.062, 'latency_p50_ms': 1.2, 'latency_p99_ms': 5.2,
                             **WIFI_LOAD},
                            {'neighbours': 6, 'cpu_fraction': 0.016, 'latency_p50_ms': 0.9, 'latency_p99_ms': 2.8,
                             **WIFI_LOAD, 'floor': True}],
              'node_callbacks': {'cpu_fraction': 0.065, 'callbacks': rows}}
    cpu = {line.split(' | ')[0].lstrip('| '): line for line in goals(report)}[
        'convoy node < 5 % of a core at 20 Hz, 6 neighbours (WiFi set-up)']
    assert ("subscription odom: 1000 us per call, 2.00 %; subscription /target/pose: 500 us per call, 1.00 %; "
            'timer 1 s _check_publishers: 200 us per call, 0.02 %; the other 0 callbacks 0.00 %. The node runs its '
            'defaults, the standoff formulation') in cpu


def test_every_timer_and_subscription_of_a_node_made_after_instrumenting_is_timed(monkeypatch):
    from rclpy.node import Node
    from ros_harness import Ros, wait_for
    from std_msgs.msg import Bool

    from benchmarks.node_callbacks import CallbackTimes, instrument

    # instrument() replaces Node's methods for the process: put them back after the test.
    monkeypatch.setattr(Node, 'create_subscription', Node.create_subscription)
    monkeypatch.setattr(Node, 'create_timer', Node.create_timer)
    times = CallbackTimes()
    instrument(times)
    ros = Ros()
    try:
        heard: list[bool] = []
        node = ros.add(Node('instrumented', context=ros.context))

        def tick() -> None:
            pass

        node.create_timer(0.01, tick)
        node.create_subscription(Bool, '/instrumented/in', lambda msg: heard.append(msg.data), 10)
        publisher = ros.probe.create_publisher(Bool, '/instrumented/in', 10)
        wait_for(lambda: publisher.get_subscription_count() > 0, what='the subscription matched')
        publisher.publish(Bool(data=True))
        wait_for(lambda: heard and len(times.calls.get('timer 0.01 s tick', [])) >= 3, what='timed calls')
        assert len(times.calls['subscription /instrumented/in']) == len(heard) >= 1
    finally:
        ros.close()
