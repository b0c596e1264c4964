"""Body rows: barriers on the distance between robots' bodies (base_link).

A planar robot is steered through a point l ahead of its base, and its
pair rows keep those points r + l_i + l_j apart: then the bodies are r
apart (|p_i - p_j| >= |q_i - q_j| - l_i - l_j). That holds from starts
where the points are that far apart, and the pair rows keep it (their
barrier is forward invariant). Robots parked close together (a depot, a
charging row) stand with their bodies r apart and their points closer
than r + l_i + l_j: there the point rows start violated, and demand a
recovery the box may not allow.

Under the near-identity diffeomorphism the base moves with v e = e e^T u
(e the heading): linear in u. So a barrier on the bodies' distance,
h = |p_i - p_j| - r, is one linear row per pair (a CBF row, Ames et al.
2017):

    -(n . e_i) (e_i . u) <= gamma h                        a cooperating neighbour (it keeps the same
                                                            row: between them, dh/dt >= -2 gamma h)
    -(n . e_i) (e_i . u) <= gamma h - n . e_j (e_j . v_j)   a neighbour that does not cooperate (broken,
                                                            silent), its point measured moving at v_j

with n = (p_i - p_j) / |p_i - p_j|: a base moves with the projection of
its point's velocity onto its heading, e_j (e_j . v_j). Where the other's
heading is not known (a robot heard over a network model), |v_j| bounds
that, whatever the heading.

Every cooperating pair shares its body row, cars included: the row asks
only for a base speed along the heading, and ``v = 0`` is one every base
can execute (it lies in a car's cone, .steering). So ``u = 0`` satisfies
every body row while the bodies are r apart and the others stand or
cooperate: standing still never brings two bodies closer, and no robot is
squeezed between two body rows. (A pair's point rows are kept in full when
one is a car, because a car cannot always take its share of a point's
velocity; taking the body rows in full too would let a car that drives at
a unicycle squeeze it against its other neighbours.)

Where a pair's point row is violated, its body row joins the QP; where it
is violated by more than two robots can close in one control period at
the box limit (:func:`closing_allowance_m`: beyond what the discretization
explains), the body row takes the point row's place. The point row then
recovers as the fleet spreads, and comes back once it holds again. Where
the point row holds it implies the body distance. Every pair's body row is
also kept aside (:class:`BodyRows`) for the fallback chain, which keeps
them hard until its last resort.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..geometry import unit_vectors
from ..params import ConvoyParams
from ..vocabulary import KIND_STANDING, ROW_ARENA, ROW_BODY, ROW_NEIGHBOUR, ROW_OBSTACLE, ROW_STATIC
from .rows import BodyOffsets, ConstraintSet, RowBatch
from .solvers import FEASIBILITY_TOL, INFINITY
from .surroundings import Surroundings


@dataclass(frozen=True)
class BodyPoses:
    """Where the robots' bodies (base_link) are, for the body rows (2D)."""

    own: np.ndarray
    """(B, 2) m, each robot of the batch."""
    headings: np.ndarray
    """(B,) rad, their headings."""
    others: np.ndarray
    """(K, 2) m shared by the batch, or (B, K, 2): the other robots' bodies,
    in the order of the controller's ``others``."""
    reach: np.ndarray | None = None
    """(K,) or (B, K) m: how far each other may have moved since it was
    heard (added to r); None: 0."""
    other_headings: np.ndarray | None = None
    """(K,) or (B, K) rad, the others' headings (their bases move along
    them); None: not known."""


@dataclass(frozen=True)
class BodyRows:
    """The body row of every pair row of a batch (planar owners only)."""

    pair: np.ndarray
    """(P,) the index of the pair's row in the batch's rows."""
    matrix: np.ndarray
    """(P, n + 1) rows over [u, delta]."""
    upper: np.ndarray
    barrier: np.ndarray
    """(P,) m: |p_i - p_j| - r - reach."""
    radius: np.ndarray
    normal: np.ndarray | None = None
    """(P, 2) the unit vectors from the other's body to the owner's."""


def closing_allowance_m(params: ConvoyParams) -> float:
    """How much closer two controlled points can come in one control
    period at the box limit, m: 2 zeta sqrt(n) T."""
    return 2.0 * params.input_limit * math.sqrt(params.dimension) * params.control_period_s


