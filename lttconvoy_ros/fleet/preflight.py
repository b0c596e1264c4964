"""What ``lttconvoy-preflight`` checks before a fleet is enabled, without ROS.

From the fleet's parameter file (:func:`fleet_plan`) and what the preflight
node heard in a few seconds (:class:`RobotSeen`, :class:`StreamSeen`), one
verdict per robot, the target and the discovery server (:func:`verdicts`),
each failure with its fix, and the table (:func:`table`).

A robot is ready when its pose is heard on its pose topic from one
publisher, in the fleet's world frame, fresher than its ``odom_timeout_s``,
often enough that the node never times out between two poses, stamped no
further ahead of this machine's clock than ``future_tolerance_s`` (the
robots drop poses stamped further ahead: a clock off shows here); its
convoy node runs in the robot's namespace with the fleet's values of every
fleet-wide parameter and the values the file gives it; and a driver (a
subscriber other than a recorder) takes its ``cmd_vel``.
"""

from __future__ import annotations

import math
import re
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import yaml

from ..core.errors import ConvoyError
from ..core.params import NUMERIC_FIELDS

FLEET_WIDE = NUMERIC_FIELDS + (
    'dimension', 'formulation', 'fleet', 'fleet_models', 'world_frame', 'pose_type', 'neighbour_pose_topic',
    'neighbour_transport', 'fleet_state_rate_hz', 'fleet_summary_rate_hz', 'full_rate_margin_m', 'target_topic',
    'target_type', 'arena', 'arena_margin', 'obstacles')
"""Parameters every convoy node of a fleet must share: the algorithm's, and
what the robots assume of each other (their poses' frame and topic, how
they hear each other, the target, the walls and posts)."""
CHECKED = FLEET_WIDE + ('robot_name', 'robot_model', 'odom_timeout_s', 'target_timeout_s', 'future_tolerance_s')
"""Every parameter the preflight reads from each convoy node."""

OK, FAIL = 'ok', 'FAIL'


class PreflightError(ConvoyError):
    """The fleet's parameter file cannot be read as one."""


@dataclass(frozen=True)
class RobotPlan:
    """One robot as the fleet's parameter file gives it."""

    name: str
    namespace: str
    """Its nodes' namespace, e.g. /hunter1 or /lab/hunter1."""
    parameters: dict[str, Any]
    """What the file gives its convoy node ('/**' and its own blocks)."""


@dataclass(frozen=True)
class FleetPlan:
    robots: tuple[RobotPlan, ...]
    fleet_namespace: str
    """'' for the root, or e.g. /lab."""
    shared: dict[str, Any]
    """What the file gives every node ('/**')."""


def _blocks(data: Any, prefix: str = '') -> dict[str, dict[str, Any]]:
    """node pattern -> ros__parameters, from the flat ('/ns/node:') and the
    nested ('ns: node:') forms of a ROS parameter file."""
    if not isinstance(data, dict):
        return {}
    found: dict[str, dict[str, Any]] = {}
    for key, value in data.items():
        name = f'{prefix}/{str(key).strip("/")}' if prefix or not str(key).startswith('/') else str(key)
        if isinstance(value, dict) and isinstance(value.get('ros__parameters'), dict):
            found[name if name.startswith('/') else f'/{name}'] = value['ros__parameters']
        else:
            found.update(_blocks(value, name))
    return found


def _pattern(key: str) -> re.Pattern[str]:
    """A parameter-file node key as a regular expression: ``**`` any
    namespaces, ``*`` one name part."""
    escaped = re.escape(key).replace(r'\*\*', '.*').replace(r'\*', '[^/]*')
    return re.compile(f'^{escaped}$')


