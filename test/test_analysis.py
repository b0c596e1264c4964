"""Bag-replay analysis on recordings with known answers (written here), a
truncated one, bad inputs, and the round trip from the simulator."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from lttconvoy_ros.analysis.replay import evaluate_run, load_run, safety_events
from lttconvoy_ros.analysis.report import analyze
from lttconvoy_ros.core.geometry import Arena
from lttconvoy_ros.core.scenarios import load_builtin
from lttconvoy_ros.core.simulator import simulate
from lttconvoy_ros.recording import bag
from lttconvoy_ros.recording import schema as topics
from lttconvoy_ros.recording.sim_writer import write_sim_recording

NS = 1_000_000_000
START = 100 * NS
BIN = Path(sys.executable).parent

# Robots (holonomic, 2D) in an equilateral triangle of side 2 m around the
# origin; the target sits 0.1 m off the centroid; robot2 moves in to 1.4 m of
# robot1 between t = 4 s and t = 6 s; robot3 is silent for 2 s from t = 7 s.
SIDE = 2.0
CORNERS = np.array([[SIDE / math.sqrt(3) * math.cos(a), SIDE / math.sqrt(3) * math.sin(a)]
                    for a in (math.pi / 2, math.pi / 2 + 2 * math.pi / 3, math.pi / 2 + 4 * math.pi / 3)])
TARGET = np.array([0.1, 0.0])


def robot_position(i: int, t: float) -> np.ndarray:
    p = CORNERS[i].copy()
    if i == 1 and 4.0 <= t < 6.0:
        p = CORNERS[0] + (CORNERS[1] - CORNERS[0]) * (1.4 / SIDE)
    return p


def write_known(path: Path, shuffle: bool = False, scenario: bool = True, extra_string: bool = False) -> Path:
    writer = bag.BagWriter(path)
    if scenario:
        base = load_builtin('demo_2d')
        writer.set_scenario(replace(base, robots=tuple(replace(r, model='holonomic') for r in base.robots)))
    entries = []
    for k in range(201):  # 10 s at 20 Hz
        t = k * 0.05
        stamp = START + int(round(t * NS))
        entries.append((topics.TARGET_POSE_TOPIC, topics.POSE_STAMPED, stamp, bag.pose_stamped(stamp, 'map', TARGET)))
        for i, name in enumerate(['robot1', 'robot2', 'robot3']):
            if name == 'robot3' and 7.0 <= t < 9.0:
                continue
            entries.append((topics.odom_topic(name), topics.ODOMETRY, stamp,
                            bag.odometry(stamp, 'map', name, robot_position(i, t), 0.0, [0, 0, 0], 0.0)))
            u = [0.25, 0.0] if (name == 'robot1' and k == 50) else [0.01, 0.0]
            entries.append((topics.desired_velocity_topic(name), topics.VECTOR3_STAMPED, stamp,
                            bag.vector3_stamped(stamp, 'map', u)))
        fallback = k in (10, 20)
        statuses = [(1 if fallback else 0, topics.DIAGNOSTIC_PREFIX + 'robot2', 'QP fallback' if fallback else 'ok',
                     'robot2', {'fallback': 'true' if fallback else 'false', 'slack': '0.5'})]
        if 7.0 <= t < 9.0:
            statuses.append((1, topics.DIAGNOSTIC_PREFIX + 'robot3', 'stopped: stale own odometry', 'robot3',
                             {topics.DiagnosticKey.STATE: topics.NodeState.STALE_ODOMETRY.value}))
        entries.append((topics.DIAGNOSTICS_TOPIC, topics.DIAGNOSTIC_ARRAY, stamp,
                        bag.diagnostic_array(stamp, statuses)))
    if shuffle:
        order = np.random.default_rng(0).permutation(len(entries))
        entries = [entries[i] for i in order]
    for topic, msgtype, stamp, message in entries:
        writer.write(topic, msgtype, START + 1000 if shuffle else stamp, message)  # arrival order != stamps
    if extra_string:
        string = bag.TYPESTORE.types['std_msgs/msg/String'](data='hello')
        writer.write('/chatter', 'std_msgs/msg/String', START, string)
    writer.close()
    return path


@pytest.fixture(scope='module')
def known(tmp_path_factory):
    return write_known(tmp_path_factory.mktemp('known') / 'run')


def test_known_answers(known):
    run = load_run(known)
    assert run.robots == ['robot1', 'robot2', 'robot3'] and run.scenario_source == 'stored in the recording'
    evaluation = evaluate_run(run)
    assert evaluation.final_error_norm == pytest.approx(0.1, abs=1e-9)  # centroid at 0, target at 0.1
    assert evaluation.min_inter_robot_distance == pytest.approx(1.4, abs=1e-9)
    assert evaluation.min_inter_robot_pair == (0, 1)
    assert evaluation.max_input_inf_norm == pytest.approx(0.25)
    assert not evaluation.objectives['input_bound'].passed
    assert not evaluation.objectives['objective_3_collision_overlap_avoidance'].passed
    # Nearest facet: the right edge, whose normal is 30 degrees above +x.
    expected_margin = SIDE / (2 * math.sqrt(3)) - 0.1 * math.cos(math.pi / 6)
    assert evaluation.final_hull_margin == pytest.approx(expected_margin, abs=1e-9)
    events = safety_events(run, evaluation.tolerances.collision_tolerance_m)
    assert len(events) == 1 and events[0]['robots'] == ['robot1', 'robot2']
    assert events[0]['start_s'] == pytest.approx(4.0) and events[0]['end_s'] == pytest.approx(5.95)
    assert len(run.fallbacks) == 2 and run.fallbacks[0]['time_s'] == pytest.approx(0.5)
    assert run.watchdog_stops == [{'robot': 'robot3', 'reason': 'stopped: stale own odometry',
                                   'start_s': pytest.approx(7.0), 'end_s': pytest.approx(8.95)}]
    gaps = [g for g in run.gaps if g['source'] == 'robot3']
    assert len(gaps) == 1 and gaps[0]['start_s'] == pytest.approx(6.95) and gaps[0]['duration_s'] == pytest.approx(2.05)


def test_messages_are_ordered_by_header_stamp_not_arrival(known, tmp_path):
    shuffled = load_run(write_known(tmp_path / 'shuffled', shuffle=True))
    reference = load_run(known)
    assert np.array_equal(shuffled.points, reference.points)
    assert np.array_equal(shuffled.target, reference.target)


def test_report_files_and_figures(known, tmp_path):
    report = analyze(load_run(known), tmp_path / 'out')
    for name in ('report.md', 'report.json', 'trajectories.png', 'convoy_error.png', 'distances.png',
                 'ordering_distances.png', 'inputs.png'):
        assert (tmp_path / 'out' / name).stat().st_size > 500, name
    stored = json.loads((tmp_path / 'out' / 'report.json').read_text())
    assert stored['metrics']['objectives']['input_bound']['passed'] is False
    assert stored['safety_events'][0]['min_distance_m'] == pytest.approx(1.4)
    markdown = (tmp_path / 'out' / 'report.md').read_text()
    assert '| input_bound | FAIL |' in markdown and 'robot1 & robot2' in markdown
    assert report['fallbacks']['count'] == 2


def test_truncated_recording_reads_what_can_be_read(tmp_path):
    # Long enough for several of the writer's 1 MiB chunks.
    result = simulate(load_builtin('paper_2d_case2'))
    full = write_sim_recording(result, tmp_path / 'full')
    truncated = tmp_path / 'cut'
    truncated.mkdir()
    data = (full / 'full.mcap').read_bytes()
    assert len(data) > 3 * 2**20
    # A killed recorder leaves no metadata.yaml and no summary at the end.
    (truncated / 'cut.mcap').write_bytes(data[:int(len(data) * 0.6)])
    run = load_run(truncated, scenario=load_builtin('paper_2d_case2'))
    assert run.truncated
    assert any('truncated' in note for note in run.notes) and any('metadata.yaml' in note for note in run.notes)
    # Everything before the cut's last complete chunk is there, and agrees with the full run.
    assert 20.0 < run.times[-1] < 0.6 * 60.0
    reference = load_run(full)
    k = len(run.times)
    assert np.allclose(run.points, reference.points[:k], atol=1e-12)
    done = subprocess.run([str(BIN / 'lttconvoy-analyze'), str(truncated), '--scenario', 'paper_2d_case2',
                           '--out', str(tmp_path / 'a')], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert 'truncated' in done.stdout


def test_bare_mcap_and_unknown_types(tmp_path):
    path = write_known(tmp_path / 'extra', extra_string=True)
    run = load_run(path / 'extra.mcap')
    assert any('ignored /chatter (std_msgs/msg/String)' in note for note in run.notes)
    assert run.scenario_source.startswith('defaults')  # a bare .mcap has no metadata.yaml


def run_cli(*args):
    return subprocess.run([str(BIN / 'lttconvoy-analyze'), *args], capture_output=True, text=True, timeout=120)


def test_bad_inputs_exit_non_zero_with_a_message(tmp_path):
    missing = run_cli(str(tmp_path / 'nope'))
    assert missing.returncode == 2 and 'no such file' in missing.stderr
    empty = tmp_path / 'empty'
    empty.mkdir()
    no_mcap = run_cli(str(empty))
    assert no_mcap.returncode == 2 and 'no .mcap file' in no_mcap.stderr
    garbage = tmp_path / 'garbage.mcap'
    garbage.write_bytes(b'not an mcap file at all' * 10)
    bad = run_cli(str(garbage))
    assert bad.returncode == 2
    no_odom = tmp_path / 'no_odom'
    with bag.BagWriter(no_odom) as writer:
        writer.write(topics.TARGET_POSE_TOPIC, topics.POSE_STAMPED, START, bag.pose_stamped(START, 'map', [0, 0]))
    lacking = run_cli(str(no_odom))
    assert lacking.returncode == 2 and 'no nav_msgs/Odometry' in lacking.stderr
    for done in (missing, no_mcap, bad, lacking):
        assert 'Traceback' not in done.stderr


def test_round_trip_from_the_simulator_agrees_with_the_simulator(tmp_path):
    result = simulate(replace(load_builtin('paper_3d_breakdown_46'), duration_s=6.0))
    path = write_sim_recording(result, tmp_path / 'sim')
    direct = result.evaluate()
    replayed = evaluate_run(load_run(path))
    assert replayed.final_error == pytest.approx(direct.final_error, abs=1e-9)
    assert replayed.min_inter_robot_distance == pytest.approx(direct.min_inter_robot_distance, abs=1e-9)
    assert replayed.max_input_inf_norm == pytest.approx(direct.max_input_inf_norm, abs=1e-12)
    assert replayed.final_ordering == direct.final_ordering
    assert {k: o.passed for k, o in replayed.objectives.items()} == {k: o.passed for k, o in direct.objectives.items()}


def test_compare_two_recordings(known, tmp_path):
    other = write_known(tmp_path / 'other', shuffle=True)
    done = run_cli('--compare', str(known), str(other), '--out', str(tmp_path / 'cmp'), '--json')
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert [r['metrics']['final_error_norm_m'] for r in summary['reports']] == pytest.approx([0.1, 0.1])
    assert (tmp_path / 'cmp' / 'compare.md').read_text().count('FAIL') >= 2
    assert (tmp_path / 'cmp' / 'compare.png').exists()


def test_a_body_beyond_the_walls_is_a_left_the_arena_event(known):
    """The known recording replayed with walls that robot1's path crosses."""
    run = load_run(known)
    # The wall 0.2 m below robot1's highest point, above every other robot's.
    top = float(run.centres[:, 0, 1].max())
    assert float(run.centres[:, 1:, 1].max()) < top - 0.2
    walls = Arena(((-10.0, -10.0), (10.0, -10.0), (10.0, top - 0.2), (-10.0, top - 0.2)), margin=0.0)
    run = replace(run, scenario=replace(run.scenario, arena=walls))
    events = [e for e in safety_events(run, 0.015) if e['what'] == 'left the arena']
    assert [e['robots'] for e in events] == [['robot1']]
    assert events[0]['min_distance_m'] == pytest.approx(-0.2, abs=1e-9)
    objective = evaluate_run(run).objectives['arena']
    assert not objective.passed and objective.value['left'][0]['robot'] == 0


