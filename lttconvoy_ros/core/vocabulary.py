"""The package's named choices, defined once.

String enums: a member compares equal to its value (``Formulation.STANDOFF ==
'standoff'``), so parameter files, scenario files and recordings keep plain
strings while the code names the choice.
"""

from __future__ import annotations

from enum import Enum, IntEnum


class Choice(str, Enum):
    """A named choice whose value is what files and messages carry."""

    def __str__(self) -> str:
        return str(self.value)

    def __format__(self, spec: str) -> str:
        return format(str(self.value), spec)


class Formulation(Choice):
    """Which QP the controller solves."""

    FAITHFUL = 'faithful'
    """The paper's QP as written."""
    STANDOFF = 'standoff'
    """Standoff sphere, target keep-out, centring and spreading (docs/formulation.md)."""


class TargetEstimatorKind(Choice):
    """Which target velocity estimator a robot runs."""

    AUTO = 'auto'
    """The formulation's own: the IMM filter for standoff, the paper's observer for faithful."""
    OBSERVER = 'observer'
    """The paper's position-only observer (gains chi1, chi2, chi3)."""
    IMM = 'imm'
    """An interacting multiple model filter over Singer models from steady to manoeuvring (.kalman)."""


class QpSolver(Choice):
    DAQP = 'daqp'
    OSQP = 'osqp'


class RobotModel(Choice):
    """How a robot moves."""

    HOLONOMIC = 'holonomic'
    """Omnidirectional or aerial: the controlled point is the robot (a single integrator)."""
    UNICYCLE = 'unicycle'
    """Differential or skid drive (Scout Mini): turns on the spot; steered through the NID."""
    CAR_LIKE = 'car_like'
    """Ackermann (Hunter 1.0): a minimum turning radius; steered through the NID."""

    @property
    def planar(self) -> bool:
        """True for models steered through the near-identity diffeomorphism (2D only)."""
        return self is not RobotModel.HOLONOMIC


class NeighbourKind(IntEnum):
    """What a robot knows of another robot of its fleet (the QP's ``kinds``)."""

    ABSENT = 0
    """Not a neighbour: the robot itself, or unknown."""
    MOVING = 1
    """Cooperating: runs the same controller, so it takes its share of each pair."""
    STANDING = 2
    """Broken or silent: avoided as something that stands still."""
    STEERED = 3
    """Cooperating, but one of the pair is car-like and cannot always take its
    share: each robot of the pair keeps it in full, against the other's
    measured velocity (standoff). Counts in the centroid."""


class RowKind(IntEnum):
    """The kind of one constraint row of a robot's QP."""

    TARGET = 0
    KEEPOUT = 1
    NEIGHBOUR = 2
    STATIC = 3
    OBSTACLE = 4
    ARENA = 5
    """A wall of the arena: n_e . u <= gamma h_e (something that stands)."""
    STEERING = 6
    """A car-like robot's turning limit: u inside the cone it can execute."""
    BODY = 7
    """The distance between two robots' bodies (base_link): -(n . e) (e . u) <= gamma h (.qp.bodies)."""

    @property
    def label(self) -> str:
        return self.name.lower()


# The kinds as plain ints, for numpy: an array compared with an IntEnum
# member (or filled with one) takes numpy's slow path, about 8.6 us against
# 1.6 us for a few elements, several times in every control step.
KIND_ABSENT, KIND_MOVING, KIND_STANDING, KIND_STEERED = (int(kind) for kind in NeighbourKind)
ROW_TARGET, ROW_KEEPOUT, ROW_NEIGHBOUR, ROW_STATIC, ROW_OBSTACLE, ROW_ARENA, ROW_STEERING, ROW_BODY = (
    int(kind) for kind in RowKind)


def choice(enum: type[Enum], value: object, what: str) -> str | None:
    """A problem sentence if ``value`` is not one of ``enum``'s values, else None."""
    values = [member.value for member in enum]
    if value in values:
        return None
    return f'{what} must be one of {", ".join(map(str, values))}, got {value!r}'
