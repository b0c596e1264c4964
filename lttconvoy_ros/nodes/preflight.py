"""``lttconvoy-preflight``: is the fleet ready to be enabled?

    ros2 run lttconvoy_ros lttconvoy-preflight my_fleet.yaml
    lttconvoy-preflight my_fleet.yaml --listen 5 --robots hunter1,scout2

Run it where the operator stands (the base station), with the fleet's
discovery set-up (ROS_DOMAIN_ID, ROS_DISCOVERY_SERVER). For the fleet in
the parameter file it listens for a few seconds and prints one table: per
robot its pose's age, frame, clock offset (how far its stamps run ahead of
this machine's clock) and rate, the parameters its convoy node runs with
that differ from the fleet's or the file's, who takes its cmd_vel, and a
verdict; then the target's, and the discovery server's. Every failure comes
with its fix. Exit code 0 when everything is ready, 1 when something is
not, 2 when the file cannot be used. The checks: :mod:`..fleet.preflight`.

With ROS_DISCOVERY_SERVER set, it joins as a Fast DDS super client
(ROS_SUPER_CLIENT), which sees the whole graph (who subscribes to cmd_vel,
which convoy nodes run), as ``ros2 topic`` does through a server.
"""

from __future__ import annotations

import argparse
import errno
import os
import socket
import sys
import time
from typing import Any, Sequence

from ..fleet.preflight import (
    CHECKED,
    FleetPlan,
    PreflightError,
    RobotSeen,
    StreamSeen,
    discovery_verdict,
    fleet_plan,
    table,
    verdicts,
)
from ..recording import schema

LISTEN_S = 3.0
PARAMETER_TIMEOUT_S = 2.0
TWIST_TYPES = ('geometry_msgs/msg/Twist', 'geometry_msgs/msg/TwistStamped')


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='lttconvoy-preflight', description=__doc__.split('\n')[0])
    parser.add_argument('params_file', help="the fleet's parameter file (the one robot.launch.py gets)")
    parser.add_argument('--listen', type=float, default=LISTEN_S, metavar='S',
                        help=f'how long to listen, s (default {LISTEN_S:g})')
    parser.add_argument('--robots', metavar='A,B', help="check only these robots of the file's fleet")
    return parser


def discovery_servers(value: str) -> list[tuple[str, int]]:
    """(host, port) of each server in ROS_DISCOVERY_SERVER (';'-separated, an
    empty entry keeps a server id's place; the port defaults to 11811)."""
    servers = []
    for entry in value.split(';'):
        entry = entry.strip()
        if not entry:
            continue
        host, _, port = entry.rpartition(':') if ':' in entry else (entry, '', '11811')
        servers.append((host.strip('[]'), int(port or 11811)))
    return servers


def port_listening(host: str, port: int, wait_s: float = 0.3) -> bool | None:
    """False when the host answers that nothing listens on the UDP port (an
    ICMP port-unreachable), None when it says nothing (a server, or a filter)."""
    try:
        with socket.socket(socket.AF_INET6 if ':' in host else socket.AF_INET, socket.SOCK_DGRAM) as probe:
            probe.settimeout(wait_s)
            probe.connect((host, port))
            probe.send(b'lttconvoy-preflight')
            probe.recv(16)
    except ConnectionRefusedError:
        return False
    except OSError as exc:
        return False if exc.errno == errno.ECONNREFUSED else None
    return None


class Listener:
    """The preflight's node: the fleet's poses, the target, its convoy nodes."""

    def __init__(self, node: Any, plan: FleetPlan, defaults: dict[str, Any]) -> None:
        from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
        from nav_msgs.msg import Odometry
        from rclpy.qos import qos_profile_sensor_data

        self.node = node
        self.plan = plan
        self.poses: dict[str, dict[str, StreamSeen]] = {}
        for robot in plan.robots:
            streams = {}
            kinds = {'odometry': (Odometry, schema.ODOM),
                     'pose_with_covariance': (PoseWithCovarianceStamped, schema.POSE)}
            for pose_type, (msg_type, topic) in kinds.items():
                seen = streams[pose_type] = StreamSeen(f'{robot.namespace}/{topic}')
                node.create_subscription(msg_type, seen.topic, lambda msg, s=seen: self._heard(s, msg),
                                         qos_profile_sensor_data)
            self.poses[robot.name] = streams
        shared = {**defaults, **plan.shared}
        target_topic = shared.get('target_topic') or f'{plan.fleet_namespace}/{schema.TARGET_POSE_TOPIC.lstrip("/")}'
        target_type = {'pose': PoseStamped, 'pose_with_covariance': PoseWithCovarianceStamped,
                       'odometry': Odometry}.get(str(shared.get('target_type', 'pose')), PoseStamped)
        self.target = StreamSeen(target_topic)
        node.create_subscription(target_type, target_topic, lambda msg: self._heard(self.target, msg),
                                 qos_profile_sensor_data)
        self.clients: dict[str, Any] = {}
        self.answers: dict[str, Any] = {}

    def _heard(self, seen: StreamSeen, msg: Any) -> None:
        received = self.node.get_clock().now().nanoseconds * 1e-9
        seen.add(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9, received, msg.header.frame_id)

    def convoy_node(self, namespace: str) -> str | None:
        """The full name of the node in ``namespace`` that publishes convoy/state."""
        state = f'{namespace}/{schema.CONTROLLER_STATE}'
        for name, node_namespace in self.node.get_node_names_and_namespaces():
            if node_namespace.rstrip('/') != namespace:
                continue
            published = self.node.get_publisher_names_and_types_by_node(name, node_namespace)
            if any(topic == state for topic, _ in published):
                return f'{namespace}/{name}'
        return None

    def ask_parameters(self) -> None:
        """Request every found convoy node's parameters once its services are up."""
        from rclpy.parameter_client import AsyncParameterClient

        for robot in self.plan.robots:
            full_name = self.convoy_node(robot.namespace)
            if full_name is None or robot.name in self.answers:
                continue
            client = self.clients.get(robot.name)
            if client is None:
                client = self.clients[robot.name] = AsyncParameterClient(self.node, full_name)
            if client.services_are_ready():
                self.answers[robot.name] = client.get_parameters(list(CHECKED))

    def parameters(self, robot: str) -> dict[str, Any] | None:
        from rclpy.parameter import parameter_value_to_python

        future = self.answers.get(robot)
        if future is None or not future.done() or future.result() is None:
            return None
        values = future.result().values
        # A parameter the node does not declare comes back NOT_SET (None): left out.
        return {name: value for name, raw in zip(CHECKED, values, strict=False)
                if (value := parameter_value_to_python(raw)) is not None}

    def seen(self, robot_name: str, pose_type: str) -> RobotSeen:
        robot = next(r for r in self.plan.robots if r.name == robot_name)
        pose = self.poses[robot_name].get(pose_type, self.poses[robot_name]['odometry'])
        pose.publishers = self.node.count_publishers(pose.topic)
        node = self.convoy_node(robot.namespace)
        result = RobotSeen(pose, node, self.parameters(robot_name))
        if node is not None:
            name = node.rsplit('/', 1)[-1]
            for topic, types in self.node.get_publisher_names_and_types_by_node(name, robot.namespace):
                if any(t in TWIST_TYPES for t in types):
                    result.cmd_vel_topic = topic
                    result.drivers = sorted(
                        f'{e.node_namespace.rstrip("/")}/{e.node_name}' for e in
                        self.node.get_subscriptions_info_by_topic(topic) if 'recorder' not in e.node_name)
        return result


def listen(plan: FleetPlan, listen_s: float) -> tuple[dict[str, RobotSeen], StreamSeen, int, dict[str, Any]]:
    """Listen to the fleet for ``listen_s``: (each robot, the target, how many
    other nodes were discovered, the convoy node's defaults)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from .convoy_parameters import NODE_LIMITS  # the convoy node's own defaults
    defaults: dict[str, Any] = {'world_frame': schema.WORLD_FRAME, 'pose_type': 'odometry', 'target_type': 'pose',
                                'target_topic': '', **{name: default for name, default, *_ in NODE_LIMITS}}
    context = rclpy.Context()
    rclpy.init(args=[], context=context)
    try:
        node = rclpy.create_node('lttconvoy_preflight', context=context, start_parameter_services=False)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        listener = Listener(node, plan, defaults)
        deadline = time.monotonic() + listen_s
        # The parameters are asked for while listening, and waited for a little past it.
        while time.monotonic() < deadline or (len(listener.answers) < len(listener.clients)
                                              and time.monotonic() < deadline + PARAMETER_TIMEOUT_S):
            executor.spin_once(timeout_sec=0.05)
            listener.ask_parameters()
        late = deadline + PARAMETER_TIMEOUT_S
        while any(not f.done() for f in listener.answers.values()) and time.monotonic() < late:
            executor.spin_once(timeout_sec=0.05)
        robots = {}
        for robot in plan.robots:
            actual = listener.parameters(robot.name) or {}
            pose_type = str(actual.get('pose_type', robot.parameters.get('pose_type', defaults['pose_type'])))
            robots[robot.name] = listener.seen(robot.name, pose_type)
        others = [n for n, _ in node.get_node_names_and_namespaces() if n != node.get_name()]
        listener.target.publishers = node.count_publishers(listener.target.topic)
        node.destroy_node()
        return robots, listener.target, len(others), defaults
    finally:
        context.try_shutdown()


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        plan = fleet_plan(args.params_file)
        if args.robots:
            wanted = [name for name in args.robots.split(',') if name]
            unknown = sorted(set(wanted) - {r.name for r in plan.robots})
            if unknown:
                raise PreflightError(f'--robots {", ".join(unknown)}: not in the file\'s fleet '
                                     f'({", ".join(r.name for r in plan.robots)})')
            plan = FleetPlan(tuple(r for r in plan.robots if r.name in wanted), plan.fleet_namespace, plan.shared)
    except PreflightError as exc:
        print(f'lttconvoy-preflight: {exc}', file=sys.stderr)
        return 2
    if not args.listen > 0:
        print(f'lttconvoy-preflight: --listen must be > 0 s, got {args.listen}', file=sys.stderr)
        return 2
    servers = discovery_servers(os.environ.get('ROS_DISCOVERY_SERVER', ''))
    if servers:
        os.environ.setdefault('ROS_SUPER_CLIENT', 'TRUE')  # the whole graph, not only matched topics
    probed = [(f'{host}:{port}', port_listening(host, port)) for host, port in servers]
    print(f'lttconvoy-preflight: listening to {len(plan.robots)} robots and the target for {args.listen:g} s ...',
          file=sys.stderr)
    try:
        robots, target, others, defaults = listen(plan, args.listen)
    except KeyboardInterrupt:
        print('lttconvoy-preflight: interrupted', file=sys.stderr)
        return 130
    results = verdicts(plan, robots, target, defaults, args.listen, discovery_verdict(probed, others))
    print(table(results))
    ready = all(r.ok for r in results)
    print('\nready: enable the fleet' if ready else '\nnot ready: fix the above, then run the preflight again')
    return 0 if ready else 1


if __name__ == '__main__':
    sys.exit(main())