def test_a_directory_of_per_robot_recordings_reads_as_the_one_recording_they_split(known, tmp_path):
    """One recorder per robot of its own topics and one of the rest, side by side."""
    from rosbags.rosbag2 import Reader

    fleet = tmp_path / 'fleet'
    writers = {}
    with Reader(known) as reader:
        for connection, log_ns, raw in reader.messages():
            robot = connection.topic.split('/')[1]
            part = robot if robot.startswith('robot') else 'base'
            if part not in writers:
                writers[part] = bag.BagWriter(fleet / part)
                if part == 'base':
                    writers[part].set_scenario(load_run(known).scenario)
            writers[part].write_cdr(connection.topic, connection.msgtype, log_ns, raw)
    for writer in writers.values():
        writer.close()
    assert sorted(p.name for p in fleet.iterdir()) == ['base', 'robot1', 'robot2', 'robot3']
    whole, split = evaluate_run(load_run(known)), evaluate_run(load_run(fleet))
    assert load_run(fleet).scenario_source == 'stored in the recording'
    assert split.final_error_norm == whole.final_error_norm
    assert split.min_inter_robot_distance == whole.min_inter_robot_distance
    assert split.max_input_inf_norm == whole.max_input_inf_norm
    assert {name: o.passed for name, o in split.objectives.items()} == \
        {name: o.passed for name, o in whole.objectives.items()}


