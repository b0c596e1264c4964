"""The convoy node's parameters: declarations with description, unit and range,
and their checks. The algorithm's parameters are declared from
:class:`~lttconvoy_ros.core.params.ConvoyParams`' own field descriptions, so
``ros2 param describe`` says what each does."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any, Mapping

from rclpy.node import Node

from ..core.errors import ConvoyError, at_least
from ..core.full_rate import DEFAULT_MARGIN_M
from ..core.geometry import Obstacle, obstacles_from_flat
from ..core.params import NUMERIC_FIELDS, ConvoyParams, body_problems, from_mapping, spec
from ..core.vehicles import VehicleLimits, model_limits, reference_offset
from ..core.vocabulary import RobotModel, choice
from ..recording import schema
from .common import descriptor

TARGET_TYPES = ('pose', 'pose_with_covariance', 'odometry')
POSE_TYPES = {'odometry': schema.ODOM, 'pose_with_covariance': schema.POSE}
"""pose_type -> the topic under each robot's namespace."""
TRANSPORTS = ('odometry', 'fleet_state')
"""neighbour_transport: how a node hears the other robots."""

# Node parameters besides the algorithm's: (name, default, description, unit).
NODE_LIMITS = [('odom_timeout_s', 0.5, 'own odometry older than this: zero command', 's'),
                ('target_timeout_s', 0.5, 'target pose older than this: zero command', 's'),
                ('neighbour_timeout_s', 1.0, 'a neighbour silent this long is kept at its last position '
                 'and reported stale', 's'),
                ('max_plausible_speed', 0.0, 'odometry implying a faster jump is dropped; 0: 1.5 times each '
                 "robot's vehicle speed limit", 'm/s'),
                ('future_tolerance_s', 0.5, "stamps further ahead of this node's clock are dropped", 's')]

# How often the node publishes what the fleet and the recording hear: (name, default Hz, description).
PUBLISH_RATES = [('fleet_state_rate_hz', 10.0, 'neighbour_transport fleet_state: how often this node publishes its '
                  'pose and u* for the others (at most control_rate_hz)'),
                 ('fleet_summary_rate_hz', 0.0, 'neighbour_transport fleet_state: 0 hears every robot at '
                  'fleet_state_rate_hz; above 0 (below fleet_state_rate_hz; every robot of the fleet the same), each '
                  'node also publishes its fleet state at this rate on convoy/fleet_summary, and hears a robot at '
                  'the full rate only while its base is within sensing_radius + full_rate_margin_m (plus twice the '
                  "look-ahead) of this one's, in its summary otherwise (for WiFi: fewer frames on the air)"),
                 ('state_rate_hz', 0.0, 'how often convoy/state and convoy/target_velocity_estimate are published: '
                  '0 every control tick (complete recordings); lower on WiFi (a change of state, level or message '
                  'is published at once)')]


VEHICLE_LIMITS = ('max_speed', 'max_yaw_rate', 'min_turning_radius')
APPLIED_WHEN_SET = tuple(name for name in NUMERIC_FIELDS if name != 'control_rate_hz') + (
    'obstacles',) + VEHICLE_LIMITS + tuple(name for name, *_ in NODE_LIMITS)
"""The parameters ``ros2 param set`` changes while the node runs: checked
together with every other parameter first (a refusal says why), then
applied from the next control tick on. Every other parameter is declared
read-only: it shapes the node's subscriptions, timers or identity, and
changes only with a restart."""
# The algorithm's parameters that are not numbers.
CHOICE_FIELDS = ('dimension', 'formulation', 'qp_solver', 'target_estimator')
SETTINGS_INPUTS = NUMERIC_FIELDS + CHOICE_FIELDS + ('allow_reversing', 'neighbour_transport', 'fleet_state_rate_hz',
                                                   'fleet_summary_rate_hz', 'full_rate_margin_m') \
    + tuple(name for name in APPLIED_WHEN_SET if name not in NUMERIC_FIELDS)
"""Every parameter :func:`settings_from_values` reads."""


