"""One robot's rows: the same :class:`~.rows.RowBatch` as :func:`~.rows.build_rows`
for a batch of one, computed in Python floats.

A convoy node solves one QP per tick, with a few neighbours. On arrays of a
few elements every numpy call costs about a microsecond whatever its size,
so the batched builder spends more on its bookkeeping (owners, gathers,
index lists) than on the rows. Here each row is a handful of float
operations, and the arrays are made once at the end. The neighbours are
screened by distance with numpy when there are many, and when many are
within R their rows are computed with numpy too (a fixed cost of about
twenty calls, against a few microseconds per neighbour in the loop). The
two builders are tested against each other on every kind of row.
"""

from __future__ import annotations

import math
import operator
from typing import Any

import numpy as np

from ..geometry import COINCIDENT_M
from ..params import ConvoyParams
from ..vocabulary import KIND_ABSENT, KIND_MOVING, ROW_KEEPOUT, ROW_NEIGHBOUR, ROW_OBSTACLE, ROW_STATIC, ROW_TARGET
from .rows import BodyOffsets, RowBatch, reaction_margin, with_walls
from .surroundings import Surroundings, robot_groups

# From this many other robots on, the ones beyond R are screened out with
# numpy first (one array pass beats a Python loop over all of them).
SCREEN_WITH_NUMPY_FROM = 12
# From this many neighbours within R on (of SCREEN_WITH_NUMPY_FROM or more
# others), their rows are computed with numpy (:func:`_neighbour_arrays`):
# measured on a 2-core VM, the loop's cost per neighbour passes the arrays'
# fixed cost between 8 and 10 neighbours within R.
ROWS_WITH_NUMPY_FROM = 10


def _unit(offset: list[float]) -> tuple[float, list[float]]:
    """(|offset|, offset / |offset|); a zero offset gets the first axis (as
    :func:`~lttconvoy_ros.core.geometry.unit_vectors`)."""
    distance = math.hypot(*offset)
    if distance > COINCIDENT_M:
        return distance, [c / distance for c in offset]
    return distance, [1.0] + [0.0] * (len(offset) - 1)


def _towards(x: list[float], point: list[float], distance: float) -> list[float]:
    """(point - x) / distance, ``distance`` = |x - point|: minus the unit
    vector from ``point`` to x (the first axis if the two coincide, as
    :func:`_unit`)."""
    if distance > COINCIDENT_M:
        return [(b - a) / distance for a, b in zip(x, point, strict=True)]
    return [-1.0] + [0.0] * (len(x) - 1)


def _dot(p: list[float], q: list[float]) -> float:
    return sum(map(operator.mul, p, q))


def _minus(p: list[float], q: list[float]) -> list[float]:
    return [a - b for a, b in zip(p, q, strict=True)]


