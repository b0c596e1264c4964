"""The one validated parameter set of the convoy controller.

Every field carries its unit, its range and a description of what it does
and what goes wrong when it is wrong (:func:`spec`); the ROS node's parameter
descriptors and the parameter table in the docs are made from them. Symbols
follow the paper (eq. ``constrain_convoying_problem``): r, R, eta_1, eta_2,
zeta, l (the slack weight; the NID look-ahead is ``lookahead``), chi_1, chi_2
(and chi_3, this package's acceleration gain of the estimator).

Defaults are the paper's 2D experiment (Section 4.1). :func:`validate` checks
every value and the paper's assumptions and raises :class:`ConvoyParamError`
with one line per problem saying what to change.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Mapping

from .errors import ConvoyParamError, at_least, at_most
from .vocabulary import Formulation, QpSolver, TargetEstimatorKind, choice


@dataclass(frozen=True)
class FieldSpec:
    """What a parameter means: unit, lower bound and a description for operators."""

    unit: str
    description: str
    positive: bool = True
    """True: must be > 0; False: must be >= 0 (0 often meaning 'derived')."""


def _number(default: float, unit: str, description: str, positive: bool = True) -> Any:
    return field(default=default, metadata={'spec': FieldSpec(unit, description, positive)})


def spec(name: str) -> FieldSpec | None:
    """The :class:`FieldSpec` of a numeric field of :class:`ConvoyParams` (None for choices)."""
    for item in dataclasses.fields(ConvoyParams):
        if item.name == name:
            return item.metadata.get('spec')
    raise KeyError(name)


# R where nothing asks for more (the paper's experiments); a fleet whose
# bodies need more gets :func:`derived_sensing_radius`.
DEFAULT_SENSING_RADIUS_M = 4.0


@dataclass(frozen=True)
class ConvoyParams:
    """Controller parameters; each numeric field's unit and meaning is in its :class:`FieldSpec`."""

    collision_radius: float = _number(
        1.5, 'm', 'r: the distance the collision barrier keeps between robots; too small and bodies touch')
    sensing_radius: float = _number(
        DEFAULT_SENSING_RADIUS_M, 'm', 'R: neighbours farther than this are ignored; must be >= r + eta2 '
        '(Assumption 3); not given: the larger of 4 and r + 2 lookahead + eta2 for planar robots')
    eta1: float = _number(
        2.0, '1/s', 'eta_1: how fast the target-approach constraint pulls a robot in')
    eta2: float = _number(
        2.5, 'm', 'eta_2: collision barrier scale; larger brakes earlier before contact')
    input_limit: float = _number(
        0.2, 'm/s', 'zeta: |u|_inf limit of every velocity component; must exceed the target speed')
    slack_weight: float = _number(
        2.0, '-', 'l: weight of the slack in the QP cost; the paper asks l > 1')
    chi1: float = _number(2.0, '1/s', 'chi_1: target velocity estimator gain')
    chi2: float = _number(1.0, '1/s', 'chi_2: target velocity estimator gain')
    chi3: float = _number(
        0.0, '1/s', "chi_3: the estimator's acceleration gain; 0 = the paper's constant-velocity estimator "
        '(lags a turning or accelerating target), > 0 (< chi_1; e.g. 0.5) also tracks accelerations',
        positive=False)
    lookahead: float = _number(
        0.2, 'm', 'near-identity diffeomorphism look-ahead; small against r')
    dimension: int = 2
    """n: 2 (ground robots) or 3 (aerial robots)."""
    control_rate_hz: float = _number(20.0, 'Hz', 'rate of the control step')
    estimate_limit_ratio: float = _number(
        0.95, '-', 'v_hat is clamped to this fraction of zeta (Assumption 2: < 1)')
    formulation: str = Formulation.STANDOFF.value
    """QP formulation (:class:`~.vocabulary.Formulation`): 'standoff' (the
    default: it reaches the paper's three objectives from generic starts) or
    'faithful' (the paper's QP as written, which does not: docs/formulation.md)."""
    standoff_radius: float = _number(
        0.0, 'm', 'standoff: radius of the sphere robots settle on around the target; 0 = derived from N and r',
        positive=False)
    keepout_radius: float = _number(
        0.0, 'm', 'standoff: no robot comes closer to the target than this; 0 = half the standoff radius',
        positive=False)
    centring_gain: float = _number(
        4.0, '1/s', 'standoff: pull of the fleet centroid onto the target', positive=False)
    spreading_gain: float = _number(
        0.3, '-', 'standoff: push away from neighbours inside R, as a fraction of zeta', positive=False)
    detour_gain: float = _number(
        0.5, '-', 'standoff: least speed, as a fraction of zeta, at which a robot follows the boundary of a '
        'broken robot or obstacle in its way to the standoff sphere (0 = no detour)', positive=False)
    target_estimator: str = TargetEstimatorKind.AUTO.value
    """The target velocity estimator (:class:`~.vocabulary.TargetEstimatorKind`); 'auto': the formulation's
    own (:attr:`estimator_kind`)."""
    target_max_speed: float = _number(
        0.0, 'm/s', "the target's speed bound, for the IMM estimator's model; 0 = estimate_limit_ratio * zeta",
        positive=False)
    target_max_acceleration: float = _number(
        0.0, 'm/s^2', "the target's acceleration bound, for the IMM estimator's model; 0 = the speed bound "
        'reached from rest in 4 s', positive=False)
    target_position_noise: float = _number(
        0.01, 'm', "standard deviation of the target's measured position, for the IMM estimator, where the "
        'message carries no covariance')
    qp_solver: str = QpSolver.DAQP.value
    """The QP solver (:class:`~.vocabulary.QpSolver`): DAQP (dense, exact) or OSQP (certified)."""

    @property
    def control_period_s(self) -> float:
        """Control period, seconds."""
        return 1.0 / self.control_rate_hz

    @property
    def standoff(self) -> bool:
        """True for the standoff formulation."""
        return self.formulation == Formulation.STANDOFF

    @property
    def estimator_kind(self) -> TargetEstimatorKind:
        """The estimator a robot runs: the one named, or for 'auto' the
        formulation's own (the paper's observer for the paper's QP; the IMM
        filter, which follows turning and accelerating targets without a gain
        chosen by hand, for standoff)."""
        kind = TargetEstimatorKind(self.target_estimator)
        if kind is not TargetEstimatorKind.AUTO:
            return kind
        return TargetEstimatorKind.IMM if self.standoff else TargetEstimatorKind.OBSERVER

    @property
    def barrier_gain(self) -> float:
        """gamma = 2 zeta / eta2, 1/s: the class-K gain of every collision
        barrier row (the paper's 2 zeta (r - d) / eta2 is gamma (r - d))."""
        return 2 * self.input_limit / self.eta2

    def sensing_radius_between_bodies(self, body_offset: float | None = None) -> float:
        """The least R (m) for Assumption 3 between bodies, when controlled
        points sit ``body_offset`` (m; default the NID look-ahead) from their
        robots' bodies: the barrier keeps the points r + 2 offset apart, and
        a neighbour must be seen eta2 before its barrier binds."""
        offset = self.lookahead if body_offset is None else body_offset
        return self.collision_radius + 2 * offset + self.eta2

    def replace(self, **changes: Any) -> 'ConvoyParams':
        """A validated copy with some fields changed."""
        return validate(dataclasses.replace(self, **changes))

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


