"""The convoy node's parameter checks (ROS-free functions of its parameter
values): a sensing radius left out is derived as scenario files derive it,
and every value a refusal suggests passes the check it came from."""

import re

import numpy as np
import pytest

from lttconvoy_ros.core.params import derived_sensing_radius
from lttconvoy_ros.core.scenarios import scenario_from_dict
from lttconvoy_ros.nodes.convoy_parameters import (
    NODE_LIMITS,
    SETTINGS_INPUTS,
    declare_parameters,
    limit_problems,
    settings_from_values,
    transport_problems,
)


def _suggested(message: str, phrase: str) -> float:
    return float(re.search(re.escape(phrase) + r' ([-+0-9.e]+)', message).group(1))


@pytest.mark.parametrize('seed', range(30))
def test_a_timeout_the_node_suggests_passes(seed):
    rng = np.random.default_rng(seed)
    period_s = 1.0 / float(rng.uniform(1.0, 200.0))
    limits = {name: 1.0 for name, *_ in NODE_LIMITS}
    limits['odom_timeout_s'] = float(rng.uniform(0.0, 2 * period_s * 0.999))
    message = limit_problems(limits, period_s)[0]
    assert limit_problems({**limits, 'odom_timeout_s': _suggested(message, 'raise it to')}, period_s) == []
    assert limit_problems({**limits, 'odom_timeout_s': _suggested(message, 'e.g.')}, period_s) == []


@pytest.mark.parametrize('seed', range(30))
def test_a_neighbour_timeout_or_fleet_state_rate_the_node_suggests_passes(seed):
    rng = np.random.default_rng(seed)
    rate_hz = float(rng.uniform(1.0, 20.0))
    timeout_s = float(rng.uniform(0.1 / rate_hz, 2 / rate_hz * 0.999))
    message = transport_problems('fleet_state', rate_hz, 50.0, timeout_s)[0]
    assert transport_problems('fleet_state', rate_hz, 50.0, _suggested(message, 'raise it to')) == []
    if 2 / timeout_s <= 50.0:
        faster = _suggested(message, 'raise fleet_state_rate_hz to')
        assert transport_problems('fleet_state', faster, 50.0, timeout_s) == []


class _Declared:
    """Stands in for the node: keeps what declare_parameters declares."""

    def __init__(self) -> None:
        self.values: dict = {}

    def declare_parameter(self, name, value, descriptor=None):
        self.values[name] = value


def _node_values(**changes):
    """The node's parameter values at their declared defaults."""
    declared = _Declared()
    declare_parameters(declared)
    assert set(SETTINGS_INPUTS) <= set(declared.values)
    return {**declared.values, **changes}


def test_the_node_and_a_scenario_file_derive_the_same_sensing_radius():
    """One derivation for both: a unicycle fleet that leaves R out runs
    with the same R in the node as in the simulator."""
    for collision_radius in (1.0, 1.5, 2.2):
        settings, problems = settings_from_values(_node_values(collision_radius=collision_radius), {'collision_radius'},
                                                  'unicycle', {'a': 'unicycle', 'b': 'unicycle', 'c': 'unicycle'})
        assert problems == [] and settings is not None
        scenario = scenario_from_dict({
            'robot_model': 'unicycle', 'params': {'collision_radius': collision_radius},
            'robots': [{'name': 'a', 'position': [0, 0]}, {'name': 'b', 'position': [5, 0]},
                       {'name': 'c', 'position': [0, 5]}]})
        assert settings.params.sensing_radius == scenario.params.sensing_radius
        assert settings.params.sensing_radius == derived_sensing_radius(settings.params, settings.params.lookahead)