def one_robot_rows(params: ConvoyParams, position: np.ndarray, others: np.ndarray, kinds: np.ndarray,
                   target: np.ndarray, velocity_estimate: np.ndarray, surroundings: Surroundings,
                   standoff: tuple[float, float] | None,
                   body: BodyOffsets | None = None, other_velocities: np.ndarray | None = None) -> RowBatch:
    """The rows of one robot's QP, in :func:`~.rows.build_rows`' meaning and
    order: position (n,) m; others (K, n) m and kinds (K,)
    :class:`NeighbourKind`; target (n,) m; velocity_estimate (n,) m/s;
    surroundings: the obstacles and walls (one group: a node's);
    standoff (rho, rho_min) m, or None for the paper's rows; body: own (1,)
    and others (K,) offsets, m; other_velocities (K, n) m/s.

    Long because it writes every kind of row, each in a few lines.
    """
    gamma, r = params.barrier_gain, params.collision_radius
    own = 0.0 if body is None else float(body.own[0])
    x, v = position.tolist(), velocity_estimate.tolist()
    d_target, a = _unit(_minus(x, target.tolist()))
    a_dot_v = _dot(a, v)
    if standoff is None:
        matrix, upper = [a + [-1.0]], [a_dot_v - params.eta1 * d_target]
        kind, index = [ROW_TARGET], [-1]
    else:
        rho, rho_min = standoff
        sign = (d_target > rho) - (d_target < rho)
        # The class-K gain saturates at zeta (see rows.build_rows); the
        # keep-out row holds |x - x_d| >= rho_min without slack.
        matrix = [[sign * c for c in a] + [-1.0], [-c for c in a] + [0.0]]
        upper = [sign * a_dot_v - min(params.eta1 * abs(d_target - rho), params.input_limit),
                 -a_dot_v + gamma * (d_target - (rho_min + own))]
        kind, index = [ROW_TARGET, ROW_KEEPOUT], [-1, -1]
    head = len(upper)
    barrier, radius = [math.inf] * head, [math.nan] * head
    measured: list[float] | None = None if other_velocities is None else [math.nan] * head
    margin = 0.0 if standoff is None else float(reaction_margin(params, math.sqrt(_dot(v, v))))
    candidates: range | list[int] = range(len(kinds))
    if len(kinds) >= SCREEN_WITH_NUMPY_FROM:
        towards = others - position
        squared = np.einsum('ki,ki->k', towards, towards)
        near = ((squared <= params.sensing_radius ** 2) & (kinds != KIND_ABSENT)).nonzero()[0]
        if len(near) >= ROWS_WITH_NUMPY_FROM:
            part = _neighbour_arrays(params, velocity_estimate, towards, squared, kinds, near, standoff is not None,
                                     margin, own, body, other_velocities)
            return _assembled(params, position, velocity_estimate, surroundings, body, own, standoff is not None,
                              (matrix, upper, kind, index, barrier, radius, measured), part)
        candidates = near.tolist()
    points, kind_of, offsets = others.tolist(), kinds.tolist(), None if body is None else body.others.tolist()
    velocities = None if other_velocities is None else other_velocities.tolist()
    big_r = params.sensing_radius
    full_pair = velocities if standoff is not None else None  # moving neighbours' rows for the pair in full
    for j in candidates:
        point = points[j]
        distance = math.dist(x, point)
        if distance > big_r or kind_of[j] == KIND_ABSENT:
            continue
        row = _towards(x, point, distance)  # the row's -e; e . w is -(row . w), negation being exact
        size = r if offsets is None else r + own + offsets[j]
        h = distance - size
        moving = kind_of[j] == KIND_MOVING
        if standoff is not None and not moving:  # it stands, or moves as measured
            relative = 0.0 if velocities is None else -_dot(row, velocities[j])
        else:
            relative = -_dot(row, v)
        bound = gamma * (h - margin if moving else h) - relative
        if moving and full_pair is not None:  # its share not done: the pair in full
            bound = min(bound, 2 * gamma * (h - margin) + _dot(row, full_pair[j]))
        if measured is not None and velocities is not None:  # (both or neither)
            trusted = float(reaction_margin(params, math.sqrt(_dot(velocities[j], velocities[j]))))
            measured.append(2 * gamma * (h - trusted) + _dot(row, velocities[j]) if moving else math.nan)
        row.append(0.0)
        matrix.append(row)
        upper.append(bound)
        kind.append(ROW_NEIGHBOUR if moving else ROW_STATIC)
        index.append(j)
        barrier.append(h)
        radius.append(size)
    _obstacle_rows(params, x, v, surroundings, own, standoff is not None,
                   (matrix, upper, kind, index, barrier, radius, measured))
    rows = RowBatch(np.zeros(len(upper), dtype=np.intp), np.array(matrix), np.array(upper),
                    np.array(kind, dtype=np.int8), np.array(index, dtype=np.intp), np.array(barrier), 1,
                    np.array(radius), None if measured is None else np.array(measured))
    return _with_walls(params, rows, position, surroundings, body)


Columns = tuple[list, list, list, list, list, list, 'list | None']
"""The rows so far, as lists: matrix, upper, kind, index, barrier, radius, measured upper (or None)."""


def _obstacle_rows(params: ConvoyParams, x: list[float], v: list[float], surroundings: Surroundings, own: float,
                   standoff: bool, columns: Columns) -> None:
    """Append the obstacles' rows to ``columns``."""
    matrix, upper, kind, index, barrier, radius, measured = columns
    gamma = params.barrier_gain
    for k, (center, size) in enumerate(zip(surroundings.centers.tolist(), surroundings.radii.tolist(), strict=True)):
        distance, e = _unit(_minus(x, center))
        size += own
        h = distance - size
        matrix.append([-c for c in e] + [0.0])
        upper.append(gamma * h - (0.0 if standoff else _dot(e, v)))
        kind.append(ROW_OBSTACLE)
        index.append(k)
        barrier.append(h)
        radius.append(size)
        if measured is not None:
            measured.append(math.nan)