@dataclass(frozen=True)
class NodeSettings:
    """What the convoy node's run-time parameters mean, checked together."""

    params: ConvoyParams
    obstacles: tuple[Obstacle, ...]
    limits: VehicleLimits
    """This robot's base."""
    timeouts: dict[str, float]
    """The NODE_LIMITS by name (s, m/s)."""
    offsets: dict[str, float]
    """How far each robot's controlled point sits from its body (its NID
    look-ahead if planar), m, by name: r holds between bodies."""


def settings_from_values(values: Mapping[str, Any], explicit: set[str], model: str,
                         models: dict[str, str]) -> tuple[NodeSettings | None, list[str]]:
    """The node's settings from its parameter values (``SETTINGS_INPUTS``),
    or None and one sentence per problem. ``explicit``: the parameters given
    (at start-up or set since), as against defaults; in a fleet with planar
    robots (``models``: every robot's model by name, valid ones), a
    sensing_radius not given is derived for the fleet's bodies
    (:func:`..core.params.derived_sensing_radius`, as scenario files and the
    simulator derive it), one given is checked, never changed."""
    numbers = {name: values[name] for name in NUMERIC_FIELDS + CHOICE_FIELDS
               if name != 'sensing_radius' or name in explicit}
    offsets = {name: reference_offset(m, float(numbers['lookahead'])) for name, m in models.items()}
    problems: list[str] = []
    try:
        params = from_mapping(numbers, body_offset=max(offsets.values(), default=0.0))
    except ConvoyError as exc:
        return None, [str(exc)]
    problems += body_problems(params, max(offsets.values(), default=0.0))
    if model in {m.value for m in RobotModel} and RobotModel(model).planar and params.dimension != 2:
        problems.append(f'robot_model {model} needs dimension 2')
    timeouts = {name: float(values[name]) for name, *_ in NODE_LIMITS}
    problems += limit_problems(timeouts, params.control_period_s)
    problems += transport_problems(values['neighbour_transport'], values['fleet_state_rate_hz'],
                                   params.control_rate_hz, timeouts['neighbour_timeout_s'],
                                   values['fleet_summary_rate_hz'], values['full_rate_margin_m'])
    obstacles: tuple[Obstacle, ...] = ()
    limits = None
    try:
        obstacles = obstacles_from_flat(values['obstacles'], params.dimension)
        limits = VehicleLimits(values['max_speed'], values['max_yaw_rate'], values['min_turning_radius'],
                               bool(values['allow_reversing']))
    except (ConvoyError, ValueError) as exc:
        problems.append(str(exc))
    if limits is not None and model == RobotModel.CAR_LIKE and not limits.min_turning_radius > 0:
        problems.append('robot_model car_like needs min_turning_radius > 0 m (Hunter 1.0: 1.37)')
    if problems or limits is None:
        return None, problems
    return NodeSettings(params, obstacles, limits, timeouts, offsets), []


