"""The spatial ordering of a formation (Objective 2 of the paper).

Spatial ordering s[1..N]:
  * 2D: robots sorted anticlockwise by the angle of x_i - centroid, angles in
    [0, 2 pi) measured from the +x axis, so s[1] is the robot with the smallest
    angle (as in the paper's Fig. illustration_ordering).
  * 3D: the same rule in the best-fit plane of the robots (the plane through
    the centroid spanned by the two leading principal axes). The plane's first
    axis is the leading principal axis with its largest component made
    positive; the second completes a right-handed frame with the normal (the
    least principal axis, oriented with a non-negative z component, else +x).

Objective 2 is judged on *ordering neighbours* (:func:`ordering_pairs`):
  * 2D: consecutive robots of the cyclic order above;
  * 3D: robots that share an edge of the formation's convex hull (edges
    inside a face, between triangles less than ``FIRM_DEG`` apart, do not
    count). The cyclic order in a best-fit plane is ill-posed for a
    formation spread in 3D: robots spread over a sphere have no preferred
    plane, and the order flips as the plane's axes wander while the
    formation stands still. The hull's adjacency is what stays fixed while
    the formation keeps its shape. A formation that is flat (degenerate hull)
    uses the cyclic order in its plane.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from scipy.spatial import ConvexHull, QhullError

# A hull edge whose two triangles' planes differ by less than EDGE_DEG lies
# inside one face (a square face's diagonal: noise flips it), no adjacency;
# above FIRM_DEG it is an ordering pair. Between the two it may come and
# go without the ordering counting as changed (hysteresis).
EDGE_DEG = 5.0
FIRM_DEG = 15.0


def _plane_axes(centred: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two orthonormal in-plane axes of the best-fit plane (3D ordering rule)."""
    _, _, vt = np.linalg.svd(centred, full_matrices=True)
    first, normal = vt[0], vt[-1]
    if first[np.argmax(np.abs(first))] < 0:
        first = -first
    if normal[2] < -1e-12 or (abs(normal[2]) <= 1e-12 and normal[0] < 0):
        normal = -normal
    second = np.cross(normal, first)
    return first, second


def ordering_angles(positions: np.ndarray) -> np.ndarray:
    """Angle (rad, [0, 2 pi)) of each robot around the centroid, per the ordering rule."""
    centred = positions - positions.mean(axis=0)
    if positions.shape[1] == 3:
        first, second = _plane_axes(centred)
        planar = np.stack([centred @ first, centred @ second], axis=1)
    else:
        planar = centred
    return np.mod(np.arctan2(planar[:, 1], planar[:, 0]), 2 * math.pi)


def spatial_ordering(positions: np.ndarray) -> list[int]:
    """s[1..N] as 0-based robot indices, anticlockwise from the smallest angle."""
    return [int(i) for i in np.argsort(ordering_angles(positions), kind='stable')]


def canonical_cycle(ordering: Sequence[int]) -> tuple[int, ...]:
    """The ordering as a cycle starting at its smallest index (rotation-invariant).

    The paper's s[1] depends on which robot has the smallest angle, which
    changes whenever the formation rotates; the cyclic order is what
    Objective 2 asks to be steady.
    """
    ordering = list(ordering)
    start = ordering.index(min(ordering))
    return tuple(ordering[start:] + ordering[:start])


def ordering_neighbour_distances(positions: np.ndarray, ordering: Sequence[int]) -> np.ndarray:
    """|x_s[i] - x_s[i+1]| for i = 1..N (cyclic), metres."""
    ordered = positions[list(ordering)]
    return np.linalg.norm(ordered - np.roll(ordered, -1, axis=0), axis=1)


def ordering_pairs(positions: np.ndarray, min_angle_deg: float = FIRM_DEG) -> tuple[tuple[int, int], ...]:
    """The ordering neighbours (module docstring) as sorted (i, j), i < j: in
    3D the hull edges whose faces meet at more than ``min_angle_deg``."""
    return tuple(pair for pair, angle in ordering_graph(positions).items() if angle > min_angle_deg)


