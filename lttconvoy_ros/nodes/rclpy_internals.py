"""The two rclpy internals the package uses, in one place, checked against
the rclpy they were written for.

rclpy has no public API for either:

- ``RCLError``, the exception ``rclpy.init`` raises on unusable ROS
  arguments (a missing or malformed ``--params-file``); it lives in the C
  extension, reached through ``rclpy.impl.implementation_singleton``;
- the parameter overrides a node was started with (``--params-file``,
  ``-p``): ``Node._parameter_overrides``. The package needs them to tell a
  typo from a parameter (a name given but never declared is refused at
  start-up) and a value given explicitly from a default.

Both were written against Jazzy's rclpy (7.x). Another rclpy that lacks
either makes the first use fail with one sentence naming the version, not
with an AttributeError deep in a node.
"""

from __future__ import annotations

from importlib import metadata
from typing import Any

from rclpy.node import Node

from ..core.errors import NodeStartError

WRITTEN_FOR_RCLPY = '7'
"""The major version of rclpy (ROS 2 Jazzy) these internals were read from."""


def rclpy_version() -> str:
    """The installed rclpy's version, or 'unknown' (a source build may carry no metadata)."""
    for distribution in ('rclpy', 'ros-rclpy'):
        try:
            return metadata.version(distribution)
        except metadata.PackageNotFoundError:
            continue
    return 'unknown'


def _unsupported(what: str) -> NodeStartError:
    return NodeStartError(
        f'this rclpy ({rclpy_version()}) lacks {what}, which lttconvoy_ros reads (written for rclpy '
        f'{WRITTEN_FOR_RCLPY}.x, ROS 2 Jazzy): install ROS 2 Jazzy, or adapt lttconvoy_ros/nodes/rclpy_internals.py')


def _rcl_error_type() -> type[BaseException]:
    try:
        from rclpy.impl.implementation_singleton import rclpy_implementation
        error = rclpy_implementation.RCLError
    except (ImportError, AttributeError) as exc:  # pragma: no cover - only on another rclpy
        raise _unsupported('rclpy_implementation.RCLError') from exc
    if not (isinstance(error, type) and issubclass(error, BaseException)):  # pragma: no cover
        raise _unsupported('an RCLError exception type')
    return error


RCLError: type[BaseException] = _rcl_error_type()
"""What rclpy raises on unusable ROS arguments and failed rcl calls."""


def parameter_overrides(node: Node) -> dict[str, Any]:
    """The parameters given to ``node`` at start-up (params file, ``-p``,
    ``parameter_overrides=``), by name, whether declared or not."""
    overrides = getattr(node, '_parameter_overrides', None)
    if not isinstance(overrides, dict):
        raise _unsupported('Node._parameter_overrides')
    return overrides


def declared_parameter_names(node: Node) -> set[str]:
    """Every parameter ``node`` has declared (public API)."""
    return set(node.get_parameters_by_prefix(''))
