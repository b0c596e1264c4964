"""Shared test helpers. Logic tests never import rclpy; DDS tests are marked."""

import pytest

from lttconvoy_ros.isolation import is_isolated

# DDS tests start Fast DDS participants: only inside the loopback-only
# namespace that scripts/test (scripts/isolated) creates. scripts/test always
# runs them; a bare `pytest` outside it reports them as skipped.
requires_isolation = pytest.mark.skipif(
    not is_isolated(), reason='DDS tests run only network-isolated: use scripts/test')