# The node's read-only parameters declared without a unit or a range: (name, default, meaning).
READ_ONLY_CHOICES: list[tuple[str, Any, str]] = [
    ('robot_name', '', "this robot's name, as in fleet; '' for the last part of the node's namespace "
     '(the node runs in its robot\'s namespace, e.g. /scout2 or /fleet/scout2)'),
    ('fleet', [''], 'names of every robot of the fleet, this one included'),
    ('fleet_namespace', '', "the namespace the robots' namespaces are in; '' for the parent of this "
     "node's (/fleet for /fleet/scout2)"),
    ('world_frame', schema.WORLD_FRAME, 'shared world frame of every pose (REP 105 map); messages in '
     'another frame are dropped'),
    ('pose_type', 'odometry', "robots' poses: 'odometry' (nav_msgs/Odometry on odom) or "
     "'pose_with_covariance' (geometry_msgs/PoseWithCovarianceStamped on pose)"),
    ('neighbour_pose_topic', '', "the other robots' pose topic under their namespaces; '' for the own "
     "one's (odom or pose)"),
    ('neighbour_transport', 'odometry', "how the other robots are heard: 'odometry' (their pose topic and "
     "convoy/desired_velocity) or 'fleet_state' (their convoy/fleet_state: pose and u* in one small "
     'message at fleet_state_rate_hz, for WiFi; every robot of the fleet the same)'),
    ('cmd_vel_stamped', False, 'publish geometry_msgs/TwistStamped instead of Twist'),
    ('target_topic', '', "target pose topic; '' for <fleet_namespace>/target/pose"),
    ('target_type', 'pose', "'pose' (PoseStamped), 'pose_with_covariance' (PoseWithCovarianceStamped) or "
     "'odometry' (Odometry, its twist the known velocity, rotated out of its child_frame_id)"),
    ('start_enabled', False, 'command motion without waiting for true on convoy/enable'),
    ('robot_model', RobotModel.UNICYCLE.value, 'one of ' + ', '.join(m.value for m in RobotModel)),
    ('fleet_models', [''], "every robot's model, in the order of fleet; [''] when all are robot_model "
     '(planar robots are kept lookahead further apart: r holds between bodies)'),
    ('formulation', ConvoyParams.formulation, "'standoff' (reaches the paper's three objectives) or 'faithful' "
     "(the paper's QP as written)"),
    ('qp_solver', ConvoyParams.qp_solver, "'daqp' (dense exact, default) or 'osqp'"),
    ('target_estimator', ConvoyParams.target_estimator, "'auto' (the formulation's own: 'imm' for standoff, "
     "'observer' for faithful), 'observer' (the paper's, gains chi1..chi3) or 'imm' (an interacting multiple "
     'model filter over Singer models, its noise from target_max_speed, target_max_acceleration, '
     'target_position_noise or the message covariance)')]


def declare_parameters(node: Node) -> None:
    """Declare every parameter of the convoy node, with description, unit and range."""
    d = node.declare_parameter
    for name, default, text in READ_ONLY_CHOICES:
        d(name, default, descriptor(text, read_only=True))
    d('dimension', 2, descriptor('2 for ground robots, 3 for aerial', low=2, high=3, integer=True, read_only=True))
    d('frozen_odom_timeout_s', 1.0, descriptor('own odometry still for this long while the commands ask for '
                                               'motion: zero commands (0: never)', unit='s', low=0.0, read_only=True))
    d('startup_wait_s', 10.0, descriptor("at start-up, once the own pose and the target are in: zero commands until "
                                         "every fleet robot's pose is heard, for at most this long (a robot not "
                                         'heard yet cannot be avoided)', unit='s', low=0.0, read_only=True))
    defaults = ConvoyParams()
    for name in NUMERIC_FIELDS:
        field_spec = spec(name)
        d(name, float(getattr(defaults, name)), descriptor(field_spec.description, unit=field_spec.unit,  # type: ignore[union-attr]
                                                           low=0.0, read_only=name not in APPLIED_WHEN_SET))
    d('obstacles', [0.0], descriptor('static obstacles, flattened [x, y, (z,) radius, ...] in the world '
                                     'frame; [] or [0.0] for none (formulation faithful: the paper\'s rows '
                                     'let a robot following the target into one; warned at start-up)', unit='m'))
    d('max_speed', 1.5, descriptor('vehicle speed limit', unit='m/s', low=0.0))
    d('max_yaw_rate', 2.0, descriptor('vehicle yaw-rate limit', unit='rad/s', low=0.0))
    d('min_turning_radius', 0.0, descriptor('0 for robots that turn on the spot; Hunter 1.0: 1.37 '
                                            '(robot_model car_like needs it > 0)', unit='m', low=0.0))
    d('allow_reversing', True, descriptor('car_like: the controller may drive the base backwards', read_only=True))
    d('arena', [0.0], descriptor('walls every body stays inside: a convex polygon [x1, y1, x2, y2, ...] in the '
                                 'world frame; [] or [0.0] for none', unit='m', read_only=True))
    d('full_rate_margin_m', DEFAULT_MARGIN_M,
      descriptor('fleet_summary_rate_hz > 0: how far beyond sensing_radius a robot is heard at the full '
                 'fleet-state rate (before it counts for a collision row)', unit='m', low=0.0, read_only=True))
    d('arena_margin', 0.0, descriptor("how far base_link keeps inside the walls (the footprint's reach)",
                                      unit='m', low=0.0, read_only=True))
    for name, default, text in PUBLISH_RATES:
        d(name, default, descriptor(text, unit='Hz', low=0.0, read_only=True))
    for name, default, text, unit in NODE_LIMITS:
        d(name, default, descriptor(text, unit=unit, low=0.0))


