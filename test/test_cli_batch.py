"""lttconvoy-batch as a user runs it: both suites, the table written into a doc."""

import json
import subprocess
import sys


def run_cli(*args):
    return subprocess.run([sys.executable, '-m', 'lttconvoy_ros.cli.batch', *args], capture_output=True,
                          text=True, timeout=300)


def test_generalization_suite_runs_and_writes_its_table_into_the_doc(tmp_path):
    listed = run_cli('--suite', 'generalization', '--list')
    assert listed.returncode == 0 and len(listed.stdout.split('\n')) >= 21
    assert 'G 3D coplanar breakdown' in listed.stdout
    doc = tmp_path / 'doc.md'
    doc.write_text('# title\n\n<!-- lttconvoy-batch: begin -->\nold\n<!-- lttconvoy-batch: end -->\n\ntail\n')
    done = run_cli('--suite', 'generalization', '--cases', '3D lattice plain', '--seeds', '2',
                   '--formulations', 'standoff', '--workers', '1', '--no-progress', '--out', str(tmp_path / 'out'),
                   '--doc', str(doc))
    assert done.returncode == 0, done.stderr
    results = json.loads((tmp_path / 'out' / 'results.json').read_text())
    assert [run['seed'] for run in results['runs']] == [0, 1]
    assert all('ordering' in run['checks'] and 'overlap' in run['checks'] for run in results['runs'])
    text = doc.read_text()
    assert 'old' not in text and 'G 3D lattice plain | standoff | 2 |' in text and text.endswith('tail\n')
    assert '| G 3D plain | standoff | 2 |' in text  # the by-group row of that case


def test_the_group_table_sums_every_fleet_of_a_group():
    from lttconvoy_ros.experiments.batch_table import group_table

    def record(case, success, **failed):
        return {'case': case, 'formulation': 'standoff', 'success': success,
                'checks': {'error': True, 'ordering': True, **{k: False for k in failed}}}
    records = [record('2D N=3 SI circle obstacles', True), record('2D N=7 uni circle obstacles', False, ordering=1),
               record('2D N=4 uni circle obstacles', False, ordering=1, error=1),
               record('2D N=3 uni+1car line plain', True), record('2D N=5 uni+2car line plain arena', False, hull=1)]
    lines = group_table(records).splitlines()
    assert '| 2D circle obstacles | standoff | 3 | 33.3 % | ordering 2, error 1 |' in lines
    assert '| mixed fleets (1-2 Hunters) | standoff | 2 | 50.0 % | hull 1 |' in lines
    assert len(lines) == 4


def test_a_doc_without_markers_is_refused_in_one_line(tmp_path):
    doc = tmp_path / 'doc.md'
    doc.write_text('no markers\n')
    done = run_cli('--suite', 'generalization', '--cases', '3D lattice plain', '--seeds', '1',
                   '--formulations', 'standoff', '--workers', '1', '--no-progress', '--out', str(tmp_path / 'out'),
                   '--doc', str(doc))
    assert done.returncode == 2 and 'Traceback' not in done.stderr and 'lttconvoy-batch: begin' in done.stderr


def test_the_wide_suite_lists_both_sizes_both_networks_and_is_the_standoff_formulations_only():
    listed = run_cli('--suite', 'wide', '--list')
    assert listed.returncode == 0
    assert listed.stdout.split('\n')[:4] == ['2D N=30 uni line plain (range-limited, lossy)',
                                             '2D N=30 uni line plain (everyone, at once)',
                                             '2D N=100 uni line plain (range-limited, lossy)',
                                             '2D N=100 uni line plain (everyone, at once)']
    refused = run_cli('--suite', 'wide', '--seeds', '1', '--formulations', 'faithful')
    assert refused.returncode == 2 and '--formulations standoff' in refused.stderr


def test_a_standoff_suite_runs_the_standoff_formulation_when_none_is_given(tmp_path):
    done = run_cli('--suite', 'paper_fleet', '--cases', 'N=3 cars standing', '--seeds', '1', '--workers', '1',
                   '--no-progress', '--out', str(tmp_path))
    assert done.returncode == 0, done.stderr
    assert '1 runs (1 cases x 1 seeds x 1 formulations)' in done.stdout and '| standoff |' in done.stdout
