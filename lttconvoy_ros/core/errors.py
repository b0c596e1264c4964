"""Exceptions raised by the ROS-free core."""

from __future__ import annotations


class ConvoyError(Exception):
    """Base class of every error the package raises on purpose."""


class ConvoyParamError(ConvoyError, ValueError):
    """A parameter set is invalid; the message lists every problem and its fix."""

    def __init__(self, problems: list[str]) -> None:
        self.problems = list(problems)
        super().__init__('invalid convoy parameters:\n  - ' + '\n  - '.join(self.problems))


class ConvoyInputError(ConvoyError, ValueError):
    """An input to a control step (a position, an estimate) is unusable."""


class ScenarioError(ConvoyError, ValueError):
    """A scenario (built-in or from a YAML file) is invalid."""
