"""Large fleets over a lossy network: the standoff formulation at N = 30 and
100 when each robot hears its neighbours within the sensing radius at the
fleet-state rate and the rest of the fleet only in a low-rate summary
(:mod:`lttconvoy_ros.core.network`), with WiFi-like loss and delay.

Each run: N unicycles drawn uniformly in a square with room for each
outside the target's keep-out (1.6 m apart at least), the target on a
line at 0.06 m/s (the paper's 2D experiment), standoff formulation, long
enough to reach the ring from the farthest start and settle. The same
seeds are run with every robot hearing every other at once
(``network: None``), to compare.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.geometry import random_positions
from ..core.network import NetworkModel
from ..core.params import ConvoyParams, derived_sensing_radius
from ..core.qp.standoff import standoff_radii
from ..core.scenarios import RobotSpec, Scenario, TargetMotion
from ..core.vehicles import reference_offset
from ..core.vocabulary import RobotModel
from .suites import load_suite

# The suite's numbers: experiments/suites/wide.yaml.
_SUITE = load_suite('wide')
TARGET_SPEED = float(_SUITE['target_speed_mps'])   # m/s, along x
SETTLE_S = float(_SUITE['settle_s'])
AREA_PER_ROBOT_M2 = float(_SUITE['area_per_robot_m2'])
WIFI = {name: float(value) for name, value in _SUITE['network'].items()}
"""The network of the range-limited runs (at a 1 Hz summary the centring,
fed half a second late on average, oscillates)."""


@dataclass(frozen=True)
class WideCase:
    robots: int
    network: bool

    @property
    def name(self) -> str:
        how = 'range-limited, lossy' if self.network else 'everyone, at once'
        return f'2D N={self.robots} uni line plain ({how})'

    @property
    def group(self) -> str:
        return self.name


def wide_cases(counts: tuple[int, ...] = tuple(_SUITE['counts'])) -> list[WideCase]:
    return [WideCase(count, network) for count in counts for network in (True, False)]


def _params() -> ConvoyParams:
    params = ConvoyParams(formulation='standoff')
    # Assumption 3 between the bodies of unicycles: R >= r + 2 lookahead + eta2.
    return params.replace(sensing_radius=derived_sensing_radius(params, params.lookahead))


def build_wide(case: WideCase, seed: int) -> Scenario:
    """The scenario of one run (deterministic in ``seed``)."""
    params = _params()
    model = RobotModel.UNICYCLE.value
    rho, keepout = standoff_radii(params, case.robots, reference_offset(model, params.lookahead))
    half_width = _half_width(case.robots, keepout + params.lookahead + 0.1)
    rng = np.random.default_rng(seed)
    positions = random_positions(case.robots, np.zeros(2), half_width, 1.6, seed=int(rng.integers(2**31)),
                                 keepout=keepout + params.lookahead + 0.1)
    headings = rng.uniform(-math.pi, math.pi, case.robots)
    robots = tuple(RobotSpec(f'robot{i + 1}', (float(p[0]), float(p[1])), float(h), model)
                   for i, (p, h) in enumerate(zip(positions, headings, strict=True)))
    network = NetworkModel(range_m=params.sensing_radius, seed=seed, **WIFI) if case.network else None
    return Scenario(name=f'{case.name} seed {seed}', params=params, robots=robots,
                    target=TargetMotion(motion='line', start=(0.0, 0.0), velocity=(TARGET_SPEED, 0.0)),
                    duration_s=wide_duration_s(case), network=network)


def _half_width(count: int, keepout: float) -> float:
    """Of the square the starts are drawn in: AREA_PER_ROBOT_M2 per robot
    outside the target's keep-out (a large fleet's ring, and its keep-out, are wide), m."""
    return math.sqrt(count * AREA_PER_ROBOT_M2 + math.pi * keepout ** 2) / 2


def wide_duration_s(case: WideCase) -> float:
    """One length for every seed of a case (so that its runs go side by
    side): from the box's farthest corner to the ring, 1.5 times over at
    the speed left over the target's, then SETTLE_S."""
    params = _params()
    rho, _ = standoff_radii(params, case.robots, reference_offset(RobotModel.UNICYCLE.value, params.lookahead))
    rho_min = standoff_radii(params, case.robots, reference_offset(RobotModel.UNICYCLE.value, params.lookahead))[1]
    farthest = math.sqrt(2) * _half_width(case.robots, rho_min + params.lookahead + 0.1)
    return round(1.5 * (farthest + rho) / (params.input_limit - TARGET_SPEED) + SETTLE_S)
