"""Car-like robots: backing out of a standstill their safety filter holds them in.

A safety filter has equilibria of its own: points where the command nearest
the reference that keeps every barrier is u = 0 while the reference asks
for motion (M. F. Reis, A. P. Aguiar and P. Tabuada, "Control barrier
function-based quadratic programs introduce undesirable asymptotically
stable equilibria", IEEE Control Systems Letters, 2021). For a car
(:mod:`.steering`: the tracking law filtered by the barriers and the nappe
of its cone it drives in) they are the car nose-on to a post, a wall, the
target's keep-out or a neighbour, its way to its place leading through it:
every forward command the cone leaves runs into the barrier, and u = 0 is
always feasible, so the filter holds the car there for good. A unicycle
turns on the spot out of such a point; a car turns only while it drives.

So a car that the filter has held for ``stall_s`` (its command below
``still_mps`` while its tracking law asked for more) and that stood still
all that time (within ``still_mps * stall_s`` of one spot: the way round's
definition, :class:`.liveness.WayRound`) backs out: for
``back_out_s`` it drives the other way at ``TURN_SPEED_RATIO`` zeta on full
lock, its heading turning the way the law was turning it (anticlockwise
when the law asks for none), and then takes its law again. Each
back-and-forth turns its heading by back_out_s TURN_SPEED_RATIO zeta / R_min
(0.29 rad for the Hunter at the defaults) and the forward leg turns it
further the same way: the multi-point turn a driver makes, until the way
forward is open. Every command is still the filter's (the barrier rows and
the nappe it drives in), so every barrier holds throughout; a car whose way
back is closed too stays where the filter holds it, and a car that may not
reverse (``allow_reversing`` false) never backs out. On while ``back_out_s`` > 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .liveness import BackingOut, WayRound


@dataclass
class Stalls:
    """What each car's backing out carries from one step to the next (arrays over S cars)."""

    anchors: np.ndarray
    """(S, 2) m: where each began to stand still (NaN: not yet known)."""
    still: np.ndarray
    """(S,) steps it has stood within still_mps * stall_s of its anchor."""
    left: np.ndarray
    """(S,) steps left of backing out (0: its tracking law drives it)."""
    turn: np.ndarray
    """(S,) +1 or -1: the way its heading turns while it backs out (+1 anticlockwise)."""
    resume: np.ndarray
    """(S,) +1 forward or -1 backward: the direction it drove in when it stalled, taken again after."""

    @classmethod
    def fresh(cls, count: int) -> Stalls:
        return cls(np.full((count, 2), np.nan), np.zeros(count, dtype=int), np.zeros(count, dtype=int),
                   np.ones(count), np.ones(count))

    def take(self, index: np.ndarray) -> Stalls:
        """A copy of the cars at ``index``."""
        return Stalls(self.anchors[index].copy(), self.still[index].copy(), self.left[index].copy(),
                      self.turn[index].copy(), self.resume[index].copy())

    def put(self, index: np.ndarray, other: Stalls) -> None:
        """Store ``other`` (a :meth:`take` of ``index``, stepped) back."""
        self.anchors[index], self.still[index], self.left[index] = other.anchors, other.still, other.left
        self.turn[index], self.resume[index] = other.turn, other.resume


def backing_out_references(stalls: Stalls, headings: np.ndarray, slope: np.ndarray, lookahead: float,
                           speed_limit: float, turn_speed_ratio: float) -> tuple[np.ndarray, np.ndarray]:
    """((S, 2) the controlled-point velocity of each car backing out, m/s;
    (S,) the direction it drives in): the other way from ``resume`` at
    ``turn_speed_ratio`` zeta, full lock (|omega| = |v| / R_min, R_min =
    lookahead / slope) turning its heading the way of ``turn``. On the edge
    of that direction's nappe, so the filter can keep it."""
    direction = -stalls.resume
    speed = turn_speed_ratio * speed_limit
    omega = stalls.turn * speed * slope / lookahead
    forward = np.stack([np.cos(headings), np.sin(headings)], axis=-1)
    side = np.stack([-forward[:, 1], forward[:, 0]], axis=-1)
    velocity = (direction * speed)[:, None] * forward + (lookahead * omega)[:, None] * side
    return velocity, direction


def watch(stalls: Stalls, points: np.ndarray, laws: np.ndarray, commands: np.ndarray, headings: np.ndarray,
          directions: np.ndarray, can_reverse: np.ndarray, period_s: float, standing: WayRound,
          settings: BackingOut) -> None:
    """One step of each car's watch, in place: ``points`` (S, 2) where the
    cars' controlled points are, ``laws`` (S, 2) m/s what their tracking laws
    asked and ``commands`` (S, 2) m/s what the filter let them do,
    ``directions`` (S,) the direction each drove in this step (set back to
    ``resume`` when a car's backing out ends). A car is held while the
    filter lets it do less than ``still_mps`` of the more its law asks (a
    car that dithers about a place it cannot park on exactly, its command
    its law's, is not held)."""
    backing = stalls.left > 0
    stalls.left[backing] -= 1
    done = backing & (stalls.left == 0)
    directions[done] = stalls.resume[done]
    moved = np.linalg.norm(points - stalls.anchors, axis=1)
    held = ((np.linalg.norm(laws, axis=1) > standing.still_mps)
            & (np.linalg.norm(commands, axis=1) < standing.still_mps))
    same = ~backing & held & (moved < standing.still_mps * standing.stall_s)   # NaN anchors compare False
    stalls.still = np.where(same, stalls.still + 1, 0)
    stalls.anchors = np.where(same[:, None], stalls.anchors, points)
    stall_steps = max(1, round(standing.stall_s / period_s))
    start = (stalls.still >= stall_steps) & can_reverse & (settings.back_out_s > 0)
    if start.any():
        side = -np.sin(headings) * laws[:, 0] + np.cos(headings) * laws[:, 1]   # the law's turn, l omega
        stalls.turn = np.where(start, np.where(side < 0, -1.0, 1.0), stalls.turn)
        stalls.resume = np.where(start, directions, stalls.resume)
        stalls.left = np.where(start, max(1, round(settings.back_out_s / period_s)), stalls.left)
        stalls.still = np.where(start, 0, stalls.still)
