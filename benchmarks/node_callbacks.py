"""Where a running convoy node's CPU goes, callback by callback (``scripts/bench``'s node-load cause).

    python -m benchmarks.node_callbacks OUT.json --ros-args ...   # in place of the convoy_node executable

Starts the convoy node as its executable would, with every subscription's
and timer's callback timed by the CPU time of the thread that runs it
(``time.thread_time_ns``: what the callback costs the machine, not the time
it waited). Each second's calls are appended to OUT.json as one JSON line, so that
nothing depends on how the node's process ends (it ends with ``os._exit``).

Timed in the running node, a callback costs what it costs there, woken
every 50 ms among other processes (its code and data may have left the
CPU's caches), not what it costs called again and again in a loop.
"""

from __future__ import annotations

import json
import sys
import threading
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

WRITE_PERIOD_S = 1.0


class CallbackTimes:
    """Each call's start (``time.monotonic_ns``, the same clock in every
    process of the machine) and thread CPU time (ns), by callback name."""

    def __init__(self) -> None:
        self.calls: dict[str, list[tuple[int, int]]] = {}
        self._written: dict[str, int] = {}
        self._lock = threading.Lock()

    def timed(self, name: str, callback: Callable[..., Any]) -> Callable[..., Any]:
        """``callback`` with each call's thread CPU time added under ``name``."""
        calls = self.calls.setdefault(name, [])

        def run(*args: Any, **kwargs: Any) -> Any:
            at, started = time.monotonic_ns(), time.thread_time_ns()
            try:
                return callback(*args, **kwargs)
            finally:
                spent = time.thread_time_ns() - started
                with self._lock:
                    calls.append((at, spent))
        return run

    def write(self, path: Path) -> None:
        """Append the calls made since the last write to ``path``, one JSON
        line (a write costs what one second's calls cost, not the run's)."""
        with self._lock:
            new = {name: calls[self._written.get(name, 0):] for name, calls in self.calls.items()}
            self._written = {name: len(calls) for name, calls in self.calls.items()}
        with path.open('a') as out:
            out.write(json.dumps(new) + '\n')


def instrument(times: CallbackTimes) -> None:
    """Time every callback of every rclpy node created from now on."""
    from rclpy.node import Node

    subscribe, timer = Node.create_subscription, Node.create_timer

    def create_subscription(node: Node, msg_type: Any, topic: str, callback: Callable[..., Any],
                            *args: Any, **kwargs: Any) -> Any:
        return subscribe(node, msg_type, topic, times.timed(f'subscription {topic}', callback), *args, **kwargs)

    def create_timer(node: Node, period_s: float, callback: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        name = getattr(callback, '__name__', 'callback')
        return timer(node, period_s, times.timed(f'timer {period_s:g} s {name}', callback), *args, **kwargs)

    Node.create_subscription, Node.create_timer = create_subscription, create_timer  # type: ignore[method-assign]


def summary(path: Path, start_s: float, end_s: float) -> list[dict[str, Any]]:
    """Per callback from OUT.json, most CPU first, over the calls made
    between ``start_s`` and ``end_s`` (``time.monotonic``): calls, the
    median and p90 per call (us) and the share of a core."""
    window_ns = (int(start_s * 1e9), int(end_s * 1e9))
    rows = []
    merged: dict[str, list[list[int]]] = {}
    for line in path.read_text().splitlines():
        for name, calls in json.loads(line).items():
            merged.setdefault(name, []).extend(calls)
    for name, calls in merged.items():
        kept = np.array([spent for at, spent in calls if window_ns[0] <= at < window_ns[1]], dtype=float) / 1e3
        if len(kept):
            rows.append({'callback': name, 'calls': int(len(kept)), 'median_us': float(np.median(kept)),
                         'p90_us': float(np.percentile(kept, 90)),
                         'core_percent': 100 * float(kept.sum()) / 1e6 / (end_s - start_s)})
    return sorted(rows, key=lambda row: -row['core_percent'])


def main(argv: list[str]) -> None:
    out, node_args = Path(argv[0]), argv[1:]
    times = CallbackTimes()
    instrument(times)

    def write_every_period() -> None:
        while True:
            time.sleep(WRITE_PERIOD_S)
            times.write(out)

    threading.Thread(target=write_every_period, daemon=True).start()
    from lttconvoy_ros.nodes.convoy_node import main as convoy_node
    convoy_node(node_args)


if __name__ == '__main__':
    main(sys.argv[1:])