# A control step slower than 1 Hz cannot avoid anything; faster than 1 kHz
# outruns any odometry.
MIN_RATE_HZ, MAX_RATE_HZ = 1.0, 1000.0

NUMERIC_FIELDS = tuple(f.name for f in dataclasses.fields(ConvoyParams) if 'spec' in f.metadata)
_POSITIVE_FIELDS = tuple(name for name in NUMERIC_FIELDS if spec(name).positive)  # type: ignore[union-attr]
_NON_NEGATIVE_FIELDS = tuple(name for name in NUMERIC_FIELDS if name not in _POSITIVE_FIELDS)


@dataclass(frozen=True)
class ParamCheck:
    """Result of :func:`check`: hard problems and soft warnings."""

    problems: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)


def check(params: ConvoyParams, obstacle_count: int = 0) -> ParamCheck:
    """Every problem and warning of a parameter set, as sentences with a fix
    (``obstacle_count``: the static obstacles the controller is given)."""
    problems = _positive_problems(params)
    if problems:
        return ParamCheck(problems, [])

    if not MIN_RATE_HZ <= params.control_rate_hz <= MAX_RATE_HZ:
        problems.append(f'control_rate_hz={params.control_rate_hz} must be between {MIN_RATE_HZ:g} and '
                        f'{MAX_RATE_HZ:g} Hz (the paper runs at 20 Hz)')
    if params.dimension not in (2, 3) or isinstance(params.dimension, bool):
        problems.append(f'dimension must be 2 or 3, got {params.dimension!r}')
    problems += _assumption_problems(params)
    problems += [problem for problem in (choice(Formulation, params.formulation, 'formulation'),
                                         choice(QpSolver, params.qp_solver, 'qp_solver'),
                                         choice(TargetEstimatorKind, params.target_estimator, 'target_estimator'))
                 if problem]
    for name in _NON_NEGATIVE_FIELDS:
        value = getattr(params, name)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
            problems.append(f'{name} must be a finite number >= 0, got {value!r}')
    if not params.chi3 < params.chi1:
        problems.append(f'chi3={params.chi3} must be smaller than chi1={params.chi1}: otherwise the estimator is '
                        'unstable (s^3 + chi1 s^2 + chi1 chi2 s + chi1 chi2 chi3 is Hurwitz iff chi3 < chi1); '
                        'use e.g. chi3 = chi1 / 4')
    if (params.standoff_radius and params.keepout_radius
            and not params.keepout_radius < params.standoff_radius):
        problems.append(f'keepout_radius={params.keepout_radius} must be smaller than '
                        f'standoff_radius={params.standoff_radius}: the keep-out lies inside the standoff sphere')
    return ParamCheck(problems, _warnings(params, obstacle_count))


