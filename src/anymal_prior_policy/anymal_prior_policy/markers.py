"""visualization_msgs Markers of what the policy sees and does, for RViz and Foxglove.

Conversions only (arrays in, messages out), like ``anymal_prior_sim.ros_msgs``: the perception node
draws the foot scan samples and the sparse cone's rays (/perception/markers), the policy node the
goal and the path walked (/policy/markers). Namespaces and ids are fixed, so each publication
replaces the last; a marker with nothing to show is deleted. The elevation map the foot scans read
goes out as a point cloud of its known cells (``map_cells``; /perception/map_points), which every
viewer draws, unlike the map's own message type.
"""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker

VALID = ColorRGBA(r=0.1, g=0.8, b=0.3, a=1.0)
INVALID = ColorRGBA(r=0.9, g=0.2, b=0.1, a=1.0)
RAY_HIT = ColorRGBA(r=1.0, g=0.55, b=0.0, a=0.9)
RAY_EMPTY = ColorRGBA(r=0.6, g=0.6, b=0.6, a=0.12)
GOAL = ColorRGBA(r=0.15, g=0.4, b=1.0, a=0.9)
REACH = ColorRGBA(r=0.15, g=0.4, b=1.0, a=0.25)
PATH = ColorRGBA(r=1.0, g=0.85, b=0.1, a=1.0)


def map_cells(heights: np.ndarray, centre: np.ndarray, resolution: float) -> np.ndarray:
    """Centres of the known cells of a grid laid out as ElevationMap / sensors.GridMap ([nx, ny],
    NaN unknown) at their heights: [K, 3] float32."""
    nx, ny = heights.shape
    x = centre[0] + (np.arange(nx) - nx / 2 + 0.5) * resolution
    y = centre[1] + (np.arange(ny) - ny / 2 + 0.5) * resolution
    X, Y = np.meshgrid(x, y, indexing="ij")
    known = np.isfinite(heights)
    return np.stack([X[known], Y[known], heights[known]], -1).astype(np.float32)


def points(xyz: np.ndarray) -> list[Point]:
    return [Point(x=x, y=y, z=z) for x, y, z in np.asarray(xyz, dtype=np.float64).reshape(-1, 3).tolist()]


def _marker(ns: str, mid: int, kind: int, frame: str, stamp: Time) -> Marker:
    m = Marker(ns=ns, id=mid, type=kind, action=Marker.ADD, lifetime=Duration(sec=0), frame_locked=False)
    m.header.frame_id, m.header.stamp = frame, stamp
    m.pose.orientation.w = 1.0
    return m


def delete(ns: str, mid: int, frame: str, stamp: Time) -> Marker:
    m = _marker(ns, mid, Marker.SPHERE, frame, stamp)
    m.action = Marker.DELETE
    return m


def foot_scan_samples(xyz: np.ndarray, valid: bool, frame: str, stamp: Time) -> Marker:
    """The foot scan's sample points [..., 3] (terrain height at each), green valid, red not."""
    m = _marker("foot_scan", 0, Marker.SPHERE_LIST, frame, stamp)
    m.scale.x = m.scale.y = m.scale.z = 0.025
    m.color = VALID if valid else INVALID
    m.points = points(xyz)
    return m


def cone_rays(origin: np.ndarray, directions: np.ndarray, ranges: np.ndarray, max_range: float, frame: str,
              stamp: Time) -> list[Marker]:
    """The sparse cone's bins as rays from the LiDAR origin: to the nearest return (``ranges`` <
    ``max_range``), and faint full-length rays for the empty bins."""
    ranges = np.asarray(ranges, dtype=np.float64)
    ends = np.asarray(origin)[None] + directions * ranges[:, None]
    out = []
    for mid, (ns, sel, color) in enumerate((("sparse_cone", ranges < max_range, RAY_HIT),
                                            ("sparse_cone_empty", ranges >= max_range, RAY_EMPTY))):
        if not sel.any():
            out.append(delete(ns, mid, frame, stamp))
            continue
        m = _marker(ns, mid, Marker.LINE_LIST, frame, stamp)
        m.scale.x = 0.01
        m.color = color
        seg = np.empty((int(sel.sum()), 2, 3))
        seg[:, 0], seg[:, 1] = origin, ends[sel]
        m.points = points(seg)
        out.append(m)
    return out


def goal(goal_xy: np.ndarray | None, z: float, reach_distance: float, frame: str, stamp: Time) -> list[Marker]:
    """The goal (a sphere) and the disc within which it counts as reached; deleted without a goal."""
    if goal_xy is None:
        return [delete("goal", 0, frame, stamp), delete("goal", 1, frame, stamp)]
    s = _marker("goal", 0, Marker.SPHERE, frame, stamp)
    s.pose.position.x, s.pose.position.y, s.pose.position.z = float(goal_xy[0]), float(goal_xy[1]), z + 0.15
    s.scale.x = s.scale.y = s.scale.z = 0.15
    s.color = GOAL
    d = _marker("goal", 1, Marker.CYLINDER, frame, stamp)
    d.pose.position.x, d.pose.position.y, d.pose.position.z = float(goal_xy[0]), float(goal_xy[1]), z + 0.01
    d.scale.x = d.scale.y = 2 * reach_distance
    d.scale.z = 0.02
    d.color = REACH
    return [s, d]


def path(xyz: np.ndarray, frame: str, stamp: Time) -> Marker:
    """The base's path walked [K, 3] as a line; deleted while it has fewer than two points."""
    if len(xyz) < 2:
        return delete("path", 0, frame, stamp)
    m = _marker("path", 0, Marker.LINE_STRIP, frame, stamp)
    m.scale.x = 0.03
    m.color = PATH
    m.points = points(xyz)
    return m
