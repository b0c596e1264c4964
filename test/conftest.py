"""Shared test helpers. Logic tests never import rclpy; DDS tests are marked ``dds``."""

import sys
from pathlib import Path

import pytest

from lttconvoy_ros.fleet.isolation import is_isolated

sys.path.insert(0, str(Path(__file__).parent))  # ros_harness, for the DDS tests
# benchmarks/ (run from the checkout, not installed) for the tests of the benchmarks' own logic.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

# DDS tests start Fast DDS participants: only inside the loopback-only
# namespace that scripts/test (scripts/isolated) creates. scripts/test always
# runs them; a bare `pytest` outside it reports them as skipped.
requires_isolation = pytest.mark.skipif(
    not is_isolated(), reason='DDS tests run only network-isolated: use scripts/test')
dds_test = [requires_isolation, pytest.mark.dds]


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line('markers', 'dds: starts ROS 2 nodes over DDS (network-isolated); '
                            'deselect with -m "not dds"')
    config.addinivalue_line('markers', 'linter: static checks of the sources')


@pytest.fixture
def ros():
    """A ROS harness (its own Context, an executor thread), torn down after the test."""
    from ros_harness import Ros
    harness = Ros()
    yield harness
    harness.close()


@pytest.fixture
def events_ros():
    """The harness spun by rclpy's events executor, as convoy_node spins."""
    from ros_harness import Ros
    harness = Ros(events_executor=True)
    yield harness
    harness.close()
