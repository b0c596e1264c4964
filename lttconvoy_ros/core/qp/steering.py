"""Car-like robots: a tracking law that a car can follow, filtered by the barriers.

Through the NID a robot's controlled point moves with
u = v e_theta + l omega e_perp. A car-like base turns at most
|omega| <= |v| / R_min, so the velocities it can give its controlled point
form a double cone around its heading,

    |u . e_perp| <= k |u . e_theta|,   k = l / R_min (the cone's slope),

and 0. One nappe of it (forward, or backward) is two linear rows through
the origin: adding them to a robot's barrier rows keeps u = 0 feasible
whenever the barriers alone allow standing still.

A point-mass answer (the QP's) asks a car for sideways motion it cannot make;
steering towards it makes the car orbit or oscillate. So a car-like robot
follows a tracking law for cars instead (Kanayama et al., "A stable tracking
control method for an autonomous mobile robot", 1990), towards a reference
that moves with the target:

- the reference position is the car's own controlled point moved by the
  fleet's centroid error (turned about the target by at most 60 degrees
  from the car's own bearing, so that the way there never crosses the
  keep-out) and put radially into a band around the standoff circle, or
  onto it at a standing target (no assigned slot: where the car is, is its
  place; the robots that can move sideways arrange the rest of the hull
  around it); in a fleet of cars alone, which has no such robot, each car's
  bearing is instead its place in the fleet's cyclic order, evenly spaced
  round the target (:func:`ring_slot_bearings`), at the same distance;
- the reference heading is the target's direction of travel (or the opposite
  one, driven backwards, when reversing is allowed and that is nearer); at
  a standing target, the bearing of the reference point, with v_r falling
  with the distance to it (k_x times it, at most zeta), where the car parks;
- (v, omega) = (v_r cos e_theta + k_x e_x, v_r (k_y e_y + k_theta sin e_theta)),
  the errors in the car's frame, v_r the target's speed; then |v| <= zeta and
  |omega| <= |v| / R_min, and u_ref = v e_theta + l omega e_perp.

The command is then the barrier QP's safety filter: the u nearest u_ref
that satisfies every hard row (collisions, obstacles, walls, keep-out) and
the two rows of the nappe u_ref lies in. The base executes exactly the
velocity the barriers were written for, so the collision guarantee between
bodies holds for the car as for a unicycle, to the discretization and to
the base's steering and speed lag.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..vocabulary import KIND_MOVING, KIND_STEERED
from .backing_out import Stalls
from .surroundings import Walls, robot_groups

# Reverse the direction of travel when the heading is more than this far
# (cos of 120 degrees) from the reference: a hysteresis against cusps.
REVERSE_COS = -0.5
# Below this target speed (m/s) there is no direction of travel to align with.
STANDSTILL_MPS = 1e-3
# Gains of the tracking law: k_x (1/s); k_y (1/m^2) and k_theta (1/m) in
# units of the minimum turning radius. Linearised about its reference, a
# car's lateral and heading errors follow s^2 + k_theta v s + k_y v^2 = 0
# (v the target's speed): k_y = (c / R_min)^2 and k_theta = 2 c / R_min make
# them critically damped, with the time constant R_min / (c v); larger
# errors turn the car at full lock. c = 2: 14 s at 0.05 m/s (c = 1 took
# 27 s, and fleets of cars alone were still settling when their runs ended:
# docs/paper_fleet.md).
ALONG_GAIN_PER_S = 0.5
ACROSS_GAIN_TIMES_RMIN_SQ = 4.0
HEADING_GAIN_TIMES_RMIN = 4.0
# While the heading is off, the car drives at least this fraction of zeta
# (times the sine of the heading error) so that it turns in seconds, not minutes.
TURN_SPEED_RATIO = 0.5
# The reference keeps this much room (m) from the walls beyond the margin:
# a car cannot back away from a wall sideways.
WALL_ROOM_M = 0.05
# The band around the standoff sphere a car's reference stays in, as
# fractions of its radius inwards and outwards. Wide outwards: at the target's
# speed a car corrects a sideways offset only over tens of seconds (its yaw
# rate is at most v / R_min), so where it already is should count as its
# place; the robots that can move sideways balance the hull around it.
BAND_INNER_RATIO = 0.3
BAND_OUTER_RATIO = 0.5
# How far round the target (rad) a car's reference may be from the car's own
# bearing: a centroid error larger than the ring would otherwise put it on
# the far side, the way there through the target.
MAX_REFERENCE_TURN_RAD = np.pi / 3


@dataclass
class Steering:
    """The car-like robots of one batch and what they can execute."""

    robots: np.ndarray
    """(S,) their indices in the batch."""
    headings: np.ndarray
    """(S,) rad."""
    slope: np.ndarray
    """(S,) k = l / R_min of each."""
    can_reverse: np.ndarray
    """(S,) bool."""
    directions: np.ndarray
    """(S,) +1 forward, -1 backward: the last step's on the way in, this step's on the way out."""
    turn_rates: np.ndarray | None = None
    """(S,) rad/s: the target's estimated turn rate (.estimator), the
    tracking law's feed-forward omega_r; None for 0."""
    cars_only: np.ndarray | None = None
    """(S,) bool: the car belongs to a fleet of cars alone (its places from
    :func:`ring_slot_bearings`); None: none does."""
    stalls: Stalls | None = None
    """What each car's backing out of a standstill carries between steps
    (:mod:`.backing_out`), updated in place; None: no car backs out."""


