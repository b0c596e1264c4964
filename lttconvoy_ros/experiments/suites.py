"""The batch's suites as data: which cases each suite runs, and the numbers
that shape them, in ``experiments/suites/<name>.yaml`` (installed with the
package). A suite file with a key missing or unknown is refused in one
sentence: a typo must not silently shrink a study."""

from __future__ import annotations

from functools import lru_cache
from importlib import resources
from typing import Any

import yaml

from ..core.errors import ScenarioError

SUITE_KEYS = {
    'benchmark': {'variants', 'opt_in_variant', 'families', 'mixed'},
    'generalization': {'layouts', 'variants', 'settle_s', 'pass_cap_s'},
    'wide': {'counts', 'target_speed_mps', 'settle_s', 'area_per_robot_m2', 'network'},
    'depot': {'robots', 'cars', 'layouts', 'headings', 'targets', 'gap_m', 'target_distance_m', 'target_speed_mps',
              'settle_s'},
    'paper_fleet': {'fleets', 'targets', 'speed_mps', 'circle_room_m', 'start_distance_m', 'start_box_m',
                    'spacing_extra_m', 'breakdown_s', 'post_s', 'post_radius_m', 'wall_room_m', 'wall_margin_m',
                    'settle_s'},
    'target_paths': {'paths', 'fleets', 'speed_mps', 'leg_m', 'start_distance_m', 'stop_s', 'settle_s',
                     'settled_window_s'},
}
"""Each suite's keys."""


@lru_cache(maxsize=None)
def load_suite(name: str) -> dict[str, Any]:
    """The suite file ``name`` (one of SUITE_KEYS), checked."""
    if name not in SUITE_KEYS:
        raise ScenarioError(f'unknown suite {name!r}: one of {", ".join(SUITE_KEYS)}')
    text = resources.files(__package__).joinpath('suites', f'{name}.yaml').read_text()
    data = yaml.safe_load(text)
    if not isinstance(data, dict):
        raise ScenarioError(f'suite {name}: expected a mapping of {sorted(SUITE_KEYS[name])}')
    missing, unknown = SUITE_KEYS[name] - set(data), set(data) - SUITE_KEYS[name]
    if missing or unknown:
        raise ScenarioError(f'suite {name}: missing {sorted(missing)}, unknown {sorted(unknown)}; '
                            f'the keys are {sorted(SUITE_KEYS[name])}')
    return data