def ordering_graph(positions: np.ndarray) -> dict[tuple[int, int], float]:
    """Every candidate ordering pair (i < j) with the angle (degrees) between
    the hull faces that meet at it (3D); 180 for the 2D cycle's pairs."""
    count, n = positions.shape
    if n == 3 and count >= 4:
        edges = _hull_edges(positions)
        if edges is not None:
            return edges
    cycle = spatial_ordering(positions)
    if count < 2:
        return {}
    pairs = zip(cycle, cycle[1:] + cycle[:1], strict=True) if count >= 3 else [tuple(cycle)]
    return {(min(a, b), max(a, b)): 180.0 for a, b in pairs}


def steady_pairs(samples: Sequence[dict[tuple[int, int], float]], final: dict[tuple[int, int], float]) -> bool:
    """Objective 2(b)'s "steady ordering" over samples of :func:`ordering_graph`,
    with hysteresis: every firm pair of a sample is a pair (above
    ``EDGE_DEG``) at the end, and every firm pair at the end is a pair in
    every sample. A face diagonal that flickers between nearly coplanar
    triangles changes nothing."""
    def firm(graph: dict[tuple[int, int], float]) -> set[tuple[int, int]]:
        return {pair for pair, angle in graph.items() if angle > FIRM_DEG}

    def present(graph: dict[tuple[int, int], float]) -> set[tuple[int, int]]:
        return {pair for pair, angle in graph.items() if angle > EDGE_DEG}

    final_firm, final_present = firm(final), present(final)
    return all(firm(sample) <= final_present and final_firm <= present(sample) for sample in samples)


def _hull_edges(positions: np.ndarray) -> dict[tuple[int, int], float] | None:
    """The convex hull's edges, each with the angle (degrees) between the
    normals of its two faces; None when the hull is flat."""
    try:
        hull = ConvexHull(positions)
    except QhullError:
        return None
    normals = hull.equations[:, :3]
    edges: dict[tuple[int, int], float] = {}
    for facet, (vertices, across) in enumerate(zip(hull.simplices, hull.neighbors, strict=True)):
        for k in range(3):
            a, b = (int(v) for v in np.delete(vertices, k))
            cosine = float(np.clip(normals[facet] @ normals[across[k]], -1.0, 1.0))
            edges[(min(a, b), max(a, b))] = math.degrees(math.acos(cosine))
    return edges


def ordering_measures(times: np.ndarray, group: np.ndarray, member_idx: list[int],
              window: np.ndarray) -> tuple[list[int], list[tuple[int, int]], bool, np.ndarray, float]:
    """Objective 2 over the window (``window`` (T,) bool of ``times`` (T,) s;
    ``group`` (T, M, n) m the members' positions, ``member_idx`` their robot
    indices): the final ordering s[1..N] and ordering
    neighbours (robot indices), whether the ordering neighbours stayed the same
    pairs, the final ordering neighbours' distances (m) and their largest
    steady relative speed (m/s)."""
    idx = np.flatnonzero(window)
    final_graph = ordering_graph(group[-1])
    steady = steady_pairs([ordering_graph(group[k]) for k in idx], final_graph)
    final_pairs = np.array([pair for pair, angle in final_graph.items() if angle > FIRM_DEG], dtype=int).reshape(-1, 2)
    first, second = final_pairs[:, 0], final_pairs[:, 1]
    distances = np.linalg.norm(group[-1, first] - group[-1, second], axis=1)
    # Objective 2(a): the steady relative velocity of ordering neighbours,
    # the least-squares slope of each relative position over the window (a
    # per-sample finite difference would measure odometry noise instead).
    max_rel_speed = 0.0
    if len(idx) >= 2 and len(final_pairs):
        relative = group[idx][:, first] - group[idx][:, second]         # (W, P, n)
        t = times[idx] - times[idx].mean()
        slopes = np.tensordot(t, relative - relative.mean(axis=0), axes=(0, 0)) / float(t @ t)
        max_rel_speed = float(np.max(np.linalg.norm(slopes, axis=-1)))
    final_ordering = [member_idx[i] for i in spatial_ordering(group[-1])]
    pairs = [(member_idx[a], member_idx[b]) for a, b in final_pairs]
    return final_ordering, pairs, steady, distances, max_rel_speed
