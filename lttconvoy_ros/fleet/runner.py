"""Run a simulated fleet on the real ROS nodes over real DDS, as separate processes.

From a scenario, starts the recorder, one ``fake_robot`` per robot, the
``virtual_target`` and, once the recorder hears them all, one
``convoy_node`` per robot; after the duration stops them cleanly (convoy
nodes first, so their last zero command reaches the bases; the recorder
last, so it finalizes the file). The runner itself starts no DDS: it is
ROS-free; the commands that use it keep DDS on this machine
(:mod:`.isolation`). Nodes report their progress through :mod:`.status`.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import IO, Any, Callable, Sequence

import yaml
from tqdm import tqdm

from ..core.errors import ConvoyError, FleetError
from ..core.scenarios import Scenario, TargetMotion, scenario_to_dict
from ..core.vehicles import HUNTER_1_ACTUATION, model_limits
from ..core.vocabulary import RobotModel
from ..recording import schema
from ..recording.bag import prepare_output
from . import status
from .testbed import TestBed

STOP_TIMEOUT_S = 10.0
START_TIMEOUT_S = 30.0


class _NoAliasDumper(yaml.SafeDumper):
    """rcl's parameter-file parser refuses YAML anchors/aliases, and reads some
    plain strings PyYAML leaves unquoted ('nan', 'inf') as numbers."""

    def ignore_aliases(self, data: Any) -> bool:
        return True


_NoAliasDumper.add_representer(
    str, lambda dumper, text: dumper.represent_scalar('tag:yaml.org,2002:str', text,
                                                      style='|' if '\n' in text else "'"))


def executable(name: str) -> list[str]:
    """The installed console script (what ``ros2 run`` runs), else ``python -m``."""
    script = Path(sys.executable).parent / name
    if script.exists():
        return [str(script)]
    return [sys.executable, '-m', f'lttconvoy_ros.nodes.{name}']


RECORDINGS = ('central', 'per_robot')
"""How a run is recorded: one recorder of every topic, or one per robot of
its own topics (``<output>/<robot>``) and one of the target's and
/diagnostics (``<output>/base``); the analysis reads either as one."""

WIFI_SET_UP = {'neighbour_transport': 'fleet_state', 'fleet_state_rate_hz': 10.0, 'fleet_summary_rate_hz': 2.0,
               'state_rate_hz': 1.0}
"""The convoy nodes' parameters of the set-up recommended for a fleet over
WiFi (docs/scale.md; with a discovery server and per-robot recording)."""


def node_parameters(scenario: Scenario, output: Path,
                    overrides: dict[str, dict[str, Any]] | None = None, recording: str = 'central') -> dict[str, Any]:
    """One ROS parameter file for every node of the run, keyed by node name
    (``recording``: :data:`RECORDINGS`); ``overrides`` (node name ->
    parameters) are merged in last (and may add nodes)."""
    params = scenario.params
    algorithm = params.to_dict()
    names = scenario.robot_names
    flat_obstacles = [float(x) for o in scenario.obstacles for x in (*o.center, o.radius)]
    result: dict[str, Any] = {}
    for robot in scenario.robots:
        model = RobotModel(robot.model)
        # A simulated fleet needs no operator: enabled from the start.
        convoy = dict(algorithm, robot_name=robot.name, fleet=names, robot_model=model.value, start_enabled=True,
                      fleet_models=[r.model for r in scenario.robots], obstacles=flat_obstacles or [0.0])
        if scenario.arena is not None:
            convoy.update(arena=scenario.arena.to_flat(), arena_margin=float(scenario.arena.margin))
        fake = {'robot_name': robot.name, 'model': model.value, 'dimension': params.dimension,
                'rate_hz': float(params.control_rate_hz)}  # odometry once per control step
        # The same vehicle limits the offline simulator applies to this model.
        limits = model_limits(model, params.input_limit, params.dimension)
        if model is RobotModel.HOLONOMIC:
            convoy['max_speed'] = fake['max_speed'] = limits.max_speed
            fake['initial_pose'] = [*robot.position, 0.0][:3] if params.dimension == 2 else list(robot.position)
        else:
            convoy.update(max_speed=limits.max_speed, min_turning_radius=limits.min_turning_radius,
                          max_yaw_rate=min(limits.max_yaw_rate, 1e6))
            fake.update(max_speed=limits.max_speed, max_yaw_rate=min(limits.max_yaw_rate, 1e6))
            if model is RobotModel.CAR_LIKE:
                convoy['allow_reversing'] = limits.can_reverse
                fake.update({name: float(value) for name, value in HUNTER_1_ACTUATION.items()})
            fake['initial_pose'] = [robot.position[0], robot.position[1], robot.heading]
        for b in scenario.breakdowns:
            if b.robot == robot.name:
                fake['breakdown_time_s'] = float(b.time_s)
        result[f'convoy_{robot.name}'] = {'ros__parameters': convoy}
        result[f'fake_{robot.name}'] = {'ros__parameters': fake}
    result['virtual_target'] = {'ros__parameters': target_parameters(scenario.target, params.control_rate_hz)}
    scenario_yaml = yaml.safe_dump(scenario_to_dict(scenario), sort_keys=False)
    if recording == 'per_robot':
        result['recorder'] = {'ros__parameters': {'output': str(output / 'base'), 'fleet': [''],
                                                  'overwrite': False, 'scenario_yaml': scenario_yaml}}
        for robot_name in names:
            result[recorder_of(robot_name)] = {'ros__parameters': {
                'output': str(output / robot_name), 'fleet': [robot_name], 'overwrite': False,
                'shared_topics': False}}
    else:
        result['recorder'] = {'ros__parameters': {'output': str(output), 'fleet': names, 'overwrite': False,
                                                  'scenario_yaml': scenario_yaml}}
    for node, values in (overrides or {}).items():
        result.setdefault(node, {'ros__parameters': {}})['ros__parameters'].update(values)
    return result


def target_parameters(target: TargetMotion, rate_hz: float) -> dict[str, Any]:
    """virtual_target's parameters for the scenario's path (3D: z = 0 in 2D)."""
    pad = lambda v: [float(x) for x in (list(v) + [0.0, 0.0, 0.0])[:3]]  # noqa: E731
    flat = lambda points: [x for point in points for x in pad(point)]  # noqa: E731
    given: dict[str, Any] = {
        'motion': target.motion, 'start': pad(target.start), 'velocity': pad(target.velocity),
        'center': pad(target.center), 'radius': float(target.radius),
        'angular_rate': float(target.angular_rate), 'start_angle': float(target.start_angle),
        'rate_hz': float(rate_hz)}
    if target.motion == 'waypoints':
        given.update(waypoints=flat(target.waypoints), speeds=[float(v) for v in target.speeds],
                     dwell_s=[float(d) for d in target.dwell_s])
    if target.motion == 'recorded':
        given.update(times_s=[float(t) for t in target.times_s], positions=flat(target.positions))
    return given


def recorder_of(robot: str) -> str:
    """The node name of ``robot``'s own recorder (per-robot recording)."""
    return f'recorder_{robot}'


