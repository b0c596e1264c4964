"""RViz markers of one convoy node (visualization_msgs/MarkerArray).

Per robot, in the world frame and under the marker namespace
``lttconvoy/<robot>``: its body and collision circle r (between base_link
points), its sensing circle R, its u* arrow; and, as this robot sees them,
the target, the standoff ring and keep-out (standoff formulation) and the
fleet's convex hull. Every robot draws its own view, so two views that
disagree show as two hulls.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

CIRCLE_SEGMENTS = 48
# Markers vanish if the node stops publishing them (s).
LIFETIME_S = 2.0


def _color(r: float, g: float, b: float, a: float = 1.0) -> ColorRGBA:
    return ColorRGBA(r=r, g=g, b=b, a=a)


def _point(xyz: Sequence[float]) -> Point:
    padded = [float(x) for x in xyz] + [0.0] * (3 - len(xyz))
    return Point(x=padded[0], y=padded[1], z=padded[2])


def _circle(center: Sequence[float], radius: float) -> list[Point]:
    angles = np.linspace(0.0, 2 * math.pi, CIRCLE_SEGMENTS + 1)
    z = float(center[2]) if len(center) > 2 else 0.0
    return [Point(x=float(center[0] + radius * math.cos(a)), y=float(center[1] + radius * math.sin(a)), z=z)
            for a in angles]


def view_markers(stamp: object, frame: str, robot: str, tracks: dict[str, Any], fleet: Sequence[str],
                 target_track: str, point: np.ndarray, u: np.ndarray | None, params: Any,
                 standoff: tuple[float, float] | None) -> MarkerArray:
    """The markers of a convoy node's view: its ``tracks`` (name: Track), its
    controlled ``point`` and last u* (m/s, or None), its parameters and, for
    the standoff formulation, (rho, rho_min) m."""
    n = params.dimension
    target = tracks[target_track].position[:n] if target_track in tracks else None
    bodies = np.array([tracks[name].position[:n] for name in fleet if name in tracks])
    return convoy_markers(stamp, frame, robot, tracks[robot].position[:n], point, u, target, bodies,
                          params.collision_radius, params.sensing_radius, standoff)


def convoy_markers(stamp: object, frame: str, robot: str, body: np.ndarray, point: np.ndarray,
                   u: np.ndarray | None, target: np.ndarray | None, fleet_points: np.ndarray,
                   collision_radius: float, sensing_radius: float,
                   standoff: tuple[float, float] | None) -> MarkerArray:
    """The markers of one view. body: base_link position (m); point: the
    controlled point (m); u: u* (m/s) or None; target: the target position
    or None; fleet_points: (N, n) every known robot's base_link, this one
    included; standoff: (rho, keep-out) around the target, or None."""
    namespace = f'lttconvoy/{robot}'
    markers: list[Marker] = []

    def add(kind: int, color: ColorRGBA, width: float, points: list[Point] | None = None,
            pose_at: Sequence[float] | None = None, scale: tuple[float, float, float] | None = None) -> None:
        marker = Marker(type=kind, action=Marker.ADD, ns=namespace, id=len(markers), color=color)
        marker.header.stamp = stamp
        marker.header.frame_id = frame
        marker.lifetime = Duration(sec=int(LIFETIME_S))
        marker.pose.orientation.w = 1.0
        marker.scale.x = width
        if scale is not None:
            marker.scale.x, marker.scale.y, marker.scale.z = scale
        if pose_at is not None:
            marker.pose.position = _point(pose_at)
        marker.points = points or []
        markers.append(marker)

    add(Marker.LINE_STRIP, _color(0.9, 0.2, 0.2), 0.02, _circle(body, collision_radius / 2))
    add(Marker.LINE_STRIP, _color(0.2, 0.4, 0.9, 0.5), 0.01, _circle(body, sensing_radius))
    if u is not None and np.all(np.isfinite(u)):
        # Arrow from the controlled point, 5 s of motion long.
        add(Marker.ARROW, _color(0.1, 0.7, 0.1), 0.03, [_point(point), _point(point + 5.0 * u)],
            scale=(0.03, 0.08, 0.1))
    if target is not None:
        add(Marker.SPHERE, _color(1.0, 0.6, 0.0), 0.2, pose_at=target, scale=(0.2, 0.2, 0.2))
        if standoff is not None:
            add(Marker.LINE_STRIP, _color(1.0, 0.6, 0.0, 0.6), 0.015, _circle(target, standoff[0]))
            add(Marker.LINE_STRIP, _color(0.8, 0.0, 0.0, 0.6), 0.015, _circle(target, standoff[1]))
    hull = _hull_xy(np.asarray(fleet_points, dtype=float))
    if hull is not None:
        z = float(body[2]) if len(body) > 2 else 0.0
        add(Marker.LINE_STRIP, _color(0.5, 0.5, 0.5), 0.02,
            [Point(x=float(x), y=float(y), z=z) for x, y in [*hull, hull[0]]])
    return MarkerArray(markers=markers)


def _hull_xy(points: np.ndarray) -> np.ndarray | None:
    """The (x, y) convex hull's corners in order, or None (fewer than 3 robots, collinear)."""
    if len(points) < 3:
        return None
    # Imported when RViz first subscribes, not at start-up (0.16 s).
    from scipy.spatial import ConvexHull, QhullError
    try:
        hull = ConvexHull(points[:, :2])
    except QhullError:
        return None
    return points[hull.vertices, :2]