def fleet_plan(path: str | Path) -> FleetPlan:
    """The robots of a fleet parameter file (the robot.launch.py kind: a
    '/**' block and one '/<robot>/convoy_node' block per robot; or a
    simulated fleet's, its convoy nodes' blocks giving ``fleet``).
    PreflightError when it is not such a file."""
    path = Path(path)
    try:
        blocks = _blocks(yaml.safe_load(path.read_text()))
    except (OSError, yaml.YAMLError) as exc:
        raise PreflightError(f'{path}: cannot read it as a ROS parameter file ({exc})') from None
    shared = {k: v for key, values in blocks.items() if key == '/**' for k, v in values.items()}
    convoy = {key: values for key, values in blocks.items() if '*' not in key
              and (key.rsplit('/', 1)[-1] == 'convoy_node' or 'fleet' in values)}
    fleets = {tuple(values.get('fleet', shared.get('fleet', ()))) for values in convoy.values()} or \
        {tuple(shared.get('fleet', ()))}
    fleet = max(fleets, key=len)
    if not fleet or not all(isinstance(name, str) and name for name in fleet):
        raise PreflightError(f'{path}: names no fleet (a fleet: [robot, ...] parameter in its /** block or its '
                             'convoy nodes\' blocks)')
    robots = []
    namespaces = set()
    for name in fleet:
        keys = [key for key in convoy if key.rsplit('/', 1)[0].rsplit('/', 1)[-1] == name]
        namespace = keys[0].rsplit('/', 1)[0] if keys else ''
        parameters = dict(shared)
        for key, values in blocks.items():
            if key != '/**' and keys and any(_pattern(key).match(k) for k in keys):
                parameters.update(values)
        given_namespace = str(parameters.get('fleet_namespace', '') or '').rstrip('/')
        if not namespace:
            namespace = f'{given_namespace}/{name}'
        namespaces.add(given_namespace or namespace.rsplit('/', 1)[0])
        robots.append(RobotPlan(name, namespace, parameters))
    if len(namespaces) != 1:
        raise PreflightError(f'{path}: its robots are in different fleet namespaces ({sorted(namespaces)}): '
                             'one fleet, one namespace')
    return FleetPlan(tuple(robots), namespaces.pop(), shared)


@dataclass
class StreamSeen:
    """One pose stream over the listening window."""

    topic: str
    stamps_s: list[float] = field(default_factory=list)
    """Header stamps, s."""
    received_s: list[float] = field(default_factory=list)
    """This machine's clock at each message, s."""
    frames: set[str] = field(default_factory=set)
    publishers: int = 0

    def add(self, stamp_s: float, received_s: float, frame: str) -> None:
        self.stamps_s.append(stamp_s)
        self.received_s.append(received_s)
        self.frames.add(frame)


@dataclass
class RobotSeen:
    """What was heard of one robot."""

    pose: StreamSeen
    node: str | None = None
    """Its convoy node's full name, None if none runs in its namespace."""
    parameters: dict[str, Any] | None = None
    """What its convoy node answered (None: it did not)."""
    cmd_vel_topic: str | None = None
    drivers: list[str] = field(default_factory=list)
    """Nodes subscribed to its cmd_vel, recorders left out."""


@dataclass(frozen=True)
class Verdict:
    name: str
    columns: dict[str, str]
    failures: list[str]
    """One 'what is wrong: how to fix it' per failure."""

    @property
    def ok(self) -> bool:
        return not self.failures