def robot_namespace(robot: str) -> str:
    """The namespace a simulated robot's nodes run in."""
    return f'/{robot}'


def qualified(parameters: dict[str, Any], robots: Sequence[str]) -> dict[str, Any]:
    """The parameter file keyed by fully qualified node names: each robot's
    convoy and fake nodes run in its namespace."""
    spaces = {f'{kind}_{robot}': robot_namespace(robot) for robot in robots for kind in ('convoy', 'fake')}
    return {f'{spaces.get(node, "")}/{node}': values for node, values in parameters.items()}


def write_parameter_file(path: Path, parameters: dict[str, Any], robots: Sequence[str]) -> None:
    """The ROS parameter file of a run (:func:`node_parameters`), keyed by fully qualified node names."""
    path.write_text(yaml.dump(qualified(parameters, robots), Dumper=_NoAliasDumper, sort_keys=False))


class Fleet:
    """The processes of one run, their logs, and an orderly stop."""

    def __init__(self, params_file: Path, log_dir: Path, testbed: TestBed | None = None,
                 host_of: dict[str, str] | None = None) -> None:
        """With a ``testbed``, node ``name`` runs on host ``host_of[name]``."""
        self.params_file = params_file
        self.log_dir = log_dir
        self.testbed = testbed
        self.host_of = host_of or {}
        self.processes: dict[str, subprocess.Popen[bytes]] = {}
        self.logs: dict[str, IO[bytes]] = {}
        self.expected_exits: set[str] = set()   # killed on purpose (run_fleet events)
        self.status_dir = log_dir / 'status'
        self.status_dir.mkdir(parents=True, exist_ok=True)

    def start(self, node_name: str, program: str, namespace: str = '') -> subprocess.Popen[bytes]:
        """Start ``program`` as node ``node_name`` (in ``namespace``, e.g. '/robot1')."""
        log = open(self.log_dir / f'{node_name}.log', 'wb')
        remaps = ['-r', f'__node:={node_name}'] + (['-r', f'__ns:={namespace}'] if namespace else [])
        command = executable(program) + ['--ros-args', *remaps, '--params-file', str(self.params_file)]
        env = dict(os.environ, PYTHONUNBUFFERED='1', **{status.STATUS_DIR_ENV: str(self.status_dir)})
        if self.testbed is not None:
            command = self.testbed.command(self.host_of[node_name], command)
            env.update(self.testbed.environment())
        # A session of its own: a Ctrl-C in the terminal reaches only the
        # runner, which then stops the nodes in order.
        process = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, env=env, start_new_session=True)
        self.processes[node_name] = process
        self.logs[node_name] = log
        return process

    def wait_for(self, node_name: str, event: status.Event, timeout_s: float = START_TIMEOUT_S,
                  **fields: Any) -> dict[str, Any]:
        """The first ``event`` of ``node_name`` whose fields match; FleetError
        (with the end of the node's log) if it does not come within the timeout."""
        deadline = time.monotonic() + timeout_s
        while True:
            for record in status.events(self.status_dir, node_name):
                if record['event'] == event.value and all(record.get(k) == v for k, v in fields.items()):
                    return record
            if time.monotonic() >= deadline or self.processes[node_name].poll() is not None:
                break
            time.sleep(0.05)
        path = self.log_dir / f'{node_name}.log'
        wanted = ' '.join([event.value, *(f'{k}={v}' for k, v in fields.items())])
        raise FleetError(f'{node_name} did not report {wanted} within {timeout_s} s; '
                         f'see {path}:\n{path.read_text(errors="replace")[-2000:]}')

    def kill(self, name: str) -> None:
        """SIGKILL a node on purpose (fault injection): not an error of the run."""
        self.expected_exits.add(name)
        self.processes[name].kill()
        self.processes[name].wait()

    def dead(self) -> list[str]:
        return [name for name, p in self.processes.items() if p.poll() is not None]

    def cpu_seconds(self, name: str) -> float | None:
        """User + system CPU time of a running node (from /proc), seconds."""
        try:
            fields = Path(f'/proc/{self.processes[name].pid}/stat').read_text().rsplit(')', 1)[1].split()
        except (OSError, IndexError):
            return None
        return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')

    def stop(self, names: Sequence[str]) -> dict[str, int]:
        """SIGTERM, wait, SIGKILL stragglers; returns exit codes.

        SIGTERM, not SIGINT: OSQP catches SIGINT while it solves."""
        for name in names:
            if self.processes[name].poll() is None:
                self.processes[name].send_signal(signal.SIGTERM)
        codes = {}
        for name in names:
            try:
                codes[name] = self.processes[name].wait(timeout=STOP_TIMEOUT_S)
                if status.hung_in_tear_down(codes[name]):
                    print(f'lttconvoy-fleet: {name} hung in the ROS tear-down after its last work and ended itself '
                          f'(stacks in {self.logs[name].name})', file=sys.stderr)
            except subprocess.TimeoutExpired:
                print(f'lttconvoy-fleet: {name} did not stop within {STOP_TIMEOUT_S:.0f} s of SIGTERM: killed',
                      file=sys.stderr)
                self.processes[name].kill()
                codes[name] = self.processes[name].wait()
        return codes

    def close(self) -> None:
        for process in self.processes.values():
            if process.poll() is None:
                process.kill()
                process.wait()
        for log in self.logs.values():
            log.close()


