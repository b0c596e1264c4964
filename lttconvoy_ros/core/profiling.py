"""Where a simulator run's time goes: a public hook for benchmarks.

The simulator's and the controller's parts are marked with :func:`timed`;
while a :func:`collect` block runs, each marked call adds its wall time to
its part. Outside such a block a marked call costs one extra Python call and
a check, and the arithmetic is never touched (the trajectories stay bit for
bit the same).
"""

from __future__ import annotations

import functools
import time
from contextlib import contextmanager
from typing import Any, Callable, Iterator, TypeVar

F = TypeVar('F', bound=Callable[..., Any])

ESTIMATOR = 'estimator'
"""The target estimators' updates."""
SEEN = 'seen'
"""Who sees whom: each robot's neighbours within R and their kinds."""
ROWS = 'rows'
"""Building the QP rows."""
SOLVE = 'solve'
"""The dense QP solves."""
STEP = 'step'
"""The whole QP step of the fleet (rows and solves included)."""
MOVE = 'move'
"""The robots' motion: NID, vehicle limits, integration."""
RECORD = 'record'
"""Recording the step's series."""
PARTS = (ESTIMATOR, SEEN, ROWS, SOLVE, STEP, MOVE, RECORD)

_totals: dict[str, float] | None = None  # seconds per part while collecting


def timed(part: str) -> Callable[[F], F]:
    """Mark a function as part ``part`` of a simulator step."""
    if part not in PARTS:
        raise ValueError(f'unknown part {part!r}: one of {PARTS}')

    def mark(function: F) -> F:
        @functools.wraps(function)
        def marked(*args: Any, **kwargs: Any) -> Any:
            totals = _totals
            if totals is None:
                return function(*args, **kwargs)
            started = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                totals[part] += time.perf_counter() - started
        return marked  # type: ignore[return-value]
    return mark


@contextmanager
def collect() -> Iterator[dict[str, float]]:
    """Seconds spent in each part (:data:`PARTS`) while the block runs; not re-entrant."""
    global _totals
    if _totals is not None:
        raise RuntimeError('profiling.collect() is already collecting')
    _totals = dict.fromkeys(PARTS, 0.0)
    try:
        yield _totals
    finally:
        _totals = None