def split_by_robot(source: Path, folder: Path, shift_ns: int, started_s: float) -> list[Path]:
    """``source`` as a fleet records it: one recording per robot and the
    base station's, named as the recorders name them (label and start
    time), its log times shifted by ``shift_ns``."""
    from rosbags.rosbag2 import Reader

    writers: dict[str, bag.BagWriter] = {}
    with Reader(source) as reader:
        for connection, log_ns, raw in reader.messages():
            robot = connection.topic.split('/')[1]
            label = robot if robot.startswith('robot') else 'base'
            if label not in writers:
                writers[label] = bag.BagWriter(bag.stamped_output(folder, label, started_s))
                if label == 'base':
                    writers[label].set_scenario(load_run(source).scenario)
            writers[label].write_cdr(connection.topic, connection.msgtype, log_ns + shift_ns, raw)
    for writer in writers.values():
        writer.close()
    return [writer.path for writer in writers.values()]


def test_a_directory_of_several_runs_reads_the_latest_or_the_one_asked_for(known, tmp_path):
    """Each launch records to a new time-stamped directory: two runs side by
    side (an hour apart; in the same clock second, so the names get _2), one
    of the later run's recordings never finalized. The runs are told apart
    by their times; the latest is read unless another is asked for."""
    from lttconvoy_ros.recording.reader import read_recording, recording_runs

    fleet = tmp_path / 'fleet'
    earlier = split_by_robot(known, fleet, 0, 1_700_000_000.0)
    later = split_by_robot(known, fleet, 3600 * NS, 1_700_000_000.0)
    assert all(p.name.endswith('_2') for p in later) and not any(p.name.endswith('_2') for p in earlier)
    (later[-1] / 'metadata.yaml').unlink()  # a recorder killed: its span comes from its messages
    assert [sorted(run) for run in recording_runs(sorted(fleet.iterdir()))] == [sorted(earlier), sorted(later)]
    latest = read_recording(fleet)
    assert {entry.topic_source for entry in latest.topics.values()} == {p.name for p in later}
    assert any('2 runs in this directory' in note for note in latest.notes)
    first = read_recording(fleet, run=1)
    assert {entry.topic_source for entry in first.topics.values()} == {p.name for p in earlier}
    whole, split = evaluate_run(load_run(known)), evaluate_run(load_run(fleet))
    assert split.final_error_norm == whole.final_error_norm
    assert {name: o.passed for name, o in split.objectives.items()} == \
        {name: o.passed for name, o in whole.objectives.items()}
    done = subprocess.run([str(BIN / 'lttconvoy-analyze'), str(fleet), '--run', '3'], capture_output=True, text=True)
    assert done.returncode != 0 and '--run must be 1..2' in done.stderr and 'Traceback' not in done.stderr
    done = subprocess.run([str(BIN / 'lttconvoy-analyze'), str(fleet), '--run', '1'], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / 'fleet_analysis_run1' / 'report.md').exists()
