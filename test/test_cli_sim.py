"""lttconvoy-sim as a user runs it."""

import json
import subprocess
import sys

import numpy as np


def run_cli(*args):
    return subprocess.run([sys.executable, '-m', 'lttconvoy_ros.cli.sim', *args], capture_output=True,
                          text=True, timeout=120)


def test_cli_json_summary_and_errors(tmp_path):
    done = run_cli('--scenario', 'paper_2d_case2', '--duration', '5', '--json', '--no-progress')
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert summary['qp']['steps'] == 3 * 101 and summary['metrics']['max_input_inf_norm_mps'] <= 0.2 + 1e-9
    assert set(summary['metrics']['objectives']) >= {'objective_1_convex_hull_convoying',
                                                      'objective_2_flexible_ordering',
                                                      'objective_3_collision_overlap_avoidance'}
    unknown = run_cli('--scenario', 'nope')
    assert unknown.returncode == 2 and 'built-in scenarios' in unknown.stderr and 'Traceback' not in unknown.stderr
    out = tmp_path / 'rec'
    assert run_cli('--scenario', 'paper_2d_case1', '--duration', '1', '--out', str(out)).returncode == 0
    again = run_cli('--scenario', 'paper_2d_case1', '--duration', '1', '--out', str(out))
    assert again.returncode == 2 and '--overwrite' in again.stderr
    assert 'paper_3d_obstacles' in run_cli('--list').stdout


def test_bad_scenario_files_and_arguments_give_one_line_and_exit_2(tmp_path):
    fleet = ('robots: [{name: a, position: [0, -3]}, {name: b, position: [3, 0]}, {name: c, position: [-3, 2]}]\n'
             'target: {motion: line, start: [0, 0], velocity: [0.05, 0]}\n')
    files = {
        'breakdowns as a mapping': fleet + 'breakdowns: {robot: a, time_s: 1.0}\n',
        'every robot broken': fleet + 'breakdowns: [{robot: a, time_s: 1}, {robot: b, time_s: 1}, '
                                      '{robot: c, time_s: 1}]\n',
        'misspelt target key': fleet.replace('velocity', 'vel'),
        'two robots in one place': fleet.replace('[3, 0]', '[0, -3]'),
        'not a mapping': '- just\n- a list\n',
    }
    for what, text in files.items():
        path = tmp_path / f'{len(what)}.yaml'
        path.write_text(text)
        done = run_cli('--scenario-file', str(path), '--duration', '1', '--no-progress')
        assert done.returncode == 2 and 'Traceback' not in done.stderr, (what, done.stderr)
        assert len(done.stderr.strip().splitlines()) == 1, (what, done.stderr)
    for args in (['--duration', '-5'], ['--duration', 'nan'], ['--seed', '-1', '--scenario', 'random_2d_n3']):
        done = run_cli('--scenario', 'demo_2d', *args, '--no-progress') if '--scenario' not in args else \
            run_cli(*args, '--no-progress')
        assert done.returncode == 2 and 'Traceback' not in done.stderr, (args, done.stderr)


def test_the_faithful_formulation_with_obstacles_is_warned_about():
    faithful = run_cli('--scenario', 'paper_3d_obstacles', '--duration', '0.1', '--no-progress',
                       '--formulation', 'faithful')
    standoff = run_cli('--scenario', 'paper_3d_obstacles', '--duration', '0.1', '--no-progress')  # the default
    assert faithful.returncode == standoff.returncode == 0, faithful.stderr + standoff.stderr
    assert 'warning: formulation faithful with 2 obstacle(s)' in faithful.stderr
    assert 'obstacle' not in standoff.stderr


def test_a_target_replayed_from_another_tools_recording(tmp_path):
    """--target-recording: the scenario's target replaced by a tag's pose
    stream (rosbags' writer), moved to the scenario's target start."""
    from tag_bags import TAG, write_pose_bag
    write_pose_bag(tmp_path / 'tag', 'SQLITE3', TAG)
    out = tmp_path / 'run'
    done = run_cli('--scenario', 'demo_2d', '--target-recording', str(tmp_path / 'tag'), '--target-topic', '/tag/pose',
                   '--target-start', '45', '--duration', '20', '--json', '--no-progress', '--out', str(out))
    assert done.returncode == 0, done.stderr
    from lttconvoy_ros.analysis.replay import load_run
    replayed = load_run(out).scenario.target
    assert replayed.motion == 'recorded' and replayed.times_s[0] == 0.0
    turned = np.array(replayed.position(10.0)) - np.array(replayed.position(0.0))
    assert turned[0] > 0.015 and turned[1] > 0.015   # 45 s in: east, then north from 50 s on
    missing = run_cli('--scenario', 'demo_2d', '--target-recording', str(tmp_path / 'tag'))
    assert missing.returncode == 2 and '--target-topic' in missing.stderr and 'Traceback' not in missing.stderr
    wrong = run_cli('--scenario', 'demo_2d', '--target-recording', str(tmp_path / 'tag'), '--target-topic', '/x')
    assert wrong.returncode == 2 and 'no topic /x' in wrong.stderr