def body_rows(params: ConvoyParams, rows: RowBatch, body: BodyOffsets, poses: BodyPoses,
              kinds: np.ndarray | None = None, other_velocities: np.ndarray | None = None) -> BodyRows:
    """The body rows of ``rows``' pair rows whose owner is planar (its offset > 0).

    ``kinds`` ((K,) or (B, K) :class:`~..vocabulary.NeighbourKind`): a
    STANDING neighbour does not cooperate, the rest share their rows (None:
    a static-kind row's neighbour does not cooperate). ``other_velocities``
    ((K, n) or (B, K, n) m/s, the others' measured point velocities): bound
    the speed of a neighbour that does not cooperate; without them it is
    taken to stand."""
    n = rows.matrix.shape[1] - 1
    pairs = np.flatnonzero(((rows.kind == ROW_NEIGHBOUR) | (rows.kind == ROW_STATIC)) & (body.own[rows.owner] > 0))
    owner, index = rows.owner[pairs], rows.index[pairs]
    others = poses.others[index] if poses.others.ndim == 2 else poses.others[owner, index]
    distance, normal = unit_vectors(poses.own[owner] - others)
    reach = np.zeros(len(pairs)) if poses.reach is None else (
        poses.reach[index] if poses.reach.ndim == 1 else poses.reach[owner, index])
    radius = params.collision_radius + reach
    barrier = distance - radius
    heading = np.stack([np.cos(poses.headings[owner]), np.sin(poses.headings[owner])], axis=1)
    along = np.einsum('ij,ij->i', normal, heading)
    matrix = np.zeros((len(pairs), n + 1))
    matrix[:, :2] = -along[:, None] * heading
    upper = params.barrier_gain * barrier
    if kinds is None:
        alone = rows.kind[pairs] == ROW_STATIC
    else:
        alone = (kinds[index] if kinds.ndim == 1 else kinds[owner, index]) == KIND_STANDING
    if other_velocities is not None and alone.any():
        velocity = other_velocities[index] if other_velocities.ndim == 2 else other_velocities[owner, index]
        if poses.other_headings is None:  # the base's speed is at most its point's
            closing = np.linalg.norm(velocity, axis=1)
        else:
            theirs = (poses.other_headings[index] if poses.other_headings.ndim == 1
                      else poses.other_headings[owner, index])
            axis = np.stack([np.cos(theirs), np.sin(theirs)], axis=1)
            closing = np.einsum('ij,ij->i', normal, axis) * np.einsum('ij,ij->i', axis, velocity[:, :2])
        upper = np.where(alone, upper - closing, upper)
    return BodyRows(pairs, matrix, upper, barrier, radius, normal)


