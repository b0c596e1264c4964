"""The start-heading probe of the paper's fleet: its variants, its verdicts and its table."""

import math

import pytest

from benchmarks.start_headings import heading_variants, main, markdown, offline, verdict
from lttconvoy_ros.core.scenarios import load_builtin, with_overrides
from lttconvoy_ros.core.vocabulary import RobotModel


def test_every_car_gets_each_heading_and_nothing_else_changes():
    scenario = load_builtin('paper_2d_case1')
    variants = heading_variants(scenario, 8)
    assert [round(math.degrees(h)) for h, _ in variants] == [-180, -135, -90, -45, 0, 45, 90, 135]
    names = set()
    for heading, variant in variants:
        names.add(variant.name)
        for before, after in zip(scenario.robots, variant.robots, strict=True):
            assert after.position == before.position and after.model == before.model
            expected = heading if before.model == RobotModel.CAR_LIKE else before.heading
            assert after.heading == pytest.approx(expected)
        assert variant.target == scenario.target and variant.arena == scenario.arena
        assert variant.duration_s == scenario.duration_s
    assert len(names) == 8


def test_a_fleet_without_a_car_or_no_headings_is_refused():
    with pytest.raises(ValueError, match='no car-like robot'):
        heading_variants(load_builtin('demo_2d'), 8)
    with pytest.raises(ValueError, match='at least 1'):
        heading_variants(load_builtin('paper_2d_case1'), 0)


def test_an_offline_run_is_judged_by_the_packages_checks():
    _, scenario = heading_variants(with_overrides(load_builtin('paper_2d_case2'), duration_s=6.0,
                                                  formulation='standoff'), 4)[0]
    row = offline(scenario)
    assert set(row) == {'passed', 'failed', 'final_error_m', 'relative_speed_mps', 'min_bodies_m', 'min_target_m'}
    assert row['min_bodies_m'] > 1.4   # r = 1.5 m, the starts apart
    # 6 s is shorter than Objective 2's 8 s steady window: the verdict says which check failed.
    assert not row['passed'] and 'O2' in row['failed']


def test_the_table_counts_passes_per_side_and_a_node_that_did_not_end_cleanly_fails():
    metrics = {'passed': True, 'objectives': {'objective_2_flexible_ordering': {'passed': True}},
               'final_error_norm_m': 0.01, 'max_relative_speed_mps': 0.001, 'min_inter_robot_distance_m': 1.9,
               'min_target_distance_m': 1.0}
    good = verdict(metrics)
    bad = {**good, 'clean_end': False}
    rows = [{'case': 'a', 'heading_deg': 0.0, 'offline': good, 'dds': bad},
            {'case': 'a', 'heading_deg': 90.0, 'offline': good, 'dds': None}]
    table = markdown(rows, 12.0)
    assert 'offline 2/2 passed every check, over DDS 0/1' in table
    assert 'a node did not end cleanly' in table and 'not run' in table


def test_the_table_is_written_between_the_doc_lines_and_a_doc_without_them_is_refused_first(tmp_path):
    from lttconvoy_ros.core.errors import ConvoyError
    doc = tmp_path / 'doc.md'
    doc.write_text('head\n<!-- start_headings: begin -->\nold\n<!-- start_headings: end -->\ntail\n')
    main(['--offline-only', '--headings', '1', '--cases', 'paper_2d_case2', '--out', str(tmp_path / 'out'),
          '--doc', str(doc)])
    text = doc.read_text()
    assert text.startswith('head\n<!-- start_headings: begin -->\n1 start headings in ') and 'old' not in text
    assert '| paper_2d_case2 | -180 |' in text and text.endswith('|\n<!-- start_headings: end -->\ntail\n')
    assert (tmp_path / 'out' / 'start_headings.json').exists()
    (tmp_path / 'bare.md').write_text('no markers')
    with pytest.raises(ConvoyError, match='no "<!-- start_headings: begin -->"'):
        main(['--offline-only', '--out', str(tmp_path / 'never'), '--doc', str(tmp_path / 'bare.md')])
    assert not (tmp_path / 'never').exists()   # refused before any run
