"""How the package's nodes tell a fleet runner what they are doing.

When a node runs under the fleet runner, the environment variable
``LTTCONVOY_STATUS_DIR`` names a directory; the node appends one JSON object
per line to ``<dir>/<node name>.jsonl`` for each :class:`Event`. The runner
waits on these events instead of parsing log text. Outside a runner nothing
is written. ROS-free: the nodes and the runner both import it.
"""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path
from typing import Any

from ..core.vocabulary import Choice

STATUS_DIR_ENV = 'LTTCONVOY_STATUS_DIR'
# A node that hung in the ROS tear-down, after its last work, ends itself
# with this signal (exit status -SIGALRM): not a crash of the run.
TEAR_DOWN_HUNG_SIGNAL = signal.SIGALRM


def hung_in_tear_down(exit_code: int) -> bool:
    return exit_code == -TEAR_DOWN_HUNG_SIGNAL


def clean_end(exit_code: int) -> bool:
    """0, or the defined end of a node whose ROS tear-down hung inside DDS
    after its last work (it prints its stacks, the runner names it on
    stderr): the node's run itself was complete."""
    return exit_code == 0 or hung_in_tear_down(exit_code)


class Event(Choice):
    STARTED = 'started'
    """The node is constructed and spinning; ``wall_time_s`` is when."""
    RECORDING = 'recording'
    """The recorder has its output open."""
    FIRST_MESSAGE = 'first_message'
    """The recorder received a first message on ``topic``."""


def announce(node_name: str, event: Event, **fields: Any) -> None:
    """Append one event of node ``node_name`` (no-op outside a fleet runner)."""
    folder = os.environ.get(STATUS_DIR_ENV)
    if not folder:
        return
    record = {'event': event.value, 'wall_time_s': time.time(), **fields}
    with open(Path(folder) / f'{node_name}.jsonl', 'a', encoding='utf-8') as stream:
        stream.write(json.dumps(record) + '\n')


def events(folder: Path, node_name: str) -> list[dict[str, Any]]:
    """Every complete event a node has announced so far, oldest first."""
    path = folder / f'{node_name}.jsonl'
    try:
        lines = path.read_text(encoding='utf-8').splitlines()
    except FileNotFoundError:
        return []
    records = []
    for line in lines:
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError:
            break  # a line still being written
    return records
