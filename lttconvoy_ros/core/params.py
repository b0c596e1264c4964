"""The one validated parameter set of the convoy controller.

Symbols follow the paper (eq. ``constrain_convoying_problem``):

====================  ========  =====================================================
field                 paper     meaning (unit)
====================  ========  =====================================================
collision_radius      r         minimum inter-robot distance the CBF keeps (m)
sensing_radius        R         neighbours farther than this are ignored (m)
eta1                  eta_1     target-approach gain, gamma_1(phi) = eta_1 phi (1/s)
eta2                  eta_2     collision gain, gamma_2(phi) = 2 zeta phi / eta_2 (m)
input_limit           zeta      box limit on every velocity component, |u|_inf (m/s)
slack_weight          l         weight of the slack delta^2 in the cost (-), > 1
chi1, chi2            chi_1/2   target-velocity estimator gains (1/s)
lookahead             l (NID)   near-identity diffeomorphism look-ahead distance (m)
dimension             n         2 (ground robots) or 3 (aerial robots)
control_rate_hz                 rate of the control step (Hz)
====================  ========  =====================================================

Defaults are the paper's 2D experiment (Section 4.1). :func:`validate` checks
every value and the paper's assumptions and raises :class:`ConvoyParamError`
with one line per problem saying what to change.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Mapping

from .errors import ConvoyParamError

FORMULATIONS = ('faithful', 'standoff')
QP_SOLVERS = ('daqp', 'osqp')


@dataclass(frozen=True)
class ConvoyParams:
    """Controller parameters; see the module docstring for symbols and units."""

    collision_radius: float = 1.5
    """r: collision radius, metres."""
    sensing_radius: float = 4.0
    """R: sensing radius, metres; must satisfy R >= r + eta2 (Assumption 3)."""
    eta1: float = 2.0
    """eta_1: target-approach class-K gain, 1/s."""
    eta2: float = 2.5
    """eta_2: collision class-K scale, metres."""
    input_limit: float = 0.2
    """zeta: |u_i|_inf <= zeta, metres per second."""
    slack_weight: float = 2.0
    """l: weight of delta^2 in the QP cost; the paper asks for l > 1."""
    chi1: float = 2.0
    """chi_1: estimator gain, 1/s."""
    chi2: float = 1.0
    """chi_2: estimator gain, 1/s."""
    lookahead: float = 0.2
    """Near-identity diffeomorphism look-ahead distance, metres (paper: 0.2)."""
    dimension: int = 2
    """n: 2 or 3."""
    control_rate_hz: float = 20.0
    """Control step rate, Hz."""
    estimate_limit_ratio: float = 0.95
    """The velocity estimate is clamped to this fraction of zeta (Assumption 2
    asks |v_hat|_inf < zeta strictly)."""
    formulation: str = 'faithful'
    """QP formulation: 'faithful' is the paper's eq. constrain_convoying_problem;
    'standoff' the improved one (README, "Beyond the paper")."""
    standoff_radius: float = 0.0
    """standoff: rho, the sphere the robots are attracted to (m); 0 = derived from N and r."""
    keepout_radius: float = 0.0
    """standoff: rho_min, hard minimum robot-target distance (m); 0 = rho / 2."""
    centring_gain: float = 4.0
    """standoff: k, gain of the centring term v_hat - k (centroid - target) (1/s)."""
    spreading_gain: float = 0.3
    """standoff: k_s, the push away from neighbours inside R, as a fraction of zeta (-)."""
    qp_solver: str = 'daqp'
    """The QP solver: 'daqp' (dense exact active set, default: README "Performance") or
    'osqp' (ADMM, warm-started, every answer certified by an exact active-set solve)."""

    @property
    def control_period_s(self) -> float:
        """Control period, seconds."""
        return 1.0 / self.control_rate_hz

    def replace(self, **changes: Any) -> 'ConvoyParams':
        """A validated copy with some fields changed."""
        return validate(dataclasses.replace(self, **changes))

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class ParamCheck:
    """Result of :func:`check`: hard problems and soft warnings."""

    problems: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)


_FLOAT_FIELDS = ('collision_radius', 'sensing_radius', 'eta1', 'eta2', 'input_limit',
                 'slack_weight', 'chi1', 'chi2', 'lookahead', 'control_rate_hz',
                 'estimate_limit_ratio')
_NON_NEGATIVE_FIELDS = ('standoff_radius', 'keepout_radius', 'centring_gain', 'spreading_gain')


def check(params: ConvoyParams) -> ParamCheck:
    """Every problem and warning of a parameter set, as sentences with a fix."""
    problems: list[str] = []
    warnings: list[str] = []
    for name in _FLOAT_FIELDS:
        value = getattr(params, name)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            problems.append(f'{name} must be a number, got {value!r}')
        elif not math.isfinite(value):
            problems.append(f'{name} must be finite, got {value!r}')
        elif value <= 0.0:
            problems.append(f'{name} must be > 0, got {value!r}')
    if problems:
        return ParamCheck(problems, warnings)

    if params.dimension not in (2, 3) or isinstance(params.dimension, bool):
        problems.append(f'dimension must be 2 or 3, got {params.dimension!r}')
    r, big_r, eta2 = params.collision_radius, params.sensing_radius, params.eta2
    if not r < big_r:
        problems.append(
            f'collision_radius r={r} must be smaller than sensing_radius R={big_r} '
            '(the paper requires 0 < r < R): lower r or raise R')
    if big_r < r + eta2 - 1e-12:
        problems.append(
            f'sensing_radius R={big_r} must be >= collision_radius + eta2 = {r + eta2} '
            '(Assumption 3, needed for Lemma 1: robots beyond R cannot collide): '
            f'raise R to at least {r + eta2} or lower eta2 to at most {big_r - r}')
    if not params.estimate_limit_ratio < 1.0:
        problems.append(
            f'estimate_limit_ratio={params.estimate_limit_ratio} must be < 1 '
            '(Assumption 2: |v_hat|_inf < zeta strictly); use e.g. 0.95')
    if params.formulation not in FORMULATIONS:
        problems.append(
            f'formulation must be one of {", ".join(FORMULATIONS)}, got {params.formulation!r}')
    if params.qp_solver not in QP_SOLVERS:
        problems.append(
            f'qp_solver must be one of {", ".join(QP_SOLVERS)}, got {params.qp_solver!r}')
    for name in _NON_NEGATIVE_FIELDS:
        value = getattr(params, name)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
            problems.append(f'{name} must be a finite number >= 0, got {value!r}')
    if (params.standoff_radius and params.keepout_radius
            and not params.keepout_radius < params.standoff_radius):
        problems.append(f'keepout_radius={params.keepout_radius} must be smaller than '
                        f'standoff_radius={params.standoff_radius}: the keep-out lies inside the standoff sphere')
    if params.slack_weight <= 1.0:
        warnings.append(
            f'slack_weight l={params.slack_weight} <= 1: the paper asks for l > 1 so that '
            'approaching the target outweighs matching its velocity')
    if params.lookahead >= r / 2:
        warnings.append(
            f'lookahead={params.lookahead} m is not small against r={r} m: the controlled '
            'point is far from the robot centre')
    return ParamCheck(problems, warnings)


def validate(params: ConvoyParams) -> ConvoyParams:
    """Return ``params`` unchanged, or raise :class:`ConvoyParamError`."""
    result = check(params)
    if result.problems:
        raise ConvoyParamError(result.problems)
    return params


def check_target_speed(params: ConvoyParams, target_speed_inf_mps: float) -> list[str]:
    """Problems with a known target speed bound |v_d|_inf (m/s): it must be < zeta."""
    if not target_speed_inf_mps < params.input_limit:
        return [f'the target moves at |v_d|_inf = {target_speed_inf_mps:.4g} m/s, not below '
                f'input_limit zeta = {params.input_limit} m/s: the robots cannot keep up '
                '(the paper requires |v_d|_inf < zeta); raise input_limit or slow the target']
    return []


def from_mapping(values: Mapping[str, Any], base: ConvoyParams | None = None) -> ConvoyParams:
    """Build validated parameters from a mapping (YAML, ROS parameters).

    Unknown keys are an error (a typo must not silently fall back to a default).
    """
    base = base or ConvoyParams()
    known = {f.name for f in dataclasses.fields(ConvoyParams)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ConvoyParamError(
            [f'unknown parameter {key!r}; known: {", ".join(sorted(known))}' for key in unknown])
    coerced: dict[str, Any] = {}
    for key, value in values.items():
        if key in _FLOAT_FIELDS + _NON_NEGATIVE_FIELDS and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if key == 'dimension' and isinstance(value, float) and value.is_integer():
            value = int(value)
        coerced[key] = value
    return validate(dataclasses.replace(base, **coerced))


# The paper's 3D simulations: the same r, R, eta1, eta2 and zeta = 6 m/s.
PAPER_2D = ConvoyParams()
PAPER_3D = ConvoyParams(dimension=3, input_limit=6.0)