def run_fleet(scenario: Scenario, output: Path, overwrite: bool = False, progress: bool = True,
              overrides: dict[str, dict[str, Any]] | None = None,
              extra_nodes: Sequence[tuple[str, str]] = (), testbed: TestBed | None = None,
              host_of: dict[str, str] | None = None,
              events: Sequence[tuple[float, Callable[[Fleet], None]]] = (),
              recording: str = 'central') -> dict[str, Any]:
    """Run ``scenario`` on ROS nodes; returns exit codes, paths, timing, CPU
    per node and each node's start (wall time, s).

    overrides: node name -> parameters merged into the generated file;
    extra_nodes: (node name, program) started after the recorder (e.g. a
    link_relay); testbed/host_of: run each node on a test-bed host; events:
    (seconds after the target started, action on the fleet), e.g. a SIGKILL;
    recording: :data:`RECORDINGS` (per-robot recorders run on their robot's host).
    Ctrl-C (or SIGTERM) stops the fleet in order and returns what was recorded.
    """
    output, log_dir, params_file = _prepare(scenario, output, overwrite, overrides, recording)
    if host_of is not None:  # a robot's own recorder runs on its host
        host_of = {**{recorder_of(n): host_of[f'convoy_{n}'] for n in scenario.robot_names}, **host_of}
    fleet = Fleet(params_file, log_dir, testbed, host_of)
    convoy = [f'convoy_{name}' for name in scenario.robot_names]
    bases = [f'fake_{name}' for name in scenario.robot_names]
    started = time.monotonic()
    cpu_at_start: dict[str, float] = {}
    interrupted = False
    failure: str | None = None
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        try:
            _start(fleet, scenario, extra_nodes, recording)
            started = time.monotonic()
            cpu_at_start = {name: fleet.cpu_seconds(name) or 0.0 for name in fleet.processes}
            failure = _supervise(fleet, scenario, events, progress, started)
        except KeyboardInterrupt:
            interrupted = True
        except ConvoyError as exc:
            failure = str(exc)
        # CPU per node over the run (start-up imports included in the total,
        # excluded from the rate: measured from when the target started).
        cpu_at_end = {name: fleet.cpu_seconds(name) for name in fleet.processes}
        run_s = time.monotonic() - started
        cpu = {name: {'cpu_s': used, 'cpu_fraction_of_run': (used - cpu_at_start.get(name, 0.0)) / run_s}
               for name, used in cpu_at_end.items() if used is not None and name in cpu_at_start}
        # Orderly stop in every case: convoy nodes first (their last zero
        # command reaches the bases), the recorder last (it finalizes the file).
        codes = fleet.stop([n for n in convoy if n in fleet.processes])
        extras = [name for name, _ in extra_nodes]
        codes.update(fleet.stop([n for n in ['virtual_target', *bases, *extras] if n in fleet.processes]))
        codes.update(fleet.stop([n for n in fleet.processes if n == 'recorder' or n.startswith('recorder_')]))
    finally:
        signal.signal(signal.SIGTERM, previous)
        fleet.close()
    if failure is not None:
        raise FleetError(failure)
    starts = {name: record[0]['wall_time_s'] for name in fleet.processes
              if (record := [e for e in status.events(fleet.status_dir, name)
                             if e['event'] == status.Event.STARTED.value])}
    return {'recording': str(output), 'logs': str(log_dir), 'exit_codes': codes,
            'run_time_s': run_s, 'interrupted': interrupted, 'cpu': cpu, 'started_at_s': starts}