@dataclass(frozen=True)
class TrackingInput:
    """What the tracking law needs of each car (arrays over S cars)."""

    points: np.ndarray
    """(S, n) controlled points, m."""
    targets: np.ndarray
    """(S, n) target positions, m."""
    target_velocities: np.ndarray
    """(S, n) v_hat, m/s."""
    centroid_errors: np.ndarray
    """(S, n) fleet centroid minus target, m (0 for the paper's formulation)."""
    standoff_radius: float | np.ndarray
    """rho, m (one, or (S,) one per car)."""
    walls: Walls | None = None
    """Walls the reference stays inside (with their margin, the look-ahead and ``WALL_ROOM_M``): each car's group's."""
    groups: np.ndarray | None = None
    """(S,) each car's group of ``walls`` (None: all the one group 0)."""
    slot_bearings: np.ndarray | None = None
    """(S,) rad: a car's place on the ring as a bearing round the target
    (:func:`ring_slot_bearings`), NaN for a car that takes its own bearing; None: all do."""


def axes(headings: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(S, 2) e_theta and e_perp."""
    c, s = np.cos(headings), np.sin(headings)
    return np.stack([c, s], axis=-1), np.stack([-s, c], axis=-1)


def ring_slot_bearings(points: np.ndarray, targets: np.ndarray, others: np.ndarray,
                       members: np.ndarray) -> np.ndarray:
    """(S,) rad: each car's place on the ring, as a bearing round the target.

    The robots a car sees working (``members`` (S, K) of ``others`` (S, K,
    n), and the car itself), in their cyclic order of bearing round the
    target, evenly spaced at 2 pi / N in that order, the spacing turned to
    be nearest their bearings (the circular mean of bearing_k - 2 pi k / N,
    rank k from the car's 0): the phase arrangement of the balanced
    circular formation (R. Sepulchre, D. A. Paley and N. E. Leonard,
    "Stabilization of planar collective motion: all-to-all communication",
    IEEE Trans. AC, 2007), the order kept as it is. Every car computes the
    same arrangement from the same positions, so the places are apart and
    their centroid is on the target. Planar: the x, y plane."""
    own = points[:, :2] - targets[:, :2]
    own_bearing = np.arctan2(own[:, 1], own[:, 0])
    away = others[..., :2] - targets[:, None, :2]
    bearings = np.arctan2(away[..., 1], away[..., 0])                       # (S, K)
    ahead = np.where(members, np.mod(bearings - own_bearing[:, None], 2 * np.pi), np.inf)
    count = 1 + members.sum(axis=1)
    rank = 1 + np.argsort(np.argsort(ahead, axis=1, kind='stable'), axis=1)   # members first, in order
    phase = np.where(members, bearings - 2 * np.pi * rank / count[:, None], 0.0)
    sine = np.sin(own_bearing) + np.where(members, np.sin(phase), 0.0).sum(axis=1)
    cosine = np.cos(own_bearing) + np.where(members, np.cos(phase), 0.0).sum(axis=1)
    return np.arctan2(sine, cosine)


def reference_points(given: TrackingInput, lookahead: float, moving: np.ndarray | bool = True) -> np.ndarray:
    """(S, n) where each car should be: its own point shifted by the centroid
    error, turned about the target by at most ``MAX_REFERENCE_TURN_RAD`` from
    the car's own bearing (towards its ``slot_bearings`` where it has one),
    and moved radially into the band around the standoff circle
    (``moving``, (S,) bool: the target moves) or onto it (the target
    stands: there the car parks)."""
    moving = np.broadcast_to(np.asarray(moving, dtype=bool), given.points.shape[:1])
    own = given.points - given.targets
    relative = own - given.centroid_errors
    distance = np.linalg.norm(relative, axis=1)
    rho = given.standoff_radius
    clipped = np.clip(distance, np.where(moving, 1 - BAND_INNER_RATIO, 1.0) * rho,
                      np.where(moving, 1 + BAND_OUTER_RATIO, 1.0) * rho)
    # The turn about the target, bounded: the straight way from a car outside
    # the ring to its reference then passes the target no closer than the
    # band's inner edge times cos(turn / 2) (0.61 rho, beyond the keep-out
    # rho / 2), never through it.
    own_bearing = np.arctan2(own[:, 1], own[:, 0])
    wanted = np.arctan2(relative[:, 1], relative[:, 0])
    if given.slot_bearings is not None:
        wanted = np.where(np.isfinite(given.slot_bearings), given.slot_bearings, wanted)
    turn = np.angle(np.exp(1j * (wanted - own_bearing)))
    bearing = own_bearing + np.clip(turn, -MAX_REFERENCE_TURN_RAD, MAX_REFERENCE_TURN_RAD)
    points = given.targets.copy()
    points[:, 0] += clipped * np.cos(bearing)
    points[:, 1] += clipped * np.sin(bearing)
    if points.shape[1] > 2:  # the planar law: out of the plane the reference keeps the car's height
        points[:, 2:] = given.points[:, 2:]
    if given.walls is not None:
        points = inside_walls(points, given.walls, robot_groups(given.groups, len(points)), lookahead)
    return points


def inside_walls(points: np.ndarray, walls: Walls, groups: np.ndarray, lookahead: float) -> np.ndarray:
    """points (S, n) moved (x, y) to at least the margin, the look-ahead
    (m) and ``WALL_ROOM_M`` inside every wall of their group (``groups``
    (S,)): the walls taken in turn, twice (exact for a rectangle)."""
    normals, offsets, margins = walls.by_slot(groups)
    inset = margins + lookahead + WALL_ROOM_M
    moved = points.copy()
    for _ in range(2):
        for slot in range(normals.shape[1]):
            normal = normals[:, slot]
            excess = np.einsum('si,si->s', moved[:, :2], normal) - (offsets[:, slot] - inset[:, slot])
            moved[:, :2] -= np.maximum(excess, 0.0)[:, None] * normal
    return moved


def tracking_reference(steering: Steering, given: TrackingInput, lookahead: float,
                       speed_limit: float, detours: np.ndarray | None = None) -> np.ndarray:
    """(S, n) the controlled-point velocity u_ref of the tracking law (module
    docstring), inside what each car can execute; sets ``directions``.
    ``detours`` (S, n) m/s: for a car going round something that stands in
    its way, the boundary following's velocity (.detour; NaN for the others):
    its reference heading and speed are that velocity's, with no position
    error (the way round, not the place, is what it follows there).
    Long because the law is one piece of arithmetic over every car: its
    errors, the way it drives, the turning floor, the feed-forward, the limits."""
    headings = steering.headings
    velocity = given.target_velocities[:, :2]
    speed = np.linalg.norm(velocity, axis=1)
    moving = speed > STANDSTILL_MPS
    # A standing target has no direction of travel: the car drives to the
    # circle, at its own bearing shifted by the centroid error (an all-car
    # fleet has no other robot to balance the hull), heading for it at a
    # speed that falls with the distance, and parks there. (While the
    # centroid error shrinks, the reference slides as the car turns; a fixed
    # point inside its turning circle it could only orbit.)
    error = (reference_points(given, lookahead, moving) - given.points)[:, :2]
    to_goal = np.linalg.norm(error, axis=1)
    has_goal = moving | (to_goal > 1e-9)
    reference_heading = np.where(moving, np.arctan2(velocity[:, 1], velocity[:, 0]),
                                 np.where(has_goal, np.arctan2(error[:, 1], error[:, 0]), headings))
    reference_speed = np.where(moving, speed, np.minimum(speed_limit, ALONG_GAIN_PER_S * to_goal))
    following = np.zeros(len(headings), dtype=bool)
    if detours is not None:
        following, (error, reference_heading, reference_speed) = _following(
            detours, speed_limit, error, reference_heading, reference_speed)
        moving, has_goal = moving | following, has_goal | following
    # Driving backwards is a car heading the other way: mirror, track, mirror back.
    mirrored = steering.directions < 0
    travel = headings + np.where(mirrored, np.pi, 0.0)
    behind = has_goal & (np.cos(reference_heading - travel) < REVERSE_COS) & steering.can_reverse
    mirrored = np.where(behind, ~mirrored, mirrored) & steering.can_reverse
    travel = headings + np.where(mirrored, np.pi, 0.0)
    forward, side = axes(travel)
    along = np.einsum('ij,ij->i', error, forward)
    across = np.einsum('ij,ij->i', error, side)
    heading_error = np.where(has_goal, reference_heading - travel, 0.0)
    radius = lookahead / steering.slope
    v = reference_speed * np.cos(heading_error) + ALONG_GAIN_PER_S * along
    # A car turns only while it moves: across the direction of travel, keep
    # at least the target's speed so that the heading error can close (at
    # a standing target, no more than the speed towards the band).
    floor = np.where(moving, np.maximum(speed, TURN_SPEED_RATIO * speed_limit),
                     np.minimum(TURN_SPEED_RATIO * speed_limit, reference_speed))
    turning = floor * np.abs(np.sin(heading_error))
    v = np.where(v < 0, np.minimum(v, -turning), np.maximum(v, turning))
    # Kanayama's omega_r: the reference turns with the target, so a car on a
    # turning target holds its place without a standing heading error.
    feed_forward = 0.0 if steering.turn_rates is None else np.where(moving & ~following, steering.turn_rates, 0.0)
    omega = feed_forward + reference_speed * (ACROSS_GAIN_TIMES_RMIN_SQ * across / radius ** 2
                                              + HEADING_GAIN_TIMES_RMIN * np.sin(heading_error) / radius)
    v = np.clip(v, np.where(steering.can_reverse, -speed_limit, 0.0), speed_limit)
    omega = np.clip(omega, -np.abs(v) / radius, np.abs(v) / radius)
    direction = np.where(mirrored, -1.0, 1.0)
    # The base's own (v, omega): a mirrored car drives at -v with the same yaw rate.
    base_speed = direction * v
    steering.directions[:] = np.where(np.abs(base_speed) > 1e-9, np.sign(base_speed), direction)
    body_forward, body_side = axes(headings)
    reference = np.zeros_like(given.points)
    reference[:, :2] = base_speed[:, None] * body_forward + (lookahead * omega)[:, None] * body_side
    return reference


def _following(detours: np.ndarray, speed_limit: float, error: np.ndarray, heading: np.ndarray,
               speed: np.ndarray) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(S,) bool: the cars following a detour's velocity (``detours`` (S, n),
    NaN rows for the others), and the law's position error (S, 2), reference
    heading and speed (S,) with theirs in place: no position error, the
    velocity's heading, its speed (at most ``speed_limit``)."""
    way = np.nan_to_num(detours[:, :2])
    way_speed = np.linalg.norm(way, axis=1)
    following = np.isfinite(detours[:, 0]) & (way_speed > STANDSTILL_MPS)
    return following, (np.where(following[:, None], 0.0, error),
                       np.where(following, np.arctan2(way[:, 1], way[:, 0]), heading),
                       np.where(following, np.minimum(way_speed, speed_limit), speed))


def steering_rows(heading: float, slope: float, direction: float, dimension: int) -> np.ndarray:
    """(2, dimension + 1) rows G z <= 0 of one robot's nappe, z = [u, delta]."""
    forward, side = axes(np.array([heading]))
    rows = np.zeros((2, dimension + 1))
    rows[0, :2] = side[0] - slope * direction * forward[0]
    rows[1, :2] = -side[0] - slope * direction * forward[0]
    return rows


def car_like_pair_kinds(kinds: np.ndarray, observer_car: np.ndarray | bool, observed_car: np.ndarray) -> np.ndarray:
    """``kinds`` (..., K) with the pairs that involve a car-like robot marked
    STEERED (standoff formulation): a car cannot always take its share of a
    pair, so each robot of such a pair keeps it in full, against the other's
    measured velocity: the pair holds whichever of the two cannot do its
    part (docs/formulation.md, car-like robots, has what the shares gave).
    ``observer_car`` (...,) or (..., 1), ``observed_car`` (..., K) bool."""
    moving = kinds == KIND_MOVING
    observer = np.asarray(observer_car, dtype=bool)
    if observer.ndim and observer.shape[-1] != 1:
        observer = observer[..., None]
    observed = np.asarray(observed_car, dtype=bool)
    return np.where(moving & (observer | observed), KIND_STEERED, kinds).astype(np.int8)
