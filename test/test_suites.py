"""The batch's suites are data files, checked when read."""

from __future__ import annotations

import pytest

from lttconvoy_ros.core.errors import ScenarioError
from lttconvoy_ros.experiments import suites
from lttconvoy_ros.experiments.batch import all_cases
from lttconvoy_ros.experiments.generalization import general_cases
from lttconvoy_ros.experiments.wide_fleets import wide_cases


def test_each_suite_file_gives_its_cases():
    benchmark = suites.load_suite('benchmark')
    assert {case.variant for case in all_cases(blocked=True)} == {*benchmark['variants'], benchmark['opt_in_variant']}
    general = suites.load_suite('generalization')
    assert len(general_cases()) == len(general['variants']) * sum(len(v) for v in general['layouts'].values())
    assert [case.robots for case in wide_cases()][::2] == suites.load_suite('wide')['counts']


def test_a_suite_file_with_a_wrong_key_is_refused(monkeypatch):
    suites.load_suite.cache_clear()
    monkeypatch.setitem(suites.SUITE_KEYS, 'wide', suites.SUITE_KEYS['wide'] | {'seeds'})
    try:
        with pytest.raises(ScenarioError, match=r"missing \['seeds'\]"):
            suites.load_suite('wide')
    finally:
        suites.load_suite.cache_clear()
    with pytest.raises(ScenarioError, match='unknown suite'):
        suites.load_suite('everything')