def _prepare(scenario: Scenario, output: Path, overwrite: bool, overrides: dict[str, dict[str, Any]] | None,
             recording: str) -> tuple[Path, Path, Path]:
    """(output, log directory, parameter file) of a run, the output cleared."""
    if recording not in RECORDINGS:
        raise FleetError(f'recording must be one of {RECORDINGS}, got {recording!r}')
    output = prepare_output(output, overwrite)
    log_dir = output.parent / f'{output.name}_logs'
    if log_dir.exists():  # the replaced run's: its status events would be taken for this run's
        shutil.rmtree(log_dir)
    log_dir.mkdir(parents=True)
    params_file = log_dir / 'params.yaml'
    write_parameter_file(params_file, node_parameters(scenario, output, overrides, recording), scenario.robot_names)
    return output, log_dir, params_file


def _start(fleet: Fleet, scenario: Scenario, extra_nodes: Sequence[tuple[str, str]], recording: str) -> None:
    """Recorders, extra nodes, bases and target; once the recorders hear every
    base and the target, the convoy nodes (a convoy node needs the target, so
    the recording then holds the fleet's start: discovery takes seconds)."""
    per_robot = recording == 'per_robot'
    recorders = ['recorder'] + ([recorder_of(name) for name in scenario.robot_names] if per_robot else [])
    for name in recorders:
        fleet.start(name, 'recorder')
    for name in recorders:
        fleet.wait_for(name, status.Event.RECORDING)
    for name, program in extra_nodes:
        fleet.start(name, program)
    for name in scenario.robot_names:
        fleet.start(f'fake_{name}', 'fake_robot', namespace=robot_namespace(name))
    fleet.start('virtual_target', 'virtual_target')
    for topic in [schema.TARGET_POSE_TOPIC, schema.TARGET_TRUTH_TOPIC]:
        fleet.wait_for('recorder', status.Event.FIRST_MESSAGE, topic=topic)
    for name in scenario.robot_names:
        for topic in (schema.odom_topic(name), schema.ground_truth_topic(name)):
            fleet.wait_for(recorder_of(name) if per_robot else 'recorder', status.Event.FIRST_MESSAGE, topic=topic)
    for name in scenario.robot_names:
        fleet.start(f'convoy_{name}', 'convoy_node', namespace=robot_namespace(name))
    for name in scenario.robot_names:
        fleet.wait_for(f'convoy_{name}', status.Event.STARTED)


def _supervise(fleet: Fleet, scenario: Scenario, events: Sequence[tuple[float, Callable[[Fleet], None]]],
               progress: bool, started: float) -> str | None:
    """Run the events on time and watch for nodes that die; a failure or None."""
    with tqdm(total=round(scenario.duration_s), unit='s', desc=f'fleet {scenario.name}',
              disable=not progress, file=sys.stderr) as bar:
        pending = sorted(events, key=lambda event: event[0])
        while (elapsed := time.monotonic() - started) < scenario.duration_s:
            while pending and pending[0][0] <= elapsed:
                pending.pop(0)[1](fleet)
            dead = [name for name in fleet.dead() if name not in fleet.expected_exits]
            if dead:
                return f'process(es) {dead} exited during the run; logs in {fleet.log_dir}'
            bar.n = min(round(elapsed), bar.total)
            bar.refresh()
            time.sleep(0.2)
    return None


def _raise_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt
