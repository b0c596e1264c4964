"""``link_relay``: a lossy wireless link between publishers and subscribers, for tests.

Forwards topics ``<in>`` -> ``<in><suffix>`` (serialized, never decoded) with
a delay, a jitter and a loss rate, like the access point of a WiFi LAN that
every robot talks through. The convoy nodes then subscribe to the relayed
topics (``neighbour_pose_topic``, ``target_topic``): the fault sits
between each publisher and all of its remote subscribers, so every robot sees
the same delayed or lost copy of a message. A robot's own odometry and its
``cmd_vel`` stay local (on a real robot they never cross the WiFi).

Parameters: ``topics`` (input names), ``types`` (their message types, e.g.
``nav_msgs/msg/Odometry``), ``suffix``, ``delay_s``, ``jitter_s`` (uniform,
+-), ``loss`` (fraction 0..1), ``seed``. A message delayed by more jitter than
the period can overtake the one before it, as on a real link.
"""

from __future__ import annotations

import heapq
import itertools
import time
from typing import Any, Sequence

import numpy as np
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data

from ..core.errors import NodeStartError
from .common import descriptor, message_class, run_node

RELEASE_PERIOD_S = 0.002  # release granularity of delayed messages


class LinkRelay(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__('link_relay', **kwargs)
        d = self.declare_parameter
        d('topics', [''], descriptor('input topics to relay', read_only=True))
        d('types', [''], descriptor('message type of each input topic, e.g. nav_msgs/msg/Odometry', read_only=True))
        d('suffix', '_link', descriptor('output topic = input topic + suffix', read_only=True))
        d('delay_s', 0.0, descriptor('mean one-way delay', unit='s', low=0.0, read_only=True))
        d('jitter_s', 0.0, descriptor('uniform jitter around the delay, +-', unit='s', low=0.0, read_only=True))
        d('loss', 0.0, descriptor('fraction of messages lost', low=0.0, high=1.0, read_only=True))
        d('seed', 0, descriptor('seed of the loss and jitter generator', integer=True, read_only=True))
        g = lambda name: self.get_parameter(name).value  # noqa: E731
        names = [t for t in g('topics') if t]
        types = [t for t in g('types') if t]
        problems = []
        if not names or len(names) != len(types):
            problems.append(f'topics ({len(names)}) and types ({len(types)}) must be non-empty and '
                            'of the same length')
        if not g('suffix'):
            problems.append('suffix is empty: the relay would publish on its own input')
        if g('jitter_s') > g('delay_s'):
            problems.append(f'jitter_s={g("jitter_s")} must not exceed delay_s={g("delay_s")} '
                            '(a message cannot arrive before it was sent)')
        classes = []
        for name in types:
            try:
                classes.append(message_class(name))
            except (AttributeError, ModuleNotFoundError, NodeStartError) as exc:
                problems.append(f'unknown message type {name!r}: {exc}')
        if problems:
            raise NodeStartError('link_relay: cannot start: ' + '; '.join(problems))
        self.delay_s, self.jitter_s, self.loss = g('delay_s'), g('jitter_s'), g('loss')
        self.rng = np.random.default_rng(g('seed'))
        self.queue: list[tuple[float, int, Any, bytes]] = []   # (release time, order, publisher, data)
        self.order = itertools.count()
        self.forwarded = self.lost = 0
        for name, cls in zip(names, classes, strict=True):
            publisher = self.create_publisher(cls, name + g('suffix'), qos_profile_sensor_data)
            self.create_subscription(cls, name, lambda data, p=publisher: self._on_message(p, data),
                                     qos_profile_sensor_data, raw=True)
        self.create_timer(RELEASE_PERIOD_S, self._release)
        self.get_logger().info(f'link_relay: {len(names)} topics, delay {self.delay_s * 1e3:.0f} '
                               f'+- {self.jitter_s * 1e3:.0f} ms, loss {100 * self.loss:.0f} %')

    def _on_message(self, publisher: Any, data: bytes) -> None:
        if self.rng.random() < self.loss:
            self.lost += 1
            return
        delay = self.delay_s + (self.rng.uniform(-self.jitter_s, self.jitter_s) if self.jitter_s else 0.0)
        heapq.heappush(self.queue, (time.monotonic() + delay, next(self.order), publisher, data))

    def _release(self) -> None:
        now = time.monotonic()
        while self.queue and self.queue[0][0] <= now:
            _, _, publisher, data = heapq.heappop(self.queue)
            publisher.publish(data)
            self.forwarded += 1


def main(args: Sequence[str] | None = None) -> int:
    return run_node(LinkRelay, args)


if __name__ == '__main__':
    raise SystemExit(main())
