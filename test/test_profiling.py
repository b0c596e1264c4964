"""The simulator's public timing hook: marked parts add their time only while collecting."""

from __future__ import annotations

import pytest

from lttconvoy_ros.core import profiling


@profiling.timed(profiling.MOVE)
def _busy(n: int) -> int:
    return sum(range(n))


def test_marked_calls_count_only_while_collecting():
    assert _busy(10) == 45  # outside a collection: the function as it is
    with profiling.collect() as totals:
        assert _busy(100_000) == sum(range(100_000))
        inside = totals[profiling.MOVE]
    assert inside > 0 and set(totals) == set(profiling.PARTS)
    _busy(100_000)
    assert totals[profiling.MOVE] == inside  # nothing added after the block


def test_collections_do_not_nest_and_parts_are_named():
    with profiling.collect(), pytest.raises(RuntimeError, match='already collecting'):
        with profiling.collect():
            pass
    with pytest.raises(ValueError, match='unknown part'):
        profiling.timed('elsewhere')