def stream_failures(seen: StreamSeen, window_s: float, world_frame: str, timeout_s: float,
                    future_tolerance_s: float, what: str) -> tuple[dict[str, str], list[str]]:
    """Columns (age, frame, clock offset, rate) and failures of one pose stream."""
    if not seen.stamps_s:
        return ({'age': '-', 'frame': '-', 'clock': '-', 'rate': '0 Hz'},
                [f'no {what} on {seen.topic} in {window_s:.1f} s: start its source, in this namespace and on this '
                 'ROS_DOMAIN_ID (and discovery server, if the fleet has one)'])
    failures = []
    age = seen.received_s[-1] - seen.stamps_s[-1]
    ahead = max(stamp - received for stamp, received in zip(seen.stamps_s, seen.received_s, strict=True))
    span = seen.received_s[-1] - seen.received_s[0]
    rate = (len(seen.stamps_s) - 1) / span if span > 0 else 0.0
    frames = sorted(seen.frames)
    if frames != [world_frame]:
        failures.append(f'{what} in frame(s) {", ".join(map(repr, frames))}, the fleet\'s is {world_frame!r}: publish '
                        'the shared localization\'s pose (pose_type pose_with_covariance), or set world_frame')
    if ahead > future_tolerance_s:
        failures.append(f'{what} stamped {ahead:.2f} s ahead of this machine\'s clock (future_tolerance_s '
                        f'{future_tolerance_s:g} s: the robots drop it): synchronize the clocks (chrony or NTP on '
                        'every robot and the base station)')
    elif age > timeout_s:
        failures.append(f'{what} {age:.2f} s old when it arrives (timeout {timeout_s:g} s): a late source, or a clock '
                        'behind this machine\'s: check the source and synchronize the clocks (chrony or NTP)')
    if len(seen.stamps_s) >= 2 and rate * timeout_s < 1.0:
        failures.append(f'{what} at {rate:.1f} Hz: slower than one per timeout ({timeout_s:g} s), so the node stops '
                        f'between two; publish at >= {2.0 / timeout_s:.0f} Hz')
    if seen.publishers > 1:
        failures.append(f'{seen.publishers} publishers on {seen.topic}: the nodes stop the robot when a second '
                        'publisher appears; leave one')
    columns = {'age': f'{age * 1e3:.0f} ms', 'frame': ','.join(frames), 'clock': f'{ahead:+.3f} s',
               'rate': f'{rate:.1f} Hz'}
    return columns, failures


def _fleet_values(plan: FleetPlan, seen: Mapping[str, RobotSeen]) -> dict[str, Any]:
    """The fleet's value of each fleet-wide parameter: the one most of the
    answering nodes run with (the file's '/**' value breaks a tie)."""
    values: dict[str, Any] = {}
    for name in FLEET_WIDE:
        answers = [_key(s.parameters[name]) for s in seen.values() if s.parameters and name in s.parameters]
        if not answers:
            continue
        counts = Counter(answers).most_common()
        best = [value for value, count in counts if count == counts[0][1]]
        shared = _key(plan.shared[name]) if name in plan.shared else None
        values[name] = shared if shared in best else best[0]
    return values


def _key(value: Any) -> Any:
    """A parameter value as a hashable, comparable key (lists as tuples, ints as floats)."""
    if isinstance(value, (list, tuple)):
        return tuple(_key(v) for v in value)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return value
    return float(value)


def _same(a: Any, b: Any) -> bool:
    a, b = _key(a), _key(b)
    if isinstance(a, float) and isinstance(b, float):
        return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)
    return bool(a == b)


def _show(value: Any) -> str:
    value = _key(value)
    if isinstance(value, tuple):
        return '[' + ', '.join(_show(v) for v in value) + ']'
    return f'{value:g}' if isinstance(value, float) else str(value)


def robot_verdict(robot: RobotPlan, seen: RobotSeen, fleet: Mapping[str, Any], defaults: Mapping[str, Any],
                  window_s: float) -> Verdict:
    """Long because it is the checklist of one robot, in the table's order."""
    actual = seen.parameters or {}
    value = lambda name: actual.get(name, robot.parameters.get(name, defaults.get(name)))  # noqa: E731
    columns, failures = stream_failures(seen.pose, window_s, str(value('world_frame')), float(value('odom_timeout_s')),
                                        float(value('future_tolerance_s')), 'pose')
    differing = []
    if seen.node is None:
        failures.append(f'no convoy_node in {robot.namespace}: start it on the robot (robot.launch.py '
                        f'robot:={robot.name} params_file:=<this file>)')
    elif seen.parameters is None:
        failures.append(f'{seen.node} did not answer for its parameters: is it starting, or stuck? see its log')
    else:
        for name in CHECKED:
            if name not in actual:
                continue
            if name in fleet and not _same(actual[name], fleet[name]):
                differing.append(f'{name}={_show(actual[name])} (fleet {_show(fleet[name])})')
            elif name in robot.parameters and not _same(actual[name], robot.parameters[name]):
                differing.append(f'{name}={_show(actual[name])} (file {_show(robot.parameters[name])})')
        if differing:
            failures.append(f'{seen.node} runs with {"; ".join(differing)}: give every robot the fleet\'s values '
                            '(one parameter file for the fleet) and restart it')
    if seen.node is not None and seen.cmd_vel_topic is None:
        failures.append(f'{seen.node} publishes no cmd_vel: is it starting? see its log')
    elif seen.cmd_vel_topic is not None and not seen.drivers:
        failures.append(f'nothing but recorders subscribes to {seen.cmd_vel_topic}: start the base driver, or remap '
                        'its command topic there (robot.launch.py cmd_vel:=/cmd_vel for a driver on /cmd_vel)')
    columns.update({'parameters': 'same' if seen.parameters is not None and not differing
                    else ('-' if seen.parameters is None else '; '.join(differing)),
                    'cmd_vel': (', '.join(seen.drivers) or 'none') if seen.cmd_vel_topic else '-'})
    return Verdict(robot.name, columns, failures)