def fleet_models(fleet: list[str], own_model: str, models: list[str]) -> tuple[dict[str, str], list[str]]:
    """Every robot's model by name (all ``own_model`` when ``models`` is
    empty), and the problems with the list."""
    given = [m for m in models if m]
    if not given:
        return {name: own_model for name in fleet}, []
    if len(given) != len(fleet):
        return {}, [f'fleet_models has {len(given)} entries for {len(fleet)} robots in fleet: give one model per '
                    "robot, in fleet's order, or [''] when all are robot_model"]
    problems = [p for p in (choice(RobotModel, m, f'fleet_models[{k}]') for k, m in enumerate(given)) if p]
    return dict(zip(fleet, given, strict=True)), problems


def limit_problems(limits: dict[str, float], period_s: float) -> list[str]:
    """Timeouts shorter than two control periods stop the robot at once, however good the data."""
    problems = []
    for name in ('odom_timeout_s', 'target_timeout_s', 'neighbour_timeout_s'):
        if not limits[name] >= 2 * period_s:
            problems.append(f'{name}={limits[name]} s must be at least two control periods: '
                            f'raise it to {at_least(2 * period_s)} s or more, e.g. {at_least(max(0.5, 4 * period_s))}')
    return problems


def transport_problems(transport: str, rate_hz: float, control_rate_hz: float,
                       neighbour_timeout_s: float, summary_rate_hz: float = 0.0, margin_m: float = 1.0) -> list[str]:
    """What is wrong with neighbour_transport, fleet_state_rate_hz,
    fleet_summary_rate_hz and full_rate_margin_m (one sentence each)."""
    if transport not in TRANSPORTS:
        return [f'neighbour_transport must be one of {TRANSPORTS}, got {transport!r}']
    if transport != 'fleet_state':
        return ([] if summary_rate_hz == 0 else
                [f"fleet_summary_rate_hz={summary_rate_hz} needs neighbour_transport 'fleet_state' (the summary "
                 "is a fleet state): set it, or set fleet_summary_rate_hz to 0"])
    if not 0 < rate_hz <= control_rate_hz:
        return [f'fleet_state_rate_hz={rate_hz} must be above 0 and at most control_rate_hz '
                f'({control_rate_hz:g}): e.g. 10']
    if not neighbour_timeout_s >= 2 / rate_hz:
        faster = (f' to {at_least(2 / neighbour_timeout_s)} Hz'
                  if neighbour_timeout_s > 0 and 2 / neighbour_timeout_s <= control_rate_hz else '')
        return [f'neighbour_timeout_s={neighbour_timeout_s} s must be at least two fleet-state periods '
                f'({at_least(2 / rate_hz)} s at fleet_state_rate_hz={rate_hz:g}), or every neighbour goes stale '
                f'between two of its messages: raise it to {at_least(2 / rate_hz)} s, or raise '
                f'fleet_state_rate_hz{faster}']
    if not (summary_rate_hz == 0 or 0 < summary_rate_hz < rate_hz):
        return [f'fleet_summary_rate_hz={summary_rate_hz} must be 0 (no summary) or above 0 and below '
                f'fleet_state_rate_hz ({rate_hz:g}): e.g. 2']
    if not (math.isfinite(margin_m) and margin_m >= 0):
        return [f'full_rate_margin_m={margin_m} m must be finite and at least 0: e.g. 1.0']
    return []


