import math

import pytest

from lttconvoy_ros.core.errors import ConvoyParamError
from lttconvoy_ros.core.params import PAPER_2D, ConvoyParams, check, check_target_speed, from_mapping, validate


def test_defaults_are_the_paper_2d_experiment():
    p = ConvoyParams()
    assert (p.collision_radius, p.sensing_radius, p.eta1, p.eta2, p.input_limit) == (1.5, 4.0, 2.0, 2.5, 0.2)
    assert p.dimension == 2 and p.lookahead == 0.2
    assert validate(p) is p and check(p).warnings == []


@pytest.mark.parametrize('field,value,needle', [
    ('collision_radius', -1.0, 'collision_radius must be > 0'),
    ('eta1', 0.0, 'eta1 must be > 0'),
    ('input_limit', math.nan, 'input_limit must be finite'),
    ('chi2', math.inf, 'chi2 must be finite'),
    ('slack_weight', 'x', 'slack_weight must be a number'),
    ('dimension', 4, 'dimension must be 2 or 3'),
    ('sensing_radius', 3.0, 'R=3.0 must be >= collision_radius + eta2 = 4.0'),
    ('collision_radius', 5.0, 'must be smaller than sensing_radius'),
    ('estimate_limit_ratio', 1.0, 'estimate_limit_ratio=1.0 must be < 1'),
    ('formulation', 'magic', 'formulation must be one of'),
])
def test_invalid_values_are_refused_with_a_reason(field, value, needle):
    with pytest.raises(ConvoyParamError) as info:
        from_mapping({field: value})
    assert needle in str(info.value)


def test_assumption_message_says_how_to_fix():
    with pytest.raises(ConvoyParamError) as info:
        from_mapping({'sensing_radius': 3.5})
    message = str(info.value)
    assert 'Assumption 3' in message and 'raise R to at least 4.0' in message and 'eta2 to at most 2.0' in message


def test_all_problems_reported_at_once():
    with pytest.raises(ConvoyParamError) as info:
        from_mapping({'eta1': -1.0, 'chi1': 0.0})
    assert len(info.value.problems) == 2


def test_unknown_key_is_an_error_not_a_silent_default():
    with pytest.raises(ConvoyParamError, match="unknown parameter 'zeta'"):
        from_mapping({'zeta': 0.3})


def test_slack_weight_at_most_one_is_a_warning():
    result = check(ConvoyParams(slack_weight=0.5))
    assert result.problems == [] and 'l > 1' in result.warnings[0]


def test_target_speed_must_be_below_zeta():
    assert check_target_speed(PAPER_2D, 0.06) == []
    assert 'cannot keep up' in check_target_speed(PAPER_2D, 0.2)[0]


def test_integers_are_accepted_for_floats():
    assert from_mapping({'sensing_radius': 5, 'dimension': 3.0}).sensing_radius == 5.0
