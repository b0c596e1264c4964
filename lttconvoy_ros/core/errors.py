"""Every exception the package raises on purpose, in one place.

Each message says what was wrong and what to do about it. Command-line tools
turn a :class:`ConvoyError` into one line on stderr and exit code 2
(:mod:`lttconvoy_ros.cli.common`); nodes refuse to start with the same line.
"""

from __future__ import annotations

import math
from collections.abc import Callable


class ConvoyError(Exception):
    """Base class of every error the package raises on purpose."""


class ConvoyParamError(ConvoyError, ValueError):
    """A parameter set is invalid; the message lists every problem and its fix."""

    def __init__(self, problems: list[str]) -> None:
        self.problems = list(problems)
        super().__init__('invalid convoy parameters: ' + '; '.join(self.problems))


class ConvoyInputError(ConvoyError, ValueError):
    """An input to a control step (a position, an estimate) is unusable."""


class ScenarioError(ConvoyError, ValueError):
    """A scenario (built-in or from a YAML file) is invalid."""


class RecordingError(ConvoyError):
    """A recording cannot be read or written."""


class RecordingExistsError(RecordingError, FileExistsError):
    """The output recording exists and overwriting was not asked for."""


class NodeStartError(ConvoyError):
    """A node cannot start (bad parameters); the message says what to fix."""


class FleetError(ConvoyError):
    """A simulated fleet could not be started or did not run to its end."""


class TestBedError(FleetError):
    """The multi-host test bed could not be built (needs root and iproute2)."""

    __test__ = False  # not a pytest test class, whatever its name


def at_least(value: float, digits: int = 4) -> str:
    """``value`` printed to ``digits`` significant digits, rounded up: a
    least value an error message suggests passes the check it came from."""
    return _rounded(value, digits, math.ceil)


def at_most(value: float, digits: int = 4) -> str:
    """``value`` printed to ``digits`` significant digits, rounded down: a
    largest value an error message suggests passes the check it came from."""
    return _rounded(value, digits, math.floor)


def _rounded(value: float, digits: int, direction: Callable[[float], float]) -> str:
    if value == 0 or not math.isfinite(value):
        return f'{value:g}'
    scale = 10.0 ** (digits - 1 - math.floor(math.log10(abs(value))))
    scaled = value * scale
    # A value that is already short (1.5, 0.1) stays as it is, not one step further.
    nearest = round(scaled)
    rounded = nearest if abs(scaled - nearest) < 1e-12 * max(1.0, abs(scaled)) else direction(scaled)
    return f'{rounded / scale:.{digits}g}'
