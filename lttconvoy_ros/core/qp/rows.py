"""The constraint rows G z <= h of the robots' QPs, z = [u, delta].

For robot i with position x_i, target estimate (x_d, v_hat), neighbours x_j
inside the sensing radius R and static obstacles (c_k, r_k), the paper's
rows (eq. ``constrain_convoying_problem``) are::

    a_i . (u - v_hat) + eta1 d_i - delta <= 0                 (b) target approach
    -e_ij . (u - v_hat) + 2 zeta (r - d_ij) / eta2 <= 0       (c) per neighbour, d_ij <= R
    -e_ik . (u - v_hat) + 2 zeta (r_k - d_ik) / eta2 <= 0     (Remark re_obstacle)

with d_i = |x_i - x_d|, a_i = (x_i - x_d)/d_i, d_ij = |x_i - x_j|,
e_ij = (x_i - x_j)/d_ij; the box |u|_inf <= zeta and delta >= 0 are bounds
of the solvers, not rows. The standoff formulation changes the target rows
and adds a keep-out row. Every row family of both formulations, with its
method and what it guarantees: :mod:`.formulation`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Sequence

import numpy as np

from ..geometry import Obstacle, unit_vectors
from ..params import ConvoyParams
from ..profiling import ROWS, timed
from ..vocabulary import (
    KIND_ABSENT,
    KIND_MOVING,
    KIND_STANDING,
    ROW_ARENA,
    ROW_KEEPOUT,
    ROW_NEIGHBOUR,
    ROW_OBSTACLE,
    ROW_STATIC,
    ROW_TARGET,
    RowKind,
)
from .surroundings import Surroundings, Walls, robot_groups

if TYPE_CHECKING:
    from .bodies import BodyRows


def reaction_margin(params: ConvoyParams, trusted_speed: np.ndarray | float) -> np.ndarray | float:
    """Standoff: T |v| m kept beyond a moving neighbour's radius, v (m/s) the
    velocity it is trusted to move at: one that stops dead or swerves is heard
    of one control period T later, and this robot (closing at most at
    gamma (h - margin) + |v|) has meanwhile come T |v| closer."""
    return params.control_period_s * trusted_speed


@dataclass
class RowBatch:
    """The rows G z <= h of a batch of B robots' QPs, z = [u, delta] each.

    Rows 0..B-1 are the robots' target rows (in batch order); then, in this
    order, the keep-out rows (standoff), the neighbour rows (by robot, then
    by index into ``others``) and the obstacle rows. ``owner`` is the robot of
    each row, ``kind`` a :class:`RowKind`, ``index`` the neighbour's index
    into ``others`` or the obstacle's index (-1 for the head rows), and
    ``barrier`` h = distance - radius of the collision rows (inf otherwise).
    """

    owner: np.ndarray
    matrix: np.ndarray
    upper: np.ndarray
    kind: np.ndarray
    index: np.ndarray
    barrier: np.ndarray
    count: int
    radius: np.ndarray | None = None
    """The collision rows' radius (m): r, or an obstacle's radius, plus the
    controlled points' offsets from the bodies; None for the head rows only."""
    measured_upper: np.ndarray | None = None
    """With measured velocities: for each moving neighbour's row, h of the
    same barrier taken in full against the neighbour's measured velocity v_j,
    -e . u <= 2 gamma h_ij - e . v_j (NaN on the other rows). The
    fallback's squeezed stage uses it (.fallback)."""
    bodies: BodyRows | None = None
    """The body rows of every planar robot's pairs (:class:`.bodies.BodyRows`),
    kept aside for the fallback chain; None without body poses."""

    def select(self, robot: int) -> np.ndarray:
        """Indices of one robot's rows, target row first."""
        return np.flatnonzero(self.owner == robot)


@dataclass
class _Offsets:
    """Every row's offset x_i - (something), before normalization."""

    owner: np.ndarray
    offset: np.ndarray
    kind: np.ndarray
    index: list[np.ndarray]
    radius: np.ndarray


# From this many robots known to a batch of as many on, shared by all, the
# pairs within R are found through a grid of cells R wide instead of by
# looking at every pair (N x N arrays at N = 1000).
GRID_FROM = 200


