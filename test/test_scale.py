"""The fleet's network load: the recommended WiFi set-up on the multi-host
test bed (compact fleet state, a discovery server, per-robot recording),
and the traffic model (no DDS)."""

import math

import pytest
from conftest import requires_isolation

from benchmarks.scale import (
    AP_FRAMES_PER_S,
    AP_THROUGHPUT_BPS,
    CONFIGURATIONS,
    fit,
    model,
    ring_full_rate,
    scale_scenario,
)
from lttconvoy_ros.core.full_rate import DEFAULT_MARGIN_M, FullRateRange

R, TOLERANCE = 1.5, 0.015  # the scale fleets' collision radius, the discrete-time tolerance (m)


def test_the_model_is_the_least_squares_line_in_the_number_of_peers_and_the_air_counts_each_frame_twice():
    rows = [{'robots': n, 'robot_bytes_per_s': 1000.0 + 250.0 * (n - 1), 'robot_packets_per_s': 5.0 + 10.0 * (n - 1),
             'control_rate_min_hz': 20.0} for n in (3, 6, 9)]
    coefficients, worst = fit(rows, 'robot_bytes_per_s')
    assert coefficients == pytest.approx((1000.0, 250.0)) and worst == pytest.approx(0.0, abs=1e-9)
    rows[1]['robot_packets_per_s'] *= 1.1  # one run 10 % off the line: the worst error says so
    (a, b), worst = fit(rows, 'robot_packets_per_s')
    assert 0.0 < worst < 0.1 and b > 0
    thirty = next(p for p in model(rows)['predicted'] if p['robots'] == 30)
    assert thirty['robot_bytes_per_s'] == pytest.approx(1000.0 + 250.0 * 29)
    assert thirty['air_bytes_fraction'] == pytest.approx(2 * 30 * thirty['robot_bytes_per_s'] * 8 / AP_THROUGHPUT_BPS)
    assert thirty['air_frames_fraction'] == pytest.approx(2 * 30 * (a + b * 29) / AP_FRAMES_PER_S)
    # A run that did not hold the control rate (the bed's CPU ran out) is left out of the fit.
    starved = rows + [{'robots': 12, 'robot_bytes_per_s': 1.0, 'robot_packets_per_s': 1.0, 'control_rate_min_hz': 15.0}]
    assert model(starved)['bytes'][0] == pytest.approx(model(rows)['bytes'][0])


def test_with_a_summary_the_model_counts_the_robots_heard_at_the_full_rate_apart():
    rows = [{'robots': n, 'full_rate_mean': k, 'robot_bytes_per_s': 500.0 + 60.0 * (n - 1) + 300.0 * k,
             'robot_packets_per_s': 2.0 + 2.0 * (n - 1) + 10.0 * k, 'control_rate_min_hz': 20.0}
            for n, k in ((3, 2.0), (6, 5.0), (9, 4.2), (12, 4.0))]
    coefficients, worst = fit(rows, 'robot_bytes_per_s', near=True)
    assert coefficients == pytest.approx((500.0, 60.0, 300.0)) and worst == pytest.approx(0.0, abs=1e-9)
    fitted = model(rows, near=True)
    for p in fitted['predicted']:  # k: the robots within reach of one on the scenario's ring
        assert p['full_rate'] == ring_full_rate(scale_scenario(p['robots'], 1.0)) <= p['robots'] - 1
        assert p['robot_bytes_per_s'] == pytest.approx(500.0 + 60.0 * (p['robots'] - 1) + 300.0 * p['full_rate'])
    reach = FullRateRange.for_fleet(4.4, DEFAULT_MARGIN_M, 0.2).reach_m
    assert 2 <= fitted['predicted'][1]['full_rate'] <= 2 * int(reach / R) < 29  # a ring spaced at least r


@pytest.mark.dds
@requires_isolation
def test_the_wifi_set_up_convoys_safely_across_hosts_hears_far_robots_in_their_summary_and_keeps_topics_at_home(
        tmp_path):
    from rosbags.rosbag2 import Reader

    from benchmarks.scale import scale_run
    from lttconvoy_ros.analysis.replay import evaluate_run, load_run
    from lttconvoy_ros.fleet import status

    robots = [f'robot{k}' for k in range(1, 13)]
    row = scale_run(len(robots), CONFIGURATIONS['wifi'], 25.0, tmp_path)
    assert all(status.clean_end(code) for code in row['exit_codes'].values()), row
    assert row['control_rate_min_hz'] > 0 and math.isfinite(row['discovery_s']) and row['discovery_s'] >= 0
    assert row['robot_bytes_per_s'] > 0 and row['robot_packets_per_s'] > 0
    # On the standoff circle of twelve, a robot's farthest are out of reach: heard in their summary only.
    assert 2 <= row['full_rate_mean'] < len(robots) - 1, row
    out = tmp_path / f'wifi_{len(robots)}'
    assert sorted(p.name for p in out.iterdir()) == sorted(['base', *robots])
    for robot in robots:
        with Reader(out / robot) as reader:
            assert {c.topic.split('/')[1] for c in reader.connections} == {robot}  # its own topics only
            states = [c for c in reader.connections if c.topic == f'/{robot}/convoy/fleet_state']
            commands = [c for c in reader.connections if c.topic == f'/{robot}/cmd_vel']
            sent = sum(1 for _ in reader.messages(connections=states))
            ticks = sum(1 for _ in reader.messages(connections=commands))
        # From the tick, at most one per tick (each tick sends one command); and sent while the node ran.
        assert 0 < sent <= ticks, (robot, sent, ticks)
    evaluation = evaluate_run(load_run(out, odom_pattern='/{robot}/ground_truth'))
    assert evaluation.min_inter_robot_distance >= R - TOLERANCE
    assert evaluation.max_input_inf_norm <= 0.2 + 1e-9
