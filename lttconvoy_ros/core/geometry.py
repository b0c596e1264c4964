"""Small geometric helpers shared by the controller and the metrics, and obstacles."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import ConvoyInputError, ScenarioError

# Below this distance (metres) a direction between two points is undefined.
COINCIDENT_M = 1e-9
# Up to this many entries an array is cheaper to check in Python floats.
SMALL_ARRAY = 64
_FLOAT = np.dtype(np.float64)


def all_finite(values: np.ndarray) -> bool:
    """True if every entry of a float array is finite. A few numbers (a
    node's) are checked in Python: ``ndarray.all`` costs microseconds on
    them, and a sum or a dot product would warn on overflow."""
    if values.size <= SMALL_ARRAY:
        return all(map(math.isfinite, values.ravel().tolist()))
    return bool(np.isfinite(values).all())


def as_points(values: object, dimension: int, what: str) -> np.ndarray:
    """(K, dimension) float array copy of ``values``; raises ConvoyInputError if unusable."""
    if (isinstance(values, np.ndarray) and values.dtype == np.float64 and values.ndim == 2
            and values.shape[1] == dimension):
        # Fast path (the simulator's and node's own arrays): only the finiteness check.
        if not all_finite(values):
            raise ConvoyInputError(f'{what}: contains NaN or infinity: {values.tolist()}')
        return values.copy()
    try:
        array = np.array(values, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ConvoyInputError(f'{what}: not numeric ({exc})') from None
    if array.size == 0:
        return np.zeros((0, dimension))
    if array.ndim == 1:
        array = array.reshape(1, -1)
    if array.ndim != 2 or array.shape[1] != dimension:
        raise ConvoyInputError(
            f'{what}: expected shape (K, {dimension}) in metres, got {array.shape}')
    if not np.all(np.isfinite(array)):
        raise ConvoyInputError(f'{what}: contains NaN or infinity: {array.tolist()}')
    return array


def as_point(values: object, dimension: int, what: str) -> np.ndarray:
    """(dimension,) float array copy of ``values``; raises ConvoyInputError if unusable."""
    if isinstance(values, np.ndarray) and values.dtype == np.float64 and values.shape == (dimension,):
        if not all_finite(values):
            raise ConvoyInputError(f'{what}: contains NaN or infinity: {values.tolist()}')
        return values.copy()
    points = as_points(values, dimension, what)
    if points.shape[0] != 1:
        raise ConvoyInputError(f'{what}: expected one point of dimension {dimension}')
    return points[0]


def as_checked(dimension: int, named: dict[str, tuple[object, bool]]) -> list[np.ndarray]:
    """The arrays of ``named`` ({what: (values, one point?)}): (dimension,)
    for one point, (K, dimension) otherwise, float, all finite. Arrays that
    already have that form are taken as they are (not copied) and checked
    together; anything else goes through :func:`as_point` or
    :func:`as_points`. Raises ConvoyInputError naming what is wrong."""
    arrays, taken = [], []
    for what, (values, single) in named.items():
        if (type(values) is np.ndarray and values.dtype is _FLOAT
                and (values.shape == (dimension,) if single else values.ndim == 2 and values.shape[1] == dimension)):
            arrays.append(values)
            taken.append(values)
        else:
            arrays.append(as_point(values, dimension, what) if single else as_points(values, dimension, what))
    if sum(array.size for array in taken) <= SMALL_ARRAY:
        finite = all(map(math.isfinite, [c for array in taken for c in array.ravel().tolist()]))
    else:
        finite = all(all_finite(array) for array in taken)
    if not finite:
        for what, array in zip(named, arrays, strict=True):
            if not all_finite(array):
                raise ConvoyInputError(f'{what}: contains NaN or infinity: {array.tolist()}')
    return arrays


def yaw_of_quaternion(q: object) -> float:
    """Yaw (rad) of a quaternion with fields x, y, z, w (a ROS Quaternion)."""
    x, y, z, w = (float(getattr(q, name)) for name in 'xyzw')
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def rotated_by_quaternion(q: object, vector: tuple[float, float, float]) -> tuple[float, float, float]:
    """``vector`` rotated by the orientation ``q`` (fields x, y, z, w; taken
    as a unit quaternion): from the frame ``q`` orients into its parent's."""
    x, y, z, w = (float(getattr(q, name)) for name in 'xyzw')
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    vx, vy, vz = vector
    # v' = v + 2 w (q x v) + 2 q x (q x v), q the vector part.
    cx, cy, cz = y * vz - z * vy, z * vx - x * vz, x * vy - y * vx
    return (vx + 2.0 * (w * cx + y * cz - z * cy), vy + 2.0 * (w * cy + z * cx - x * cz),
            vz + 2.0 * (w * cz + x * cy - y * cx))


# A pose's orientation further than this from a unit quaternion is refused:
# rounding leaves 1e-6, a zero or garbage quaternion does not.
QUATERNION_NORM_TOLERANCE = 0.05


def quaternion_problem(q: object) -> str | None:
    """Why a quaternion (fields x, y, z, w) is not an orientation, or None."""
    values = [float(getattr(q, name)) for name in 'xyzw']
    if not all(math.isfinite(v) for v in values):
        return f'orientation {values} is not finite'
    norm = math.sqrt(sum(v * v for v in values))
    if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
        return f'orientation {values} is not a unit quaternion (norm {norm:.3g})'
    return None


def unit_vectors(vectors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Norms (...,) and unit vectors (..., n) along the last axis; a zero
    vector gets the first axis.

    The first axis is an arbitrary but deterministic choice for an undefined
    direction (two robots at the same point, a robot exactly on the target).
    """
    norms = np.sqrt(np.einsum('...i,...i->...', vectors, vectors))
    units = vectors / np.where(norms > COINCIDENT_M, norms, 1.0)[..., None]
    degenerate = norms <= COINCIDENT_M
    if degenerate.any():
        units[degenerate] = 0.0
        units[degenerate, 0] = 1.0
    return norms, units


@dataclass(frozen=True)
class Obstacle:
    """A static spherical (3D) or circular (2D) obstacle: centre (m) and radius (m)."""

    center: tuple[float, ...]
    radius: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.radius) and self.radius > 0):
            raise ConvoyInputError(f'obstacle radius must be a positive number of metres, '
                                   f'got {self.radius!r}')
        if not all(math.isfinite(c) for c in self.center):
            raise ConvoyInputError(f'obstacle centre must be finite, got {self.center!r}')


def obstacles_from_flat(flat: object, dimension: int) -> tuple[Obstacle, ...]:
    """Obstacles from a flat list [x, y, (z,) radius, ...] (a ROS parameter);
    [] or [0.0] means none."""
    values = [float(x) for x in flat]  # type: ignore[attr-defined]
    if values in ([], [0.0]):
        return ()
    width = dimension + 1
    if len(values) % width:
        raise ConvoyInputError(f'obstacles must be a flat list of {width}-tuples '
                               f'[centre ({dimension} values), radius], got {len(values)} numbers')
    return tuple(Obstacle(tuple(values[k:k + dimension]), values[k + dimension])
                 for k in range(0, len(values), width))


@dataclass(frozen=True)
class Arena:
    """A convex polygon on the floor (x, y; metres) that every robot's body
    reference point (base_link) keeps at least ``margin`` metres inside: the
    walls of a lab or a warehouse bay. In 3D it bounds x and y only.

    ``vertices`` may go round either way; they are stored counter-clockwise.
    """

    vertices: tuple[tuple[float, float], ...]
    margin: float = 0.0

    def __post_init__(self) -> None:
        points = [tuple(float(c) for c in vertex) for vertex in self.vertices]
        problems = []
        if len(points) < 3 or any(len(p) != 2 for p in points):
            problems.append(f'an arena needs at least 3 vertices of 2 coordinates (x, y in metres), got {points!r}')
        elif not all(math.isfinite(c) for p in points for c in p):
            problems.append(f'arena vertices must be finite, got {points!r}')
        if not (math.isfinite(self.margin) and self.margin >= 0):
            problems.append(f'arena margin must be a finite number >= 0 m, got {self.margin!r}')
        if problems:
            raise ConvoyInputError('; '.join(problems))
        array = np.array(points)
        area = 0.5 * float(np.sum(array[:, 0] * np.roll(array[:, 1], -1) - np.roll(array[:, 0], -1) * array[:, 1]))
        if area < 0:
            array = array[::-1]
        edges = np.roll(array, -1, axis=0) - array
        turns = edges[:, 0] * np.roll(edges[:, 1], -1) - edges[:, 1] * np.roll(edges[:, 0], -1)
        if abs(area) < 1e-6 or np.any(turns < -1e-9) or np.any(np.hypot(edges[:, 0], edges[:, 1]) < 1e-6):
            raise ConvoyInputError(f'the arena must be a convex polygon with distinct vertices and an area, '
                                   f'got {points!r}')
        object.__setattr__(self, 'vertices', tuple((float(x), float(y)) for x, y in array))
        lengths = np.hypot(edges[:, 0], edges[:, 1])
        # Outward normals of a counter-clockwise polygon, and n . x <= offset inside.
        normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1) / lengths[:, None]
        object.__setattr__(self, '_normals', normals)
        object.__setattr__(self, '_offsets', np.einsum('ij,ij->i', normals, array))

    @property
    def normals(self) -> np.ndarray:
        """(E, 2) outward unit normals of the walls."""
        return self._normals  # type: ignore[attr-defined]

    @property
    def offsets(self) -> np.ndarray:
        """(E,) n_e . x = offset_e on wall e (metres)."""
        return self._offsets  # type: ignore[attr-defined]

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """(...,) signed distance (m) of points (..., >= 2) from the nearest
        wall line, positive inside, minus the margin: >= 0 where a body may be."""
        xy = np.asarray(points, dtype=float)[..., :2]
        return np.min(self.offsets - xy @ self.normals.T, axis=-1) - self.margin

    def largest_clearance(self) -> float:
        """The most :meth:`clearance` any point has (m): the radius of the
        largest circle inside the walls, less the margin. Its centre is as far
        from three walls (two, parallel, and a third for a strip), so every
        triple of walls is solved for the point equally far from them, and the
        best one inside taken (a linear programme, exact, without a solver)."""
        normals, offsets = self.normals, self.offsets
        best = -math.inf
        count = len(offsets)
        for a in range(count):
            for b in range(a + 1, count):
                for c in range(b + 1, count):
                    walls = [a, b, c]
                    system = np.hstack([normals[walls], np.ones((3, 1))])
                    if abs(np.linalg.det(system)) < 1e-12:
                        continue
                    x, y, radius = np.linalg.solve(system, offsets[walls])
                    if np.all(offsets - normals @ np.array([x, y]) >= radius - 1e-9):
                        best = max(best, float(radius))
        return best - self.margin

    def to_flat(self) -> list[float]:
        return [c for vertex in self.vertices for c in vertex]


def arena_from_flat(flat: object, margin: float) -> Arena | None:
    """An arena from a flat list [x1, y1, x2, y2, ...] (a ROS parameter);
    [] or [0.0] means none."""
    values = [float(x) for x in flat]  # type: ignore[attr-defined]
    if values in ([], [0.0]):
        return None
    if len(values) % 2:
        raise ConvoyInputError(f'arena must be a flat list of vertices [x1, y1, x2, y2, ...] in metres, '
                               f'got {len(values)} numbers')
    return Arena(tuple((values[k], values[k + 1]) for k in range(0, len(values), 2)), float(margin))


def random_positions(count: int, center: np.ndarray, half_width: float, min_separation: float,
                     seed: int, keepout: float = 0.0, max_tries: int = 100000,
                     arena: Arena | None = None) -> np.ndarray:
    """``count`` points uniform in center +- half_width (m), pairwise > min_separation,
    farther than ``keepout`` from the center and inside ``arena``; reproducible from ``seed``."""
    rng = np.random.default_rng(seed)
    points: list[np.ndarray] = []
    for _ in range(max_tries):
        candidate = center + rng.uniform(-half_width, half_width, size=len(center))
        if np.linalg.norm(candidate - center) <= keepout:
            continue
        if arena is not None and arena.clearance(candidate) < 0:
            continue
        if all(np.linalg.norm(candidate - p) > min_separation for p in points):
            points.append(candidate)
            if len(points) == count:
                return np.array(points)
    raise ScenarioError(f'could not place {count} robots {min_separation} m apart in a box of '
                        f'half-width {half_width} m: enlarge half_width or lower min_separation')


def spaced_points(rng: np.random.Generator, count: int, centre: np.ndarray, half_width: float, spacing: float,
                  away_from: np.ndarray, clear_m: float) -> np.ndarray:
    """(count, n) points uniform in ``centre`` +- ``half_width`` (m),
    pairwise at least ``spacing`` apart and farther than ``clear_m`` from
    ``away_from``, drawn from ``rng``; a box that jams (2000 draws without
    placing them all) is drawn again 10 % wider."""
    n = len(centre)
    points: list[np.ndarray] = []
    while len(points) < count:
        points = []
        for _ in range(2000):
            candidate = centre + rng.uniform(-half_width, half_width, n)
            if np.linalg.norm(candidate - away_from) > clear_m and \
                    all(np.linalg.norm(candidate - p) >= spacing for p in points):
                points.append(candidate)
                if len(points) == count:
                    break
        half_width *= 1.1
    return np.array(points)
