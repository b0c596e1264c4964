"""The standoff formulation's liveness parts and their settings, as data.

The hard rows of a robot's QP (:mod:`.formulation`) keep it safe; they do
not make it arrive. Each part below changes only the nominal velocity u_nom
(or, the detour, loosens the slacked target row) and so can never trade a
barrier away. Each is a named method:

- **centring** (``centring_gain`` > 0): u_nom gains -k (c - x_d), c the
  working fleet's centroid: consensus on the centroid; its tangential part
  spreads the robots round the sphere until c = x_d (Objective 1, measured).
- **spreading** (``spreading_gain`` > 0): a repulsive potential between
  neighbours within R, fading to 0 at R: an even spread, the target strictly
  inside the hull (measured).
- **lift** (3D, ``spreading_gain`` > 0; :mod:`.lift`): symmetry breaking
  for a fleet flat in a plane through the target (every other term lies in
  that plane), which otherwise never gets a hull with an interior.
- **boundary following** (``detour_gain`` > 0; :mod:`.detour`): the wall
  following of a Bug algorithm (Lumelsky and Stepanov, "Path-planning
  strategies for a point mobile automaton moving amidst unknown obstacles
  of arbitrary shape", Algorithmica 1987) round standing robots and
  obstacles between a robot and its place on the sphere. It gives no
  completeness guarantee here (the goal moves, the obstacles are other
  robots' bodies); it keeps a robot from resting against a wreck, where the
  QP alone holds it for good.
- **which way round** (2D, with boundary following; :mod:`.wayfinding`):
  a wavefront navigation function on a grid (NF1: Latombe, "Robot Motion
  Planning", 1991) of the free-path distance to the standoff circle; the
  robot goes round the way along which it is shorter, with hysteresis.
- **give way and escape** (2D, with boundary following; :mod:`.way_round`):
  of two robots stalled nose to nose in one gap, the one of lower priority
  (along a fixed axis of the shared frame: both reach the same verdict from
  their bearings alone) goes round the other way for a while; a robot
  stalled in a pocket follows the navigation function downhill for a while.
- **backing out** (car-like robots; :mod:`.backing_out`): a car that its
  safety filter holds still while its tracking law asks it to move (an
  equilibrium the filter itself makes: Reis, Aguiar and Tabuada, IEEE
  L-CSS 2021) drives the other way on full lock for a while, its heading
  turning towards where the law leads: a multi-point turn.

Every part's numbers are fields of a frozen dataclass here, with unit and
meaning; ``docs/formulation.md`` carries their table (:func:`markdown`).
:class:`LivenessSettings` groups them for a controller.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any


def _knob(default: float, unit: str, meaning: str) -> Any:
    return field(default=default, metadata={'unit': unit, 'meaning': meaning})


@dataclass(frozen=True)
class BoundaryFollowing:
    """Boundary following round standing things (:mod:`.detour`); on while detour_gain > 0."""

    contact_ratio: float = _knob(0.25, '-', 'things nearer than this fraction of the reach (r) count as touched: '
                                 'a tangent that runs into one is blocked')
    head_on_3d_cos: float = _knob(0.95, 'cos', '3D: the detour starts only when the way meets the thing this '
                                  "head-on; beside a ball the QP's own answer slides the robot round it")
    gap_heading_cos: float = _knob(0.5, 'cos', 'a tangent blocks on a touched thing with room to pass between '
                                   'only when it heads into it by more than this')
    wall_reach: float = _knob(2.0, 'reaches', 'the wall is read from the things within this many reaches, so '
                              'that one coming into reach does not close a gap from one step to the next')
    carried_cos: float = _knob(0.8, 'cos', "2D: the target's motion carries a robot head-on into a thing when "
                               'its velocity estimate heads into it within this')
    recede_cos: float = _knob(0.25, 'cos', 'the target row is loosened in full once the way round leads away '
                              'from the circle by this')


@dataclass(frozen=True)
class WayRound:
    """Which way round, giving way and escaping (:mod:`.way_round`); 2D, with boundary following."""

    flip_cells: float = _knob(2.0, 'cells', 'a robot keeps its way round until the other way is shorter by this '
                              "many cells of the navigation function's grid (hysteresis)")
    priority_axis_rad: float = _knob(1.0, 'rad', 'the direction of the shared frame along which the robot farther '
                                     'on has the right of way (away from the axes lattices and walls line up with)')
    still_mps: float = _knob(0.02, 'm/s', 'a robot stands still while it stays within still_mps * stall_s of one '
                             'spot')
    stall_s: float = _knob(2.0, 's', 'standing still at a wall this long: a stall (give way, or escape)')
    give_way_s: float = _knob(4.0, 's', 'how long a robot that gives way holds the other way round')
    escape_s: float = _knob(4.0, 's', 'how long a robot stalled in a pocket follows the navigation function '
                            'downhill')


@dataclass(frozen=True)
class BackingOut:
    """A car backing out of a standstill its filter holds it in (:mod:`.backing_out`); on while back_out_s > 0."""

    back_out_s: float = _knob(4.0, 's', 'how long a car that its filter held still for stall_s (the way '
                              "round's still_mps and stall_s) while its tracking law asked it to move drives the "
                              'other way on full lock')


@dataclass(frozen=True)
class Wavefront:
    """The NF1 navigation function's grid (:mod:`.wayfinding`)."""

    cell_of_radius: float = _knob(0.25, '-', 'grid cell as a fraction of the smallest radius (coarser on a large '
                                  'area, to stay below max_cells)')
    max_cells: float = _knob(10_000.0, 'cells', 'the most cells of one grid')
    probe_cells: float = _knob(2.0, 'cells', 'each way round is read this many cells along it')
    same_thing_m: float = _knob(0.05, 'm', "two standing things' centres this close are one thing seen twice")


@dataclass(frozen=True)
class Lift:
    """Symmetry breaking for flat 3D fleets (:mod:`.lift`); on in 3D while spreading_gain > 0."""

    flat_m: float = _knob(0.25, 'm', 'a fleet thinner than this (the smallest spread of the points about their '
                          'mean, a standard deviation) is flat; the push thins out as it thickens')


@dataclass(frozen=True)
class LivenessSettings:
    """Every liveness part's settings, for one controller."""

    boundary_following: BoundaryFollowing = BoundaryFollowing()
    way_round: WayRound = WayRound()
    backing_out: BackingOut = BackingOut()
    wavefront: Wavefront = Wavefront()
    lift: Lift = Lift()


DEFAULT = LivenessSettings()


def markdown() -> str:
    """The table of every liveness part's settings (docs/formulation.md)."""
    lines = ['| part | setting | default | unit | meaning |', '|---|---|---|---|---|']
    for part in dataclasses.fields(LivenessSettings):
        settings = getattr(DEFAULT, part.name)
        title = (type(settings).__doc__ or '').strip().split('\n')[0]
        for item in dataclasses.fields(settings):
            lines.append(f'| {title} | `{item.name}` | `{getattr(settings, item.name):g}` | {item.metadata["unit"]} '
                         f'| {item.metadata["meaning"]} |')
    return '\n'.join(lines)


if __name__ == '__main__':
    print(markdown())