def _pairs_within(radius: float, positions: np.ndarray, others: np.ndarray,
                  kinds: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(owner, index, x_owner - x_index) of the pairs within ``radius`` (m)
    whose kind is not ABSENT, by owner then index (np.nonzero's order);
    positions (B, n), others (K, n) or (B, K, n), kinds (B, K)."""
    if others.ndim == 2 and min(kinds.shape) >= GRID_FROM:
        return _grid_pairs(radius, positions, others, kinds)
    pair_offsets = positions[:, None, :] - (others if others.ndim == 3 else others[None, :, :])
    distances_sq = np.einsum('bki,bki->bk', pair_offsets, pair_offsets)
    owner, index = np.nonzero((kinds != KIND_ABSENT) & (distances_sq <= radius ** 2))
    return owner, index, pair_offsets[owner, index]


def _grid_pairs(radius: float, positions: np.ndarray, others: np.ndarray,
                kinds: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_pairs_within` through a grid: the candidates are the others in
    the 3^n cells around each robot's, then the same test as every pair gets
    (the same subtraction and sum, so the same pairs and offsets)."""
    n = positions.shape[1]
    # Cells a hair wider than R: a pair R apart is never two cells apart by rounding.
    cells = np.floor(np.vstack([positions, others]) / (radius * (1 + 1e-9))).astype(np.int64)
    cells -= cells.min(axis=0) - 1                      # every cell and its neighbours >= 0
    strides = np.cumprod(np.concatenate([[1], cells.max(axis=0)[:-1] + 2]))
    own_keys, other_keys = cells[:len(positions)] @ strides, cells[len(positions):] @ strides
    order = np.argsort(other_keys, kind='stable')
    sorted_keys = other_keys[order]
    owners, indices = [], []
    for step in np.array(np.meshgrid(*[[-1, 0, 1]] * n, indexing='ij')).reshape(n, -1).T:
        keys = own_keys + step @ strides
        start, stop = np.searchsorted(sorted_keys, keys, 'left'), np.searchsorted(sorted_keys, keys, 'right')
        lengths = stop - start
        owner = np.repeat(np.arange(len(positions)), lengths)
        within = np.arange(lengths.sum()) - np.repeat(np.cumsum(lengths) - lengths, lengths)
        owners.append(owner)
        indices.append(order[np.repeat(start, lengths) + within])
    owner, index = np.concatenate(owners), np.concatenate(indices)
    sort = np.lexsort((index, owner))
    owner, index = owner[sort], index[sort]
    pair_offsets = positions[owner] - others[index]
    distances_sq = np.einsum('pi,pi->p', pair_offsets, pair_offsets)
    keep = (kinds[owner, index] != KIND_ABSENT) & (distances_sq <= radius ** 2)
    return owner[keep], index[keep], pair_offsets[keep]


def _offsets(params: ConvoyParams, positions: np.ndarray, others: np.ndarray, kinds: np.ndarray,
             target: np.ndarray, surroundings: Surroundings, groups: np.ndarray | None,
             body: BodyOffsets | None) -> _Offsets:
    """The target first, then the neighbours within R (Lemma 1), then each
    robot's obstacles (its group's)."""
    count, n = positions.shape
    owners = [np.arange(count)]
    offsets = [positions - target]
    kinds_out = [np.full(count, ROW_TARGET, dtype=np.int8)]
    indices = [np.full(count, -1)]
    radii = [np.zeros(count)]
    if kinds.shape[1]:
        owner, index, pair_offsets = _pairs_within(params.sensing_radius, positions, others, kinds)
        owners.append(owner)
        offsets.append(pair_offsets)
        kinds_out.append(np.where(kinds[owner, index] == KIND_MOVING, ROW_NEIGHBOUR, ROW_STATIC).astype(np.int8))
        indices.append(index)
        radius = np.full(len(owner), params.collision_radius)
        if body is not None:
            radius = radius + body.own[owner] + (body.others[index] if body.others.ndim == 1
                                                   else body.others[owner, index])
        radii.append(radius)
    if len(surroundings.radii):
        owner, index = surroundings.obstacle_pairs(robot_groups(groups, count))
        owners.append(owner)
        offsets.append(positions[owner] - surroundings.centers[index])
        kinds_out.append(np.full(len(owner), ROW_OBSTACLE, dtype=np.int8))
        indices.append(index)
        obstacle_radii = surroundings.radii
        radii.append(obstacle_radii[index] if body is None else obstacle_radii[index] + body.own[owner])
    return _Offsets(np.concatenate(owners), np.concatenate(offsets), np.concatenate(kinds_out),
                    indices, np.concatenate(radii))


@dataclass(frozen=True)
class BodyOffsets:
    """How far each controlled point sits from its robot's body reference
    point (base_link), metres: the NID look-ahead of a planar robot, 0 for a
    holonomic one. |x_i - x_j| >= |q_i - q_j| - l_i - l_j, so keeping the
    controlled points r + l_i + l_j apart keeps the bodies r apart (and an
    obstacle or the target's keep-out r_k + l_i away)."""

    own: np.ndarray
    """(B,) each robot of the batch."""
    others: np.ndarray
    """(K,) or (B, K) the robots each one knows of."""


@timed(ROWS)
def build_rows(params: ConvoyParams, positions: np.ndarray, others: np.ndarray, kinds: np.ndarray,
               target: np.ndarray, velocity_estimates: np.ndarray, surroundings: Surroundings,
               standoff: tuple[float | np.ndarray, float | np.ndarray] | None,
               body: BodyOffsets | None = None, other_velocities: np.ndarray | None = None,
               groups: np.ndarray | None = None) -> RowBatch:
    """Every row of B robots' QPs at once.

    positions (B, n) m; others (B, K, n) m, the robots each robot knows of
    (a (K, n) array is shared by all); kinds (B, K) :class:`NeighbourKind`
    as seen by each robot; target (n,) or (B, n) m; velocity_estimates
    (B, n) m/s; surroundings: the obstacles and walls, each robot's those
    of its group (``groups`` (B,), default all the one group 0); standoff:
    (rho, rho_min) m, or None for the paper's rows.

    Faithful: (b), (c) and the obstacle rows exactly as the paper writes them,
    relative to v_hat. Standoff: (b) attracts to the sphere |x - x_d| = rho, a
    hard keep-out row keeps |x - x_d| >= rho_min, and standing robots and
    obstacles use the robot's own velocity u, the exact CBF condition for
    something that does not move; ``other_velocities`` ((K, n) or (B, K, n)
    m/s, standoff only) are the measured velocities of the standing robots
    that still move (a neighbour whose controller is not alive). Standoff,
    moving neighbours: the barrier keeps :func:`reaction_margin`, and with
    measured velocities a neighbour not doing its share of the shared row
    (-e . v_j above its own row's bound) has the pair taken in full against
    v_j, -e . u <= 2 gamma (h - margin) - e . v_j. With
    ``body`` offsets every radius grows by them, so that the guarantees hold
    between the robots' bodies. With walls, one row per wall of its group
    keeps each body inside them (:func:`arena_rows`).

    Long because every row is written in place into one array: this is the
    control step's hot path, and splitting it would copy the arrays.
    """
    count, n = positions.shape
    zeta, eta1, gamma = params.input_limit, params.eta1, params.barrier_gain
    head_count = 1 if standoff is None else 2
    parts = _offsets(params, positions, others, kinds, target, surroundings, groups, body)
    owner, kind, radius = parts.owner, parts.kind, parts.radius
    distance, direction = unit_vectors(parts.offset)
    e_dot_v = np.einsum('ij,ij->i', direction, velocity_estimates[owner])
    total = len(owner) + (head_count - 1) * count
    matrix = np.zeros((total, n + 1))
    upper = np.empty(total)
    d_target, a, a_dot_v = distance[:count], direction[:count], e_dot_v[:count]
    if standoff is None:
        matrix[:count, :n] = a
        upper[:count] = a_dot_v - eta1 * d_target
    else:
        rho, rho_min = standoff
        # phi = |d - rho|: grad = sign(d - rho) a_i.
        sign = np.sign(d_target - rho)
        matrix[:count, :n] = sign[:, None] * a
        # The class-K gain saturates at zeta: far from the sphere the demanded
        # approach speed stays what the box allows, so the target row does
        # not drown the nominal's sideways terms (the centring).
        upper[:count] = sign * a_dot_v - np.minimum(eta1 * np.abs(d_target - rho), zeta)
        # h = d - rho_min >= 0, no slack: -a . (u - v_hat) <= gamma h.
        keepout = rho_min if body is None else rho_min + body.own
        matrix[count:2 * count, :n] = -a
        upper[count:2 * count] = -a_dot_v + gamma * (d_target - keepout)
    matrix[:count, n] = -1.0
    first = head_count * count
    # Collision rows -e . (u - v) + gamma (radius - d) <= 0. Standing robots
    # and obstacles: v = v_hat as the paper writes it (faithful), or v = 0
    # (standoff: exact for something that stands).
    matrix[first:, :n] = -direction[count:]
    relative = e_dot_v[count:]
    if standoff is not None:
        relative = np.where(kind[count:] == ROW_NEIGHBOUR, relative, 0.0)
        static = np.flatnonzero(kind[count:] == ROW_STATIC)
        if other_velocities is not None and len(static):
            # A robot that does not cooperate takes no share of the pair: the
            # barrier uses its measured velocity (0 for one that stands).
            index = np.concatenate(parts.index)[count:][static]
            owners = owner[count:][static]
            velocity = other_velocities[index] if other_velocities.ndim == 2 else other_velocities[owners, index]
            relative[static] = np.einsum('ij,ij->i', direction[count:][static], velocity)
    upper[first:] = -gamma * (radius[count:] - distance[count:]) - relative
    barrier = distance[count:] - radius[count:]
    moving = np.flatnonzero(kind[count:] == ROW_NEIGHBOUR)
    if standoff is not None:  # each moving neighbour's barrier less its reaction margin
        margin = reaction_margin(params, np.linalg.norm(velocity_estimates, axis=1)[owner[count:][moving]])
        upper[first + moving] -= gamma * margin
    measured_upper = None
    if other_velocities is not None:
        measured_upper = np.full(total, math.nan)
        index = np.concatenate(parts.index)[count:][moving]
        owners = owner[count:][moving]
        velocity = other_velocities[index] if other_velocities.ndim == 2 else other_velocities[owners, index]
        e_dot_vj = np.einsum('ij,ij->i', direction[count:][moving], velocity)
        measured_upper[first + moving] = (
            2 * gamma * (barrier[moving] - reaction_margin(params, np.linalg.norm(velocity, axis=1))) - e_dot_vj)
        if standoff is not None:  # a neighbour not doing its share: this robot takes the pair in full
            upper[first + moving] = np.minimum(upper[first + moving], 2 * gamma * (barrier[moving] - margin) - e_dot_vj)
    indices = parts.index
    if head_count == 2:
        robots = np.arange(count)
        owner = np.concatenate([robots, owner])
        kind = np.concatenate([kind[:count], np.full(count, ROW_KEEPOUT, dtype=np.int8), kind[count:]])
        indices.insert(0, np.full(count, -1))
    barriers = np.concatenate([np.full(first, math.inf), barrier])
    radii = np.concatenate([np.full(first, math.nan), radius[count:]])
    rows = RowBatch(owner, matrix, upper, kind, np.concatenate(indices), barriers, count, radii, measured_upper)
    if surroundings.walls is None:
        return rows
    return with_walls(params, rows, positions, surroundings.walls, robot_groups(groups, count),
                      None if body is None else body.own)


def with_walls(params: ConvoyParams, rows: RowBatch, positions: np.ndarray, walls: Walls,
               groups: np.ndarray, own_offsets: np.ndarray | None) -> RowBatch:
    """``rows`` with one row per wall of its group (``groups`` (B,)) for
    each robot appended (:func:`arena_rows`); own_offsets (B,) m, or None."""
    robots, wall = walls.pairs(groups)
    wall_matrix, wall_upper, wall_barrier, inset = arena_rows(params, positions, walls, robots, wall, own_offsets)
    radius = np.full(len(rows.upper), math.nan) if rows.radius is None else rows.radius
    return RowBatch(np.concatenate([rows.owner, robots]),
                    np.vstack([rows.matrix, wall_matrix]), np.concatenate([rows.upper, wall_upper]),
                    np.concatenate([rows.kind, np.full(len(wall_upper), ROW_ARENA, dtype=np.int8)]),
                    np.concatenate([rows.index, wall]),
                    np.concatenate([rows.barrier, wall_barrier]), rows.count,
                    np.concatenate([radius, inset]),
                    None if rows.measured_upper is None
                    else np.concatenate([rows.measured_upper, np.full(len(wall_upper), math.nan)]))


def arena_rows(params: ConvoyParams, positions: np.ndarray, walls: Walls, robots: np.ndarray, wall: np.ndarray,
               own_offsets: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(matrix (P, n + 1), upper (P,), barrier (P,), inset (P,) m) of the
    wall rows of the pairs (robot, wall) (:meth:`.surroundings.Walls.pairs`).

    Wall e keeps the controlled point q_i at least margin + l_i inside:
    h = offset_e - margin - l_i - n_e . q_i >= 0 (then |x_i - q_i| = l_i keeps
    the body margin inside), with the CBF condition for something that
    stands, n_e . u <= gamma h. Walls bound x and y only.
    """
    n = positions.shape[1]
    gamma = params.barrier_gain
    inset = walls.margins[wall] + (0.0 if own_offsets is None else own_offsets[robots])
    barrier = walls.offsets[wall] - inset - (positions[:, :2] @ walls.normals.T)[robots, wall]
    matrix = np.zeros((len(robots), n + 1))
    matrix[:, :2] = walls.normals[wall]
    return matrix, gamma * barrier, barrier, inset


@dataclass
class ConstraintSet:
    """One robot's inequalities G z <= h over z = [u, delta].

    Row order: target approach, then the keep-out row (standoff), then the
    neighbour rows (moving, then static), then one row per obstacle. ``kind``
    (a :class:`RowKind` per row) and ``index`` say what each row is.
    """

    matrix: np.ndarray
    upper: np.ndarray
    kind: np.ndarray
    index: np.ndarray
    moving_count: int = 0
    """How many of the neighbours handed in were moving (static indices follow them)."""
    measured_upper: np.ndarray | None = None
    """:attr:`RowBatch.measured_upper` of these rows, or None."""
    body_matrix: np.ndarray | None = None
    """The body rows of this robot's pairs (:attr:`RowBatch.bodies`), kept
    aside for the fallback chain: (P, n + 1), or None."""
    body_upper: np.ndarray | None = None
    body_index: np.ndarray | None = None
    """(P,) the neighbour of each body row (an index into the others)."""

    @property
    def hard(self) -> np.ndarray:
        """(rows,) bool: the rows without slack (every row but the target's)."""
        return self.kind != ROW_TARGET

    @property
    def labels(self) -> list[str]:
        """'target', 'keepout', 'neighbour:<j>', 'static:<j>' (indices into the
        moving and static neighbours handed in), 'obstacle:<k>'; for people."""
        return [row_label(int(k), int(j), self.moving_count) for k, j in zip(self.kind, self.index, strict=True)]


def row_label(kind: int, index: int, moving_count: int) -> str:
    """A readable name of one row (diagnostics, logs)."""
    label = RowKind(kind).label
    if kind in (ROW_TARGET, ROW_KEEPOUT):
        return label
    if kind == ROW_STATIC:
        return f'{label}:{index - moving_count}'
    return f'{label}:{index}'


def constraint_set(rows: RowBatch, robot: int, moving_count: int = 0) -> ConstraintSet:
    """One robot's rows out of a batch."""
    chosen = rows.select(robot)
    result = ConstraintSet(rows.matrix[chosen], rows.upper[chosen], rows.kind[chosen], rows.index[chosen],
                           moving_count, None if rows.measured_upper is None else rows.measured_upper[chosen])
    if rows.bodies is not None:
        mine = rows.owner[rows.bodies.pair] == robot
        result.body_matrix, result.body_upper = rows.bodies.matrix[mine], rows.bodies.upper[mine]
        result.body_index = rows.index[rows.bodies.pair[mine]]
    return result


def barrier_rows(params: ConvoyParams, position: np.ndarray, neighbours: np.ndarray,
                 target: np.ndarray, velocity_estimate: np.ndarray,
                 obstacles: Sequence[Obstacle], static_neighbours: np.ndarray | None = None,
                 standoff: tuple[float, float] | None = None, body: BodyOffsets | None = None) -> ConstraintSet:
    """One robot's rows (see :func:`build_rows`); ``standoff`` (rho, rho_min) m."""
    n = params.dimension
    moving = np.asarray(neighbours, dtype=float).reshape(-1, n)
    static = np.zeros((0, n)) if static_neighbours is None else np.asarray(static_neighbours, float).reshape(-1, n)
    others = np.vstack([moving, static])
    kinds = np.concatenate([np.full(len(moving), KIND_MOVING), np.full(len(static), KIND_STANDING)])[None, :]
    rows = build_rows(params, np.asarray(position, float)[None, :], others, kinds.astype(np.int8),
                      np.asarray(target, float), np.asarray(velocity_estimate, float)[None, :],
                      Surroundings.one(n, obstacles), standoff, body)
    return constraint_set(rows, 0, len(moving))