def identity_problems(robot: str, fleet: list[str], model: str, target_type: str, pose_type: str) -> list[str]:
    """What is wrong with the node's name, fleet, model and input types (one sentence each)."""
    problems = []
    if pose_type not in POSE_TYPES:
        problems.append(f'pose_type must be one of {tuple(POSE_TYPES)}, got {pose_type!r}')
    bad = [name for name in fleet if not re.fullmatch(r'[A-Za-z][A-Za-z0-9_]*', name)]
    if bad or not fleet or fleet == ['']:
        problems.append(f'fleet must list the robot names (letters, digits, _; starting with a letter), got {fleet}: '
                        'e.g. -p fleet:="[robot1, robot2, robot3]"')
    if not robot:
        problems.append("robot_name is empty: set it to this robot's name, e.g. -p robot_name:=robot1")
    if robot and robot not in fleet:
        problems.append(f'robot_name {robot!r} is not in fleet {fleet}: list every robot, '
                        'this one included, e.g. -p fleet:="[robot1, robot2, robot3]"')
    if 'target' in fleet:
        problems.append("fleet: 'target' is the target's name here; rename that robot")
    if len(set(fleet)) != len(fleet):
        problems.append(f'fleet has duplicate names: {fleet}')
    for problem in (choice(RobotModel, model, 'robot_model'),):
        if problem:
            problems.append(problem)
    if target_type not in TARGET_TYPES:
        problems.append(f'target_type must be one of {TARGET_TYPES}, got {target_type!r}')
    return problems


def namespace_problems(namespace: str, robot: str) -> tuple[str, str, list[str]]:
    """(robot name, fleet namespace, problems) from the node's namespace and
    its robot_name parameter: the robot's namespace must end in its name, so
    that the robots find each other's topics."""
    parent, _, last = namespace.rstrip('/').rpartition('/')
    if not last:
        return robot, '', ["convoy_node runs in its robot's namespace: add --ros-args -r __ns:=/<robot_name> "
                           '(or the launch file\'s namespace)']
    if robot and robot != last:
        return robot, parent, [f'robot_name {robot!r} differs from the last part of the namespace {namespace!r}: '
                               f'run it in {parent}/{robot}, or leave robot_name empty']
    return robot or last, parent, []


def speed_bounds(models: dict[str, str], robot: str, own_max_speed: float, params: ConvoyParams,
                 fixed: float, target: str) -> dict[str, float]:
    """Each robot's reference-point speed bound (m/s) from its vehicle's limits
    (this robot: its max_speed), 1.5 times for margin; the target's (key
    ``target``) from the paper's assumption |v_d|_inf < zeta; ``fixed`` > 0
    (max_plausible_speed) overrides the robots'."""
    bounds = {name: 1.5 * model_limits(model, params.input_limit, params.dimension).max_speed
              for name, model in models.items()}
    bounds[robot] = 1.5 * own_max_speed
    bounds = {name: fixed or bound for name, bound in bounds.items()}
    bounds[target] = 1.5 * params.input_limit * params.dimension ** 0.5
    return bounds


def node_reference() -> str:
    """The table of the convoy node's own parameters (besides the algorithm's),
    from its declarations, and which parameters ``ros2 param set`` changes."""
    from ..core.params import NUMERIC_FIELDS

    class Recorder:
        def __init__(self) -> None:
            self.rows: list[tuple[str, Any, Any]] = []

        def declare_parameter(self, name: str, default: Any, text: Any) -> None:
            self.rows.append((name, default, text))

    recorder = Recorder()
    declare_parameters(recorder)  # type: ignore[arg-type]
    algorithm = NUMERIC_FIELDS + CHOICE_FIELDS
    read_only = [name for name, _, text in recorder.rows if name in algorithm and text.read_only]
    lines = ['`ros2 param set` applies a change from the next control tick on (checked first with every other '
             'parameter; a refusal says why), for every algorithm parameter above except '
             + ', '.join(f'`{name}`' for name in read_only) + ', and for the node parameters marked *at run time* '
             'below. The others are read-only: they shape the subscriptions, timers or identity, and change '
             'with a restart.', '',
             '| parameter | default | set | meaning |', '|---|---|---|---|']
    lines += [f'| `{name}` | `{default!r}` | {"read-only" if text.read_only else "at run time"} | '
              f'{text.description.replace("|", "/")} |'
              for name, default, text in recorder.rows if name not in algorithm]
    return '\n'.join(lines)


if __name__ == '__main__':
    print(node_reference())
