"""Faults and hostile input on the real nodes over DDS (the CI subset of
lttconvoy-faults), and the multi-host test bed."""

import json
import subprocess
import sys
from pathlib import Path

from conftest import dds_test

pytestmark = dds_test
BIN = Path(sys.executable).parent
R, TOLERANCE = 1.5, 0.015   # collision radius of the fleets, discrete-time tolerance (m)


def run_faults(tmp_path, *args):
    out = tmp_path / 'faults'
    done = subprocess.run([str(BIN / 'lttconvoy-faults'), '--quick', '--out', str(out), *args],
                          capture_output=True, text=True, timeout=900)
    assert (out / 'faults.json').exists(), done.stderr[-3000:]
    rows = json.loads((out / 'faults.json').read_text())['rows']
    return done, {row['scenario']: row for row in rows}


def assert_safe(row):
    """Nothing crashed, no command was NaN or beyond the limits, no collision."""
    assert 'error' not in row, row.get('error')
    assert row['crashed'] == {}, row['crashed']
    assert row['nan_commands'] == 0 and row['commands_out_of_limits'] == 0, row
    assert row['commands'] > 0
    if row['scenario'] == 'infeasible-start':
        # Started 0.82 m apart (below r): pushed apart, never closer, and at r at the end.
        assert row['min_inter_robot_m'] >= 0.8 and row['final_min_inter_robot_m'] >= R - TOLERANCE, row
    else:
        assert row['min_inter_robot_m'] >= R - TOLERANCE, row


def test_quick_fault_scenarios_are_safe_and_reported(tmp_path):
    done, rows = run_faults(tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    assert set(rows) == {'bad-messages', 'target-pause', 'infeasible-start', 'recorder-sigkill', 'convoy-node-sigstop'}
    for row in rows.values():
        assert_safe(row)
    # Every bad message was dropped by the nodes, and they said so; none
    # stopped a node for good. (How close the fleet gets back to the target is
    # a figure of the fault benchmark, lttconvoy-faults, not an invariant.)
    assert sum(rows['bad-messages']['dropped_messages'].values()) > 50, rows['bad-messages']
    # The target stream stopped for 2 s: the nodes stopped, said why, and resumed.
    assert any('stale target pose' in stop for stop in rows['target-pause']['watchdog_stops'])
    for row in rows.values():
        assert row['stopped_at_end'] == [], row
    # SIGKILL of the recorder: the file is readable; at most ~1 flush period (1 s) lost.
    kill = rows['recorder-sigkill']['sigkill']
    assert kill['kept_messages'] > 0.5 * kill['reference_messages_before_kill']
    assert kill['kept_until_s_before_kill'] <= 1.5, kill


def test_multi_host_test_bed_carries_the_fleet_across_namespaces(tmp_path):
    """Each robot on a host (network namespace) of its own, the target and
    the recorder on another, joined by veth pairs to a bridge."""
    done, rows = run_faults(tmp_path, '--hosts', '--only', 'target-pause')
    assert done.returncode == 0, done.stderr[-3000:]
    row = rows['target-pause']
    assert row['hosts'] is True
    assert_safe(row)
    assert row['stopped_at_end'] == [], row


def test_the_wifi_set_up_discovers_itself_through_a_discovery_server_and_avoids_a_dead_robot(tmp_path):
    """The WiFi set-up: no multicast, no static peers, every participant a
    client of one Fast DDS discovery server on the infrastructure host; the
    nodes hear each other in their fleet states and summaries. A robot whose
    convoy node is killed is then silent altogether (its base's odometry
    stays on the robot): the others avoid it where it was last heard."""
    done, rows = run_faults(tmp_path, '--hosts', '--discovery-server', '--wifi', '--only', 'target-pause',
                            'convoy-node-sigkill')
    assert done.returncode == 0, done.stderr[-3000:]
    row = rows['target-pause']
    assert row['hosts'] is True and row['discovery_server'] is True and row['wifi'] is True
    assert_safe(row)
    # The target's pause was heard and recovered from across the hosts.
    assert any('stale target pose' in stop for stop in row['watchdog_stops'])
    assert row['stopped_at_end'] == [], row
    assert_safe(rows['convoy-node-sigkill'])
