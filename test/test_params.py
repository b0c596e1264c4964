import math
import re

import numpy as np
import pytest

from lttconvoy_ros.core.errors import ConvoyParamError
from lttconvoy_ros.core.params import (
    PAPER_2D,
    ConvoyParams,
    body_problems,
    check,
    check_target_speed,
    derived_sensing_radius,
    from_mapping,
    validate,
)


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
    ('sensing_radius', 3.0, 'R=3.0 must be >= collision_radius + eta2 = 4 '),
    ('estimate_limit_ratio', 1.0, 'estimate_limit_ratio=1.0 must be < 1'),
    ('formulation', 'magic', 'formulation must be one of'),
])
def test_invalid_values_are_refused_with_a_reason(field, value, needle):
    with pytest.raises(ConvoyParamError) as info:
        from_mapping({field: value})
    assert needle in str(info.value)


def test_a_collision_radius_beyond_the_sensing_radius_is_refused():
    with pytest.raises(ConvoyParamError, match='must be smaller than sensing_radius'):
        from_mapping({'collision_radius': 5.0, 'sensing_radius': 4.0})


def test_assumption_message_says_how_to_fix():
    with pytest.raises(ConvoyParamError) as info:
        from_mapping({'sensing_radius': 3.5})
    message = str(info.value)
    assert 'Assumption 3' in message and 'raise R to at least 4 ' in message and 'eta2 to at most 2' in message


def _suggested(message: str, phrase: str) -> float:
    return float(re.search(re.escape(phrase) + r' ([-+0-9.e]+)', message).group(1))


@pytest.mark.parametrize('seed', range(40))
def test_a_suggested_fix_is_a_value_that_passes(seed):
    """The values an error message suggests are rounded towards passing:
    'raise R to 5.733' for a least R of 5.7333 would be refused again."""
    rng = np.random.default_rng(seed)
    r, eta2, lookahead = (float(x) for x in rng.uniform([0.3, 0.5, 0.05], [3.0, 4.0, 0.6]))
    least = r + 2 * lookahead + eta2
    given = {'collision_radius': r, 'eta2': eta2, 'lookahead': lookahead}
    low = float(rng.uniform(r + eta2, least))                       # passes the point check, not the bodies'
    message = body_problems(from_mapping({**given, 'sensing_radius': low}), lookahead)[0]
    assert body_problems(from_mapping({**given, 'sensing_radius': _suggested(message, 'raise R to')}),
                         lookahead) == []
    assert body_problems(from_mapping({**given, 'sensing_radius': low, 'eta2': _suggested(message, 'eta2 to')}),
                         lookahead) == []
    lower = float(rng.uniform(r + 0.01, r + eta2 - 1e-3))             # fails Assumption 3 itself
    with pytest.raises(ConvoyParamError) as info:
        from_mapping({**given, 'sensing_radius': lower})
    message = str(info.value)
    from_mapping({**given, 'sensing_radius': _suggested(message, 'raise R to at least')})
    from_mapping({**given, 'sensing_radius': lower, 'eta2': _suggested(message, 'eta2 to at most')})


def test_a_sensing_radius_left_out_is_derived_for_the_bodies_and_one_given_is_kept():
    assert from_mapping({}).sensing_radius == 4.0                      # points: the paper's R
    assert from_mapping({}, body_offset=0.2).sensing_radius == pytest.approx(4.4)
    assert from_mapping({'collision_radius': 2.0}, body_offset=0.2).sensing_radius == pytest.approx(4.9)
    assert from_mapping({'collision_radius': 2.0}).sensing_radius == pytest.approx(4.5)   # r + eta2 > 4
    assert from_mapping({'sensing_radius': 4.0}, body_offset=0.2).sensing_radius == 4.0  # checked, never changed
    assert from_mapping({}, body_offset=0.2).sensing_radius == derived_sensing_radius(ConvoyParams(), 0.2)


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