def _with_walls(params: ConvoyParams, rows: RowBatch, position: np.ndarray, surroundings: Surroundings,
                body: BodyOffsets | None) -> RowBatch:
    walls = surroundings.walls
    return rows if walls is None else with_walls(params, rows, position[None], walls, robot_groups(None, 1),
                                                 None if body is None else body.own)


def _neighbour_arrays(params: ConvoyParams, velocity_estimate: np.ndarray, towards: np.ndarray,
                      squared: np.ndarray, kinds: np.ndarray, near: np.ndarray, standoff: bool, margin: float,
                      own: float, body: BodyOffsets | None, other_velocities: np.ndarray | None) -> dict:
    """The rows of the neighbours ``near`` (indices into the others, all
    within R and present; ``towards`` (K, n) m each other's point less this
    robot's, ``squared`` (K,) m^2 its square), as arrays: the loop's
    arithmetic, row for row, in as few numpy calls as it takes (each costs
    about as much as the arithmetic of a row)."""
    gamma, n, count = params.barrier_gain, params.dimension, len(near)
    every = count == len(kinds)  # no gather needed
    if not every:
        towards, squared, kinds = towards[near], squared[near], kinds[near]
    velocities = other_velocities if every or other_velocities is None else other_velocities[near]
    distance = np.sqrt(squared)
    if distance.min() > COINCIDENT_M:
        e = towards / distance[:, None]
    else:  # two robots at one point: the first axis, as the loop
        apart = distance > COINCIDENT_M
        e = towards / np.where(apart, distance, 1.0)[:, None]
        e[~apart] = -np.eye(n)[0]
    size = params.collision_radius if body is None else \
        params.collision_radius + own + (body.others if every else body.others[near])
    h = distance - size
    moving = kinds == KIND_MOVING
    all_moving = bool(moving.all())
    seen = None if velocities is None else np.einsum('ki,ki->k', e, velocities)
    closing = e @ velocity_estimate  # -relative: e . v_hat; a standing neighbour (standoff): e . v_j, or 0
    held = h - margin
    if all_moving:
        bound = gamma * held + closing
    else:
        if standoff:
            closing = np.where(moving, closing, 0.0 if seen is None else seen)
        bound = gamma * np.where(moving, held, h) + closing
    measured = None
    if seen is not None and velocities is not None:  # (both or neither)
        in_full = 2 * gamma * held + seen  # a moving neighbour's share not done: the pair in full
        if standoff:
            bound = np.minimum(bound, in_full) if all_moving else np.where(moving, np.minimum(bound, in_full), bound)
        trusted = reaction_margin(params, np.sqrt(np.einsum('ki,ki->k', velocities, velocities)))
        measured = 2 * gamma * (h - trusted) + seen
        if not all_moving:
            measured[~moving] = math.nan
    rows = np.zeros((count, n + 1))
    rows[:, :n] = e
    return {'matrix': rows, 'upper': bound,
            'kind': np.full(count, ROW_NEIGHBOUR) if all_moving else np.where(moving, ROW_NEIGHBOUR, ROW_STATIC),
            'index': near, 'barrier': h, 'radius': np.full(count, size) if body is None else size,
            'measured': measured}


def _assembled(params: ConvoyParams, position: np.ndarray, velocity_estimate: np.ndarray,
               surroundings: Surroundings, body: BodyOffsets | None, own: float, standoff: bool, head: Columns,
               part: dict) -> RowBatch:
    """The head rows, the neighbours' rows (arrays) and the obstacles' rows, in that order."""
    tail: Columns | None = None
    if len(surroundings.radii):
        tail = ([], [], [], [], [], [], None if head[6] is None else [])
        _obstacle_rows(params, position.tolist(), velocity_estimate.tolist(), surroundings, own, standoff, tail)

    def joined(column: int, name: str, dtype: type = np.float64) -> np.ndarray:
        pieces: list[Any] = [head[column], part[name]] + ([] if tail is None else [tail[column]])
        return np.concatenate(pieces, dtype=dtype, casting='same_kind')

    upper = joined(1, 'upper')
    rows = RowBatch(np.zeros(len(upper), dtype=np.intp), joined(0, 'matrix'), upper, joined(2, 'kind', np.int8),
                    joined(3, 'index', np.intp), joined(4, 'barrier'), 1, joined(5, 'radius'),
                    None if head[6] is None else joined(6, 'measured'))
    return _with_walls(params, rows, position, surroundings, body)
