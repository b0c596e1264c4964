"""The paper's objectives (Definition definition_convoying1) as metrics.

This is the only place any objective or distance is computed: the
simulator's summary, the success-rate batch, the bag analysis, the fault
suite and the plots all call it.

Conventions. Positions are (N, n) arrays in metres (for unicycles, the
NID look-ahead points, the points the controller actually steers).

Spatial ordering: :mod:`.ordering`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from .geometry import Arena, Obstacle
from .ordering import (
    canonical_cycle,
    ordering_angles,
    ordering_measures,
    ordering_neighbour_distances,
    ordering_pairs,
    spatial_ordering,
)
from .params import ConvoyParams

__all__ = ['canonical_cycle', 'ordering_angles', 'ordering_neighbour_distances', 'ordering_pairs', 'spatial_ordering',
           'closest_approach', 'convoy_error', 'convoy_error_series', 'evaluate', 'hull_margin',
           'intervals_below', 'members_after', 'pairwise_distances', 'recovery_time', 'target_distances',
           'COLLISION_TOLERANCE_RATIO', 'Evaluation', 'Objective', 'Thresholds', 'Tolerances']


def convoy_error(positions: np.ndarray, target: np.ndarray) -> np.ndarray:
    """e = centroid - target (n,), metres (Objective 1)."""
    return np.mean(positions, axis=0) - target


def pairwise_distances(positions: np.ndarray) -> np.ndarray:
    """(..., N, N) distances between the robots of positions (..., N, n),
    metres, +inf on the diagonal."""
    diff = positions[..., :, None, :] - positions[..., None, :, :]
    distances = np.linalg.norm(diff, axis=-1)
    count = positions.shape[-2]
    distances[..., np.arange(count), np.arange(count)] = math.inf
    return distances


def closest_approach(points: np.ndarray) -> tuple[float, int, tuple[int, int]]:
    """Over a run, points (T, N, n): the smallest inter-robot distance (m),
    the step at which it first occurs and the pair (i, j), i < j."""
    if points.shape[1] < 2:
        return math.inf, 0, (-1, -1)
    distances = pairwise_distances(points)
    k, i, j = np.unravel_index(int(np.argmin(distances)), distances.shape)
    return float(distances[k, i, j]), int(k), (int(min(i, j)), int(max(i, j)))


def convoy_error_series(points: np.ndarray, target: np.ndarray, members: np.ndarray | None = None) -> np.ndarray:
    """e(t) = centroid of the members - target, (T, n) metres, for points
    (T, N, n) and target (T, n); members (T, N) bool (who counts at each
    step) or None for every robot."""
    if members is None:
        return points.mean(axis=1) - target
    return (points * members[:, :, None]).sum(axis=1) / np.maximum(members.sum(axis=1), 1)[:, None] - target


def members_after(robots: Sequence[str], gone: Sequence[str]) -> list[int]:
    """Indices of the robots that still count for Objectives 1-2 (not broken down)."""
    gone_set = set(gone)
    return [i for i, name in enumerate(robots) if name not in gone_set]


def recovery_time(times: np.ndarray, error: np.ndarray, onset_s: float, tolerance_m: float) -> float | None:
    """Seconds from ``onset_s`` until |e| <= tolerance for good (0 if it never
    left the band after the onset); None if it is outside at the end."""
    after = times >= onset_s
    if not after.any() or error[after][-1] > tolerance_m:
        return None
    outside = np.flatnonzero(after & (error > tolerance_m))
    if not len(outside):
        return 0.0
    last = outside[-1]
    return float(times[min(last + 1, len(times) - 1)] - onset_s)


def intervals_below(times: np.ndarray, values: np.ndarray, threshold: float) -> list[tuple[float, float, float]]:
    """(start s, end s, minimum) of every interval in which values (T,) < threshold."""
    below = values < threshold
    if not below.any():
        return []
    edges = np.flatnonzero(np.diff(np.concatenate([[0], below.astype(int), [0]])))
    return [(float(times[begin]), float(times[end - 1]), float(values[begin:end].min()))
            for begin, end in zip(edges[::2], edges[1::2], strict=True)]


def target_distances(positions: np.ndarray, target: np.ndarray) -> np.ndarray:
    """|x_i - x_d| per robot, metres: positions (..., N, n), target (..., n)."""
    return np.linalg.norm(positions - target[..., None, :], axis=-1)


def hull_margin(positions: np.ndarray, target: np.ndarray) -> float:
    """Signed distance (m) of the target inside the robots' convex hull.

    Positive: strictly inside, by that distance to the nearest facet; zero: on
    the boundary; negative: outside (minus the distance to the farthest-violated
    facet plane). A degenerate hull (robots collinear in 2D, coplanar in 3D)
    has no interior: the margin is minus the target's distance to the robots'
    affine span (0 if it lies in it).
    """
    n = positions.shape[1]
    if len(positions) >= n + 1:
        try:
            hull = ConvexHull(positions)
        except QhullError:
            hull = None
        if hull is not None:
            # equations: outward normal . x + offset <= 0 inside
            signed = hull.equations[:, :n] @ target + hull.equations[:, n]
            return float(-np.max(signed))
    centroid = positions.mean(axis=0)
    centred = positions - centroid
    _, singular, vt = np.linalg.svd(centred, full_matrices=True)
    rank = int(np.sum(singular > 1e-9))
    basis = vt[:rank]
    offset = target - centroid
    residual = offset - basis.T @ (basis @ offset)
    return -float(np.linalg.norm(residual))


# Two robots count as colliding below r - COLLISION_TOLERANCE_RATIO r: the
# discrete-time dip of a barrier that holds in continuous time stays far inside.
COLLISION_TOLERANCE_RATIO = 0.01


@dataclass(frozen=True)
class Tolerances:
    """Pass/fail thresholds. ``None`` fields are derived from the parameters."""

    convoy_error_m: float | None = None
    """Objective 1: final |e| <= this; default 0.05 r."""
    hull_margin_m: float = 0.0
    """Objective 1: final hull margin > this (target strictly inside)."""
    collision_tolerance_m: float | None = None
    """Objective 3: inter-robot distance >= r - this (discrete-time dip); default
    ``COLLISION_TOLERANCE_RATIO`` r."""
    target_keepout_m: float = 0.05
    """Objective 3: no robot closer to the target than this ("no overlap")."""
    steady_window_s: float | None = None
    """Objective 2 is judged over the last this many seconds; default 20 % of the run."""
    relative_speed_mps: float | None = None
    """Objective 2(a): ordering neighbours' steady relative speed (least-squares
    slope over the window) <= this; default 0.05 zeta."""
    input_tolerance_mps: float = 1e-9
    """Inputs within |u|_inf <= zeta + this."""

    def resolved(self, params: ConvoyParams, duration_s: float) -> 'Thresholds':
        """Every threshold as a number, the derived ones from the parameters."""
        r = params.collision_radius
        return Thresholds(
            convoy_error_m=0.05 * r if self.convoy_error_m is None else self.convoy_error_m,
            hull_margin_m=self.hull_margin_m,
            collision_tolerance_m=(COLLISION_TOLERANCE_RATIO * r if self.collision_tolerance_m is None
                                   else self.collision_tolerance_m),
            target_keepout_m=self.target_keepout_m,
            steady_window_s=0.2 * duration_s if self.steady_window_s is None else self.steady_window_s,
            relative_speed_mps=(0.05 * params.input_limit if self.relative_speed_mps is None
                                else self.relative_speed_mps),
            input_tolerance_mps=self.input_tolerance_mps,
        )


@dataclass(frozen=True)
class Thresholds:
    """:class:`Tolerances` resolved for one run: every field a number (same units)."""

    convoy_error_m: float
    hull_margin_m: float
    collision_tolerance_m: float
    target_keepout_m: float
    steady_window_s: float
    relative_speed_mps: float
    input_tolerance_mps: float


@dataclass
class Objective:
    """One pass/fail check with the value measured and the threshold used."""

    passed: bool
    value: Any
    threshold: str
    description: str


@dataclass
class Evaluation:
    """Everything :func:`evaluate` measures over a run."""

    final_error: list[float]
    final_error_norm: float
    convergence_time_s: float | None
    final_hull_margin: float
    final_ordering: list[int]
    final_ordering_pairs: list[tuple[int, int]]
    """The ordering neighbours at the end (:func:`.ordering.ordering_pairs`)."""
    ordering_steady: bool
    final_ordering_distances: list[float]
    max_relative_speed_mps: float
    min_inter_robot_distance: float
    """Between bodies (base_link), metres."""
    min_inter_robot_pair: tuple[int, int]
    min_inter_robot_time_s: float
    min_target_distance: float
    max_input_inf_norm: float | None
    tolerances: Thresholds
    min_controlled_point_distance: float = math.inf
    """Between the controlled points (the NID look-ahead), metres."""
    objectives: dict[str, Objective] = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        return all(o.passed for o in self.objectives.values())

    def to_dict(self, names: Sequence[str] | None = None) -> dict[str, Any]:
        """JSON-ready; with ``names`` the robot indices become robot names."""
        def name(i: int) -> Any:
            return names[i] if names is not None else i

        def finite(x: float | None) -> float | None:
            return None if x is None or not math.isfinite(x) else float(x)

        return {
            'passed': self.passed,
            'objectives': {k: {'passed': o.passed, 'value': o.value, 'threshold': o.threshold,
                               'description': o.description}
                           for k, o in self.objectives.items()},
            'final_error_m': self.final_error,
            'final_error_norm_m': self.final_error_norm,
            'convergence_time_s': self.convergence_time_s,
            'final_hull_margin_m': finite(self.final_hull_margin),
            'final_ordering': [name(i) for i in self.final_ordering],
            'final_ordering_pairs': [[name(i), name(j)] for i, j in self.final_ordering_pairs],
            'ordering_steady': self.ordering_steady,
            'final_ordering_distances_m': self.final_ordering_distances,
            'max_relative_speed_mps': self.max_relative_speed_mps,
            'min_inter_robot_distance_m': finite(self.min_inter_robot_distance),
            'min_inter_robot_pair': [name(i) for i in self.min_inter_robot_pair],
            'min_inter_robot_time_s': self.min_inter_robot_time_s,
            'min_controlled_point_distance_m': finite(self.min_controlled_point_distance),
            'min_target_distance_m': finite(self.min_target_distance),
            'max_input_inf_norm_mps': self.max_input_inf_norm,
            'tolerances': {k: v for k, v in self.tolerances.__dict__.items()},
        }


def arena_verdict(times: np.ndarray, bodies: np.ndarray, arena: Arena, tolerance_m: float) -> Objective:
    """Every body (T, N, >= 2) at least the arena's margin inside its walls, to
    ``tolerance_m``; 'left' lists (robot, first time s, deepest m) of the others."""
    clearance = arena.clearance(bodies)                       # (T, N)
    left = [{'robot': i, 'time_s': float(times[np.argmax(column < -tolerance_m)]), 'deepest_m': float(-column.min())}
            for i, column in enumerate(clearance.T) if np.any(column < -tolerance_m)]
    return Objective(passed=not left, value={'min_room_beyond_margin_m': float(clearance.min()), 'left': left},
                     threshold=f'every body >= {arena.margin:.4g} m inside the walls (- {tolerance_m:.4g} m)',
                     description='no robot left the arena')


def obstacle_verdict(times: np.ndarray, bodies: np.ndarray, obstacles: Sequence[Obstacle],
                     tolerance_m: float) -> Objective:
    """Every body (T, N, n) outside every obstacle (centre distance >= its
    radius), to ``tolerance_m``; 'entered' lists (robot, obstacle, first time
    s, deepest m) of the others."""
    centres = np.array([o.center for o in obstacles], dtype=float)
    radii = np.array([o.radius for o in obstacles], dtype=float)
    clearance = np.linalg.norm(bodies[:, :, None, :] - centres[None, None], axis=-1) - radii  # (T, N, O)
    entered = [{'robot': int(i), 'obstacle': int(k),
                'time_s': float(times[np.argmax(clearance[:, i, k] < -tolerance_m)]),
                'deepest_m': float(-clearance[:, i, k].min())}
               for i, k in zip(*np.nonzero(np.any(clearance < -tolerance_m, axis=0)), strict=True)]
    return Objective(passed=not entered, value={'min_clearance_m': float(clearance.min()), 'entered': entered},
                     threshold=f'every body >= an obstacle\'s radius from its centre (- {tolerance_m:.4g} m)',
                     description='no robot inside an obstacle')


def convergence_time(times: np.ndarray, error_norms: np.ndarray, tolerance: float) -> float | None:
    """First time after which |e| stays <= tolerance to the end; None if it never does."""
    outside = np.flatnonzero(error_norms > tolerance)
    if len(outside) == 0:
        return float(times[0])
    last = int(outside[-1])
    if last == len(times) - 1:
        return None
    return float(times[last + 1])


def _objectives(params: ConvoyParams, tol: Thresholds, final_error_norm: float, margin: float, steady: bool,
                max_rel_speed: float, ordering_distances: np.ndarray, min_d: float, min_target: float,
                max_input: float | None) -> dict[str, Objective]:
    """The pass/fail verdicts of :func:`evaluate` from its measurements."""
    r, big_r = params.collision_radius, params.sensing_radius
    objectives = {
        'objective_1_convex_hull_convoying': Objective(
            passed=bool(final_error_norm <= tol.convoy_error_m and margin > tol.hull_margin_m),
            value={'final_error_norm_m': float(final_error_norm), 'final_hull_margin_m': margin},
            threshold=f'|e| <= {tol.convoy_error_m:.4g} m and hull margin > {tol.hull_margin_m:.4g} m',
            description='centroid on the target, target strictly inside the hull'),
        'objective_2_flexible_ordering': Objective(
            passed=bool(steady and max_rel_speed <= tol.relative_speed_mps
                        and np.all(ordering_distances >= r - tol.collision_tolerance_m)
                        and np.all(ordering_distances < big_r)),
            value={'steady': steady, 'max_relative_speed_mps': max_rel_speed,
                   'ordering_distances_m': [float(x) for x in ordering_distances]},
            threshold=(f'the same ordering neighbours over the last {tol.steady_window_s:.4g} s, '
                       f'relative speed <= {tol.relative_speed_mps:.4g} m/s, '
                       f'r <= neighbour distance < R = {big_r:.4g} m'),
            description='steady ordering, ordering neighbours between r and R'),
        'objective_3_collision_overlap_avoidance': Objective(
            passed=bool(min_d >= r - tol.collision_tolerance_m
                        and min_target > tol.target_keepout_m),
            value={'min_inter_robot_distance_m': min_d if math.isfinite(min_d) else None,
                   'min_target_distance_m': min_target, 'between': 'bodies (base_link)'},
            threshold=(f'inter-robot >= r - {tol.collision_tolerance_m:.4g} m '
                       f'= {r - tol.collision_tolerance_m:.4g} m, '
                       f'robot-target > {tol.target_keepout_m:.4g} m'),
            description='no inter-robot collision, no robot on the target'),
    }
    if max_input is not None:
        objectives['input_bound'] = Objective(
            passed=bool(max_input <= params.input_limit + tol.input_tolerance_mps),
            value=max_input, threshold=f'|u|_inf <= zeta = {params.input_limit:.4g} m/s',
            description='every commanded velocity within the input limit')
    return objectives


def evaluate(times: np.ndarray, positions: np.ndarray, target: np.ndarray,
             params: ConvoyParams, inputs: np.ndarray | None = None,
             members: Sequence[int] | None = None,
             tolerances: Tolerances | None = None, bodies: np.ndarray | None = None,
             arena: Arena | None = None, obstacles: Sequence[Obstacle] = ()) -> Evaluation:
    """Judge a run against the three objectives.

    times (T,) seconds; positions (T, N, n) metres, the points the controller
    steers; target (T, n) metres; inputs (T, N, n) commanded u (m/s) or None;
    members: robots that count for Objectives 1-2 at the end (e.g. the
    survivors of a breakdown; default all); bodies (T, N, n): the robots'
    body reference points (base_link), default the positions. Objectives 1-2
    are judged on the controlled points, Objective 3 between bodies (and the
    controlled points' closest approach is reported beside it); it always
    covers every robot. With an ``arena``, an 'arena' verdict: every body
    stayed at least its margin inside the walls (to the collision tolerance);
    with ``obstacles``, an 'obstacles' verdict: no body inside one (to the
    collision tolerance).
    """
    times = np.asarray(times, dtype=float)
    positions = np.asarray(positions, dtype=float)
    target = np.asarray(target, dtype=float)
    duration = float(times[-1] - times[0]) if len(times) > 1 else 0.0
    tol = (tolerances or Tolerances()).resolved(params, duration)
    member_idx = list(range(positions.shape[1])) if members is None else list(members)
    group = positions[:, member_idx, :]

    errors = convoy_error_series(group, target)
    error_norms = np.linalg.norm(errors, axis=1)
    final_error = errors[-1]
    t_conv = convergence_time(times, error_norms, tol.convoy_error_m)
    margin = hull_margin(group[-1], target[-1])

    window = times >= times[-1] - tol.steady_window_s
    final_ordering, pairs, steady, ordering_distances, max_rel_speed = ordering_measures(
        times, group, member_idx, window)

    body = positions if bodies is None else np.asarray(bodies, dtype=float)
    min_d, min_k, pair = closest_approach(body)
    min_t = float(times[min_k])
    min_points, _, _ = closest_approach(positions)
    min_target = float(np.min(target_distances(body, target)))
    max_input = None if inputs is None else float(np.max(np.abs(inputs)))

    objectives = _objectives(params, tol, float(error_norms[-1]), margin, steady, max_rel_speed,
                             ordering_distances, min_d, min_target, max_input)
    if arena is not None:
        objectives['arena'] = arena_verdict(times, body, arena, tol.collision_tolerance_m)
    if obstacles:
        objectives['obstacles'] = obstacle_verdict(times, body, obstacles, tol.collision_tolerance_m)
    return Evaluation(
        final_error=[float(x) for x in final_error], final_error_norm=float(error_norms[-1]),
        convergence_time_s=t_conv, final_hull_margin=margin, final_ordering=final_ordering,
        final_ordering_pairs=pairs, ordering_steady=steady,
        final_ordering_distances=[float(x) for x in ordering_distances],
        max_relative_speed_mps=max_rel_speed, min_inter_robot_distance=min_d,
        min_inter_robot_pair=pair, min_inter_robot_time_s=min_t, min_target_distance=min_target,
        max_input_inf_norm=max_input, tolerances=tol, objectives=objectives,
        min_controlled_point_distance=min_points)
