"""What stands around a batch's robots: obstacles and walls, each of one group of robots.

A convoy node's controller has one group: the obstacles and the arena of
its parameters. The simulator steps the runs of a study side by side in one
batch (:func:`..simulator.simulate_many`); runs whose posts or walls differ
(a post or walls drawn per seed) are groups of one batch. Each robot's
obstacle and wall rows come from its own group's only, so the runs stay as
independent as if each were simulated alone, and a batch of one group has
the rows of before in the same order (robot by robot, each one's obstacles,
then walls, in their order).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..errors import ConvoyInputError
from ..geometry import Arena, Obstacle


@dataclass(frozen=True)
class Walls:
    """Every group's walls as lines: wall e is n_e . x <= offset_e (x, y;
    metres), and every body reference point keeps ``margins[e]`` metres
    inside it. A group's walls are its arena's, in the arena's order."""

    normals: np.ndarray
    """(E, 2) outward unit normals."""
    offsets: np.ndarray
    """(E,) m."""
    margins: np.ndarray
    """(E,) m, the arena's margin of each wall."""
    group: np.ndarray
    """(E,) the group each wall belongs to."""

    def pairs(self, robot_groups: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(robot, wall) of every robot's walls: robot by robot, each one's in order."""
        robots, walls = np.nonzero(robot_groups[:, None] == self.group[None, :])
        return robots, walls

    def by_slot(self, robot_groups: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Each robot's walls padded to the most any group has, for work
        vectorized over robots: (normals (B, W, 2), offsets (B, W) m,
        margins (B, W) m); a padding wall has offset +inf (never in the way)."""
        counts = np.bincount(self.group, minlength=int(robot_groups.max(initial=0)) + 1)
        slots = int(counts.max(initial=0))
        first = np.concatenate([[0], np.cumsum(counts)[:-1]])  # walls are stored group by group
        count_of, first_of = counts[robot_groups], first[robot_groups]
        slot = np.arange(slots)
        present = slot[None, :] < count_of[:, None]
        wall = np.where(present, first_of[:, None] + slot[None, :], 0)
        normals = np.where(present[..., None], self.normals[wall], 0.0)
        return normals, np.where(present, self.offsets[wall], np.inf), np.where(present, self.margins[wall], 0.0)


@dataclass(frozen=True)
class Surroundings:
    """The obstacles and walls of every group, flat: a row's index is into these arrays."""

    centers: np.ndarray
    """(O, n) obstacle centres, m."""
    radii: np.ndarray
    """(O,) m."""
    obstacle_group: np.ndarray
    """(O,) the group each obstacle belongs to."""
    walls: Walls | None
    """None when no group has an arena."""
    groups: int

    @classmethod
    def of(cls, dimension: int, groups: Sequence[tuple[Sequence[Obstacle], Arena | None]]) -> 'Surroundings':
        """Group g's obstacles and arena are ``groups[g]`` (a node: one group)."""
        centers, radii, obstacle_group = [], [], []
        normals, offsets, margins, wall_group = [], [], [], []
        for group, (obstacles, arena) in enumerate(groups):
            for obstacle in obstacles:
                if len(obstacle.center) != dimension:
                    raise ConvoyInputError(
                        f'obstacle centre {obstacle.center} has {len(obstacle.center)} coordinates, '
                        f'the controller works in dimension {dimension}')
                centers.append(obstacle.center)
                radii.append(obstacle.radius)
                obstacle_group.append(group)
            if arena is not None:
                normals.append(arena.normals)
                offsets.append(arena.offsets)
                margins.append(np.full(len(arena.offsets), arena.margin))
                wall_group.append(np.full(len(arena.offsets), group))
        walls = None if not normals else Walls(np.vstack(normals), np.concatenate(offsets),
                                               np.concatenate(margins), np.concatenate(wall_group))
        return cls(np.array(centers, dtype=float).reshape(-1, dimension), np.array(radii, dtype=float),
                   np.array(obstacle_group, dtype=np.intp), walls, len(groups))

    @classmethod
    def one(cls, dimension: int, obstacles: Sequence[Obstacle] = (), arena: Arena | None = None) -> 'Surroundings':
        """One group: a node's obstacles and arena."""
        return cls.of(dimension, [(obstacles, arena)])

    def obstacle_pairs(self, robot_groups: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(robot, obstacle) of every robot's obstacles: robot by robot, each one's in order."""
        robots, obstacles = np.nonzero(robot_groups[:, None] == self.obstacle_group[None, :])
        return robots, obstacles


def robot_groups(groups: np.ndarray | None, count: int) -> np.ndarray:
    """(B,) each robot's group: ``groups``, or the one group 0 of a node's controller."""
    return np.zeros(count, dtype=np.intp) if groups is None else np.asarray(groups, dtype=np.intp)