def standing_body_rows(params: ConvoyParams, rows: RowBatch, body: BodyOffsets, poses: BodyPoses,
                       surroundings: Surroundings) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(row (S,) the index of the obstacle or wall row in the batch, matrix
    (S, n + 1), upper (S,), barrier (S,) m) of the body rows of the obstacle
    and wall rows of planar owners whose point row is violated: a post or a
    wall stands, so the body row is -(n . e) (e . u) <= gamma (|p - c_k| - r_k)
    for an obstacle and (n_w . e) (e . u) <= gamma (o_w - margin - n_w . p)
    for a wall (a row's index is into ``surroundings``' arrays)."""
    n = rows.matrix.shape[1] - 1
    planar = body.own[rows.owner] > 0
    wanted = planar & (rows.barrier < 0.0)
    if not wanted.any():  # (the common case: nothing to add)
        return np.zeros(0, dtype=int), np.zeros((0, n + 1)), np.zeros(0), np.zeros(0)
    walls = surroundings.walls
    on_posts = np.flatnonzero(wanted & (rows.kind == ROW_OBSTACLE)) if len(surroundings.radii) else np.zeros(0, int)
    on_walls = np.flatnonzero(wanted & (rows.kind == ROW_ARENA)) if walls is not None else np.zeros(0, int)
    at = np.concatenate([on_posts, on_walls]).astype(int)
    owner = rows.owner[at]
    heading = np.stack([np.cos(poses.headings[owner]), np.sin(poses.headings[owner])], axis=1)
    outward = np.zeros((len(at), 2))
    barrier = np.zeros(len(at))
    if len(on_posts):
        centres, radii = surroundings.centers, surroundings.radii
        k = rows.index[on_posts]
        distance, normal = unit_vectors(poses.own[rows.owner[on_posts]] - centres[k, :2])
        outward[:len(on_posts)], barrier[:len(on_posts)] = normal, distance - radii[k]
    if len(on_walls) and walls is not None:
        w = rows.index[on_walls]
        inward = -walls.normals[w]
        outward[len(on_posts):] = inward
        barrier[len(on_posts):] = walls.offsets[w] - walls.margins[w] + np.einsum(
            'ij,ij->i', inward, poses.own[rows.owner[on_walls], :2])
    along = np.einsum('ij,ij->i', outward, heading)
    matrix = np.zeros((len(at), n + 1))
    matrix[:, :2] = -along[:, None] * heading
    return at, matrix, params.barrier_gain * barrier, barrier


def with_body_rows(params: ConvoyParams, rows: RowBatch, body: BodyOffsets | None, poses: BodyPoses | None,
                   kinds: np.ndarray | None = None, other_velocities: np.ndarray | None = None,
                   surroundings: Surroundings | None = None) -> RowBatch:
    """``rows`` with every planar pair's body row kept aside (``rows.bodies``)
    and, for each pair, obstacle or wall whose point row is violated, the
    body row appended (kind BODY for a pair, the obstacle's or the wall's
    own kind for those); where that is by more than
    :func:`closing_allowance_m`, the point row stays for what reads its
    geometry (the spreading, the detour) but asks nothing of the QP (its
    bound is the solvers' infinity). Unchanged without ``poses`` or planar
    robots."""
    if poses is None or body is None or not np.any(body.own > 0):
        return rows
    bodies = body_rows(params, rows, body, poses, kinds, other_velocities)
    rows.bodies = bodies
    joined = rows.barrier[bodies.pair] < 0.0
    posts, post_matrix, post_upper, post_barrier = standing_body_rows(
        params, rows, body, poses, surroundings if surroundings is not None else Surroundings.one(params.dimension))
    if not joined.any() and not len(posts):
        return rows
    at = np.concatenate([bodies.pair[joined], posts]).astype(int)
    replaced = at[rows.barrier[at] < -closing_allowance_m(params)]
    rows.upper[replaced] = INFINITY
    if rows.measured_upper is not None:
        rows.measured_upper[replaced] = math.nan
    added = len(at)
    kind = np.concatenate([np.full(int(joined.sum()), ROW_BODY, dtype=rows.kind.dtype), rows.kind[posts]])
    radius = None if rows.radius is None else np.concatenate(
        [rows.radius, bodies.radius[joined], rows.radius[posts] - body.own[rows.owner[posts]]])
    return RowBatch(np.concatenate([rows.owner, rows.owner[at]]),
                    np.vstack([rows.matrix, bodies.matrix[joined], post_matrix]),
                    np.concatenate([rows.upper, bodies.upper[joined], post_upper]),
                    np.concatenate([rows.kind, kind]), np.concatenate([rows.index, rows.index[at]]),
                    np.concatenate([rows.barrier, bodies.barrier[joined], post_barrier]), rows.count, radius,
                    None if rows.measured_upper is None else np.concatenate([rows.measured_upper,
                                                                              np.full(added, math.nan)]),
                    bodies)


def slid_along_contacts(params: ConvoyParams, rows: RowBatch, nominal: np.ndarray) -> np.ndarray:
    """(B, n) ``nominal`` less, for each body in contact with another (its
    point row violated, the bodies within :func:`closing_allowance_m` of
    r), its part towards that body: it slides along the contact.

    For a point row the QP itself slides a robot along the barrier: the row
    bounds u's component along the normal and leaves the rest. A body row
    bounds only the base's speed along its heading, and leaves the turning
    free: a unicycle whose nominal points into the other body turns until
    it heads there and then stands, at h = 0, for good (two robots leaving
    a depot lock each other that way). Taking the part into the contact out
    of the nominal makes it turn along the contact instead, as a point
    would slide."""
    bodies = rows.bodies
    if bodies is None or bodies.normal is None or not len(bodies.pair):
        return nominal
    contact = (rows.barrier[bodies.pair] < 0.0) & (bodies.barrier < closing_allowance_m(params))
    if not contact.any():
        return nominal
    slid = nominal.copy()
    for at in np.flatnonzero(contact).tolist():
        robot = int(rows.owner[bodies.pair[at]])
        normal = bodies.normal[at]
        into = float(slid[robot, :2] @ normal)
        if into < 0.0:
            slid[robot, :2] -= into * normal
    return slid


def bodies_let_closer(constraints: ConstraintSet, u: np.ndarray) -> list[int]:
    """The neighbours (indices into the others) whose body row ``u``
    violates: the pairs a fallback that softened them lets closer."""
    n = len(u)
    closer: set[int] = set()
    chosen = constraints.kind == ROW_BODY
    if chosen.any():
        residual = constraints.matrix[chosen, :n] @ u - constraints.upper[chosen]
        closer.update(constraints.index[chosen][residual > FEASIBILITY_TOL].tolist())
    if constraints.body_matrix is not None and constraints.body_upper is not None \
            and constraints.body_index is not None and len(constraints.body_matrix):
        residual = constraints.body_matrix[:, :n] @ u - constraints.body_upper
        closer.update(constraints.body_index[residual > FEASIBILITY_TOL].tolist())
    return sorted(int(j) for j in closer)