def _warnings(params: ConvoyParams, obstacle_count: int) -> list[str]:
    """What a parameter set allows but should not (see :func:`check`)."""
    warnings: list[str] = []
    if params.slack_weight <= 1.0:
        warnings.append(
            f'slack_weight l={params.slack_weight} <= 1: the paper asks for l > 1 so that '
            'approaching the target outweighs matching its velocity')
    if params.lookahead >= params.collision_radius / 2:
        warnings.append(
            f'lookahead={params.lookahead} m is not small against r={params.collision_radius} m: the controlled '
            'point is far from the robot centre')
    if obstacle_count and not params.standoff:
        warnings.append(
            f'formulation faithful with {obstacle_count} obstacle(s): the paper writes the obstacle rows relative '
            'to the target velocity estimate, -e . (u - v_hat), as if the obstacles moved with the target, so a '
            'robot following the target can enter a standing obstacle; formulation standoff uses the robot\'s '
            'own velocity for everything that stands')
    return warnings


def _positive_problems(params: ConvoyParams) -> list[str]:
    """The fields that must be finite numbers > 0 and are not."""
    problems = []
    for name in _POSITIVE_FIELDS:
        value = getattr(params, name)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            problems.append(f'{name} must be a number, got {value!r}')
        elif not math.isfinite(value):
            problems.append(f'{name} must be finite, got {value!r}')
        elif value <= 0.0:
            problems.append(f'{name} must be > 0, got {value!r}')
    return problems


def _assumption_problems(params: ConvoyParams) -> list[str]:
    """The paper's standing assumptions on r, R, eta2 and the estimate clamp."""
    problems = []
    r, big_r, eta2 = params.collision_radius, params.sensing_radius, params.eta2
    if not r < big_r:
        problems.append(
            f'collision_radius r={r} must be smaller than sensing_radius R={big_r} '
            '(the paper requires 0 < r < R): lower r or raise R')
    if big_r < r + eta2 - 1e-12:
        problems.append(
            f'sensing_radius R={big_r} must be >= collision_radius + eta2 = {r + eta2:g} '
            '(Assumption 3, needed for Lemma 1: robots beyond R cannot collide): '
            f'raise R to at least {at_least(r + eta2)} or lower eta2 to at most {at_most(big_r - r)}')
    if not params.estimate_limit_ratio < 1.0:
        problems.append(
            f'estimate_limit_ratio={params.estimate_limit_ratio} must be < 1 '
            '(Assumption 2: |v_hat|_inf < zeta strictly); use e.g. 0.95')
    return problems


def body_problems(params: ConvoyParams, body_offset: float) -> list[str]:
    """Assumption 3 for bodies: when controlled points sit ``body_offset`` (m)
    from their robots' bodies (the NID look-ahead of planar robots), the
    barrier keeps the points r + 2 offset apart, so R >= r + 2 offset + eta2."""
    if not body_offset:
        return []
    inflated = params.collision_radius + 2.0 * body_offset
    least = params.sensing_radius_between_bodies(body_offset)
    if params.sensing_radius < least - 1e-12:
        return [f'sensing_radius R={params.sensing_radius} must be >= collision_radius + 2 lookahead + eta2 = '
                f'{least:.4g} for planar robots (Assumption 3 between bodies: the controlled '
                f'points, {body_offset:g} m ahead of the bodies, are kept {inflated:.4g} m apart): raise R to '
                f'{at_least(least)} or lower eta2 to {at_most(params.sensing_radius - inflated)}']
    return []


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