def discovery_verdict(servers: Sequence[tuple[str, bool | None]], participants: int) -> Verdict | None:
    """servers: (host:port, listening: False when the port refused, None
    when unknown); participants: ROS nodes discovered besides this one.
    None without a discovery server."""
    if not servers:
        return None
    failures = [f'nothing listens at {address}: start the discovery server there (base_station.launch.py, or '
                f'ros2 run lttconvoy_ros discovery_server -i 0 -l <address> -p <port>)'
                for address, listening in servers if listening is False]
    if not failures and participants == 0:
        failures.append(f'no node discovered through {", ".join(a for a, _ in servers)}: check ROS_DISCOVERY_SERVER '
                        'here and on the robots (robot.launch.py discovery_server:=<base IP>:11811), and the network')
    state = ', '.join(f'{a} {"refused" if ok is False else "open"}' for a, ok in servers)
    return Verdict('discovery server', {'age': '-', 'frame': '-', 'clock': '-', 'rate': '-', 'parameters': state,
                                        'cmd_vel': '-'}, failures)


def verdicts(plan: FleetPlan, robots: Mapping[str, RobotSeen], target: StreamSeen, defaults: Mapping[str, Any],
             window_s: float, discovery: Verdict | None = None) -> list[Verdict]:
    """Every robot's, the target's and (with one) the discovery server's verdict."""
    fleet = _fleet_values(plan, robots)
    result = [robot_verdict(robot, robots[robot.name], fleet, defaults, window_s) for robot in plan.robots]
    get = lambda name: fleet.get(name, plan.shared.get(name, defaults.get(name)))  # noqa: E731
    columns, failures = stream_failures(target, window_s, str(get('world_frame')), float(get('target_timeout_s')),
                                        float(get('future_tolerance_s')), 'target pose')
    columns.update({'parameters': '-', 'cmd_vel': '-'})
    result.append(Verdict('target', columns, failures))
    if discovery is not None:
        result.append(discovery)
    return result


HEADERS = [('name', 'robot'), ('age', 'pose age'), ('frame', 'frame'), ('clock', 'clock offset'), ('rate', 'rate'),
           ('parameters', 'parameters'), ('cmd_vel', 'cmd_vel subscriber'), ('verdict', 'verdict')]


def table(results: Sequence[Verdict]) -> str:
    """The verdicts as one text table, then the fix of every failure."""
    rows = [[r.name, *(r.columns.get(key, '-') for key, _ in HEADERS[1:-1]), OK if r.ok else FAIL] for r in results]
    widths = [max(len(h), *(len(row[k]) for row in rows)) for k, (_, h) in enumerate(HEADERS)]
    line = lambda cells: '  '.join(c.ljust(w) for c, w in zip(cells, widths, strict=True)).rstrip()  # noqa: E731
    text = [line([h for _, h in HEADERS]), line(['-' * w for w in widths]), *(line(row) for row in rows)]
    fixes = [f'  {r.name}: {failure}' for r in results for failure in r.failures]
    if fixes:
        text += ['', 'to fix:', *fixes]
    return '\n'.join(text)


__all__ = ['CHECKED', 'FLEET_WIDE', 'FleetPlan', 'PreflightError', 'RobotPlan', 'RobotSeen', 'StreamSeen', 'Verdict',
           'discovery_verdict', 'fleet_plan', 'robot_verdict', 'table', 'verdicts']