def derived_sensing_radius(params: ConvoyParams, body_offset: float) -> float:
    """The sensing radius R (m) a fleet gets when it does not set one: the
    default, or the least R that Assumption 3 allows between the bodies of
    robots whose controlled points sit ``body_offset`` m from their bodies
    (r + 2 offset + eta2), whichever is larger. The one derivation the
    node, scenario files, the simulator and the launch files share."""
    return max(DEFAULT_SENSING_RADIUS_M, params.sensing_radius_between_bodies(body_offset))


def _derived_or_default(params: ConvoyParams, body_offset: float) -> float:
    """:func:`derived_sensing_radius`, or the default while r or eta2 are
    not numbers (validation then says what is wrong with them)."""
    try:
        derived = derived_sensing_radius(params, body_offset)
    except TypeError:
        return DEFAULT_SENSING_RADIUS_M
    return derived if math.isfinite(derived) else DEFAULT_SENSING_RADIUS_M


def from_mapping(values: Mapping[str, Any], base: ConvoyParams | None = None,
                 body_offset: float = 0.0) -> ConvoyParams:
    """Build validated parameters from a mapping (YAML, ROS parameters); a
    sensing_radius it leaves out is derived (:func:`derived_sensing_radius`,
    ``body_offset`` m from the controlled points to the bodies) unless
    ``base`` sets one.

    Unknown keys are an error (a typo must not silently fall back to a default).
    """
    if 'sensing_radius' not in values and (base is None or base.sensing_radius == DEFAULT_SENSING_RADIUS_M):
        unchecked = dataclasses.replace(base or ConvoyParams(), **{key: values[key] for key in
                                                                  ('collision_radius', 'eta2', 'lookahead')
                                                                  if key in values})
        values = {**values, 'sensing_radius': _derived_or_default(unchecked, body_offset)}
    base = base or ConvoyParams()
    known = {f.name for f in dataclasses.fields(ConvoyParams)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ConvoyParamError(
            [f'unknown parameter {key!r}; known: {", ".join(sorted(known))}' for key in unknown])
    coerced: dict[str, Any] = {}
    for key, value in values.items():
        if key in NUMERIC_FIELDS and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if key == 'dimension' and isinstance(value, float) and value.is_integer():
            value = int(value)
        coerced[key] = value
    return validate(dataclasses.replace(base, **coerced))


# The paper's parameters and its QP as written (formulation faithful); its
# 3D simulations: the same r, R, eta1, eta2 and zeta = 6 m/s.
PAPER_2D = ConvoyParams(formulation=Formulation.FAITHFUL.value)
PAPER_3D = ConvoyParams(dimension=3, input_limit=6.0, formulation=Formulation.FAITHFUL.value)


def markdown_reference() -> str:
    """The parameter table of docs/parameters.md, from the fields' own specs."""
    defaults = ConvoyParams()
    lines = ['| parameter | default | unit | range | meaning |', '|---|---|---|---|---|']
    for item in dataclasses.fields(ConvoyParams):
        field_spec = item.metadata.get('spec')
        default = getattr(defaults, item.name)
        if field_spec is None:
            lines.append(f'| `{item.name}` | `{default}` | | | {_CHOICES[item.name]} |')
        else:
            bound = '> 0' if field_spec.positive else '>= 0'
            lines.append(f'| `{item.name}` | `{default:g}` | {field_spec.unit} | {bound} | {field_spec.description} |')
    return '\n'.join(lines)


_CHOICES = {
    'dimension': '2 (ground robots) or 3 (aerial robots)',
    'formulation': "'standoff' (reaches the paper's three objectives: docs/formulation.md) or 'faithful' "
                   "(the paper's QP as written)",
    'qp_solver': "'daqp' (dense active set, exact) or 'osqp' (ADMM, each answer certified exactly)",
    'target_estimator': "'auto' (the formulation's own: 'imm' for standoff, 'observer' for faithful), 'observer' "
                        "(the paper's, gains chi1..chi3) or 'imm' (an interacting multiple model filter over Singer "
                        'models: docs/estimator.md)',
}


if __name__ == '__main__':
    print(markdown_reference())
