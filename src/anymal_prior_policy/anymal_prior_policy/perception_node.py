"""Perception node: foot height scans and the sparse LiDAR pattern, at the policy rate.

Event-driven on /joint_states (so a lock-step simulation stays deterministic): each state gives
one /perception/foot_scan, stamped with that state's time, and one /perception/sparse_lidar,
stamped with the cloud's time. Joint states wait, in order, for odometry of their own time or
later (topics may arrive in either order, and a busy executor may take several joint states
before the odometry between them) and go with the odometry nearest to them; with
``terrain_source: lidar`` clouds likewise wait for their odometry before they are mapped. An input
whose odometry has not come once a newer joint state is more than ``max_age_s`` ahead (or 20 are
waiting) goes with the nearest there is, and only an odometry within ``pair_tolerance_s`` of its
stamp makes a valid output: a foot scan from the pose of another time would put the feet where they
were not (1.2 cm a period at 0.6 m/s), and nothing downstream could tell. Faulty inputs give a
throttled warning and an output with ``valid: false`` and the reason in ``status``; never a
crash, never a NaN.

  sub /joint_states (sensor_msgs/JointState), /odom (nav_msgs/Odometry),
      /elevation_map (anymal_prior_msgs/ElevationMap), /lidar/points (sensor_msgs/PointCloud2)
  pub /perception/foot_scan (anymal_prior_msgs/FootHeightScan),
      /perception/sparse_lidar (anymal_prior_msgs/SparseLidarScan),
      /perception/elevation_map (anymal_prior_msgs/ElevationMap; only with terrain_source: lidar),
      /perception/markers (visualization_msgs/MarkerArray: the foot scan samples and the sparse cone's
      rays, every ``marker_every``-th output), /perception/map_points (sensor_msgs/PointCloud2: the
      known cells of each new map used, with the markers); ``publish_markers: false`` turns both off
"""

from __future__ import annotations

import sys

import numpy as np
from anymal_prior_msgs.msg import ElevationMap, FootHeightScan, SparseLidarScan
from geometry_msgs.msg import Point
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import JointState, PointCloud2
from visualization_msgs.msg import MarkerArray

from anymal_prior_sim import robot as R
from anymal_prior_sim.node_utils import ConfigError, ThrottledLog, WatchedInputs, declare_validated, spin_node
from anymal_prior_sim.params import Spec
from anymal_prior_sim.ros_msgs import CloudSerializer, read_cloud_xyz, stamp, to_seconds
from anymal_prior_sim.sensors import GridMap

from . import markers
from .foot_scan import RingPattern, foot_scan, sample_points
from .map_builder import MapBuilder, MapBuilderConfig
from .sparse_lidar import SparseCone
from .stamp_sync import PairingQueue, References

NODE_NAME = "anymal_prior_perception"

SCHEMA: dict[str, Spec] = {
    "terrain_source": Spec(str, choices=("elevation_map", "lidar")),
    "publish_every": Spec(int, 1, 1000),
    "max_age_s": Spec(float, 0.0, 60.0),
    "pair_tolerance_s": Spec(float, 0.0, 1.0),
    "max_unknown_fraction": Spec(float, 0.0, 1.0),
    "ring_radii": Spec(list, 0.01, 2.0, item=float, min_len=1),
    "ring_counts": Spec(list, 1, 256, item=int, min_len=1),
    "sparse_num_azimuth": Spec(int, 1, 3600),
    "sparse_num_elevation": Spec(int, 1, 180),
    "sparse_elevation_min_deg": Spec(float, -90.0, 90.0),
    "sparse_elevation_max_deg": Spec(float, -90.0, 90.0),
    "sparse_max_range": Spec(float, 0.5, 200.0),
    "map_size_m": Spec(float, 0.4, 40.0),
    "map_resolution_m": Spec(float, 0.01, 1.0),
    "map_reduce": Spec(str, choices=("max", "mean")),
    "map_decay_s": Spec(float, 0.0, 3600.0),
    "odom_frame": Spec(str),
    "base_frame": Spec(str),
    "lidar_frame": Spec(str),
    "publish_markers": Spec(bool),
    "marker_every": Spec(int, 1, 1000),
    "input_silence_s": Spec(float, 0.0, 600.0),
}
MAX_PENDING = 20  # joint states, or clouds, waiting for their odometry
RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


def pose_of(od: Odometry) -> tuple[np.ndarray, np.ndarray]:
    p, q = od.pose.pose.position, od.pose.pose.orientation
    return np.array([p.x, p.y, p.z]), np.array([q.w, q.x, q.y, q.z])


class Perception(Node):
    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.p = p = declare_validated(self, "anymal_prior_policy", "perception.yaml", SCHEMA)
        try:
            self.pattern = RingPattern(tuple(p["ring_radii"]), tuple(p["ring_counts"]))
            self.cone = SparseCone(p["sparse_num_azimuth"], p["sparse_elevation_min_deg"], p["sparse_elevation_max_deg"],
                                   p["sparse_num_elevation"], p["sparse_max_range"])
            self.builder = MapBuilder(MapBuilderConfig(p["map_size_m"], p["map_resolution_m"], p["map_reduce"],
                                                       p["map_decay_s"])) if p["terrain_source"] == "lidar" else None
        except ValueError as e:
            raise ConfigError(str(e)) from None
        self.warn = ThrottledLog(self)
        self.odoms: References[Odometry] = References(20)
        self.pending: PairingQueue[JointState] = PairingQueue(self.odoms, MAX_PENDING)  # joint states waiting for their odometry
        self.clouds: PairingQueue[tuple] = PairingQueue(self.odoms, MAX_PENDING)  # clouds waiting to be mapped (lidar source)
        self.map: tuple[float, GridMap, object] | None = None  # (stamp [s], grid, stamp message)
        self.sparse: tuple[float, np.ndarray, str] | None = None  # (cloud stamp, ranges, problem or "")
        self.count = 0
        self.inputs = WatchedInputs(self, p["input_silence_s"], self.warn)
        self.inputs.create(JointState, "/joint_states", self._on_joints, RELIABLE)
        self.inputs.create(Odometry, "/odom", self._on_odom, RELIABLE)
        # the map is an input only where perception does not build its own from the cloud
        self.inputs.create(ElevationMap, "/elevation_map", self._on_map, QoSProfile(depth=1), watched=self.builder is None)
        self.inputs.create(PointCloud2, "/lidar/points", self._on_cloud, qos_profile_sensor_data)
        self.pub_scan = self.create_publisher(FootHeightScan, "/perception/foot_scan", RELIABLE)
        self.pub_sparse = self.create_publisher(SparseLidarScan, "/perception/sparse_lidar", RELIABLE)
        self.pub_map = self.create_publisher(ElevationMap, "/perception/elevation_map", QoSProfile(depth=1)) \
            if self.builder else None
        self.pub_markers = self.create_publisher(MarkerArray, "/perception/markers", QoSProfile(depth=1)) \
            if p["publish_markers"] else None
        self._scan_samples: tuple[np.ndarray, bool] | None = None  # (sample points [4, P, 3] in odom, valid)
        if p["publish_markers"]:
            self.pub_map_points = self.create_publisher(PointCloud2, "/perception/map_points", QoSProfile(depth=1))
            self._map_points, self._map_drawn = CloudSerializer(p["odom_frame"]), None
        self._outputs = 0
        self.get_logger().info(f"foot scans of {self.pattern.points_per_foot} samples/foot from "
                               f"{p['terrain_source']}; sparse LiDAR {self.cone.num_azimuth}x{self.cone.num_elevation}")

    # --- inputs -----------------------------------------------------------------------------
    def _on_odom(self, msg: Odometry) -> None:
        if msg.header.frame_id != self.p["odom_frame"] or msg.child_frame_id != self.p["base_frame"]:
            self.warn("warning", f"ignoring /odom in frame '{msg.header.frame_id}' -> '{msg.child_frame_id}', "
                                 f"expected '{self.p['odom_frame']}' -> '{self.p['base_frame']}'")
            return
        pos, quat = pose_of(msg)
        if not (np.isfinite(pos).all() and np.isfinite(quat).all()) or np.linalg.norm(quat) < 1e-6:
            self.warn("warning", f"ignoring /odom with a non-finite or zero pose ({pos}, {quat})")
            return
        self.odoms.add(to_seconds(msg.header.stamp), msg)
        self._flush()

    def _odom_of(self, t: float, what: str) -> tuple[Odometry | None, str]:
        """The odometry of time ``t`` (the nearest, within ``pair_tolerance_s``), or (None, problem)."""
        near = self.odoms.nearest(t)
        if near is None or abs(t - near[0]) > self.p["max_age_s"]:
            return None, f"no odometry within max_age_s of {what}"
        if abs(t - near[0]) > self.p["pair_tolerance_s"]:
            return None, (f"no odometry of {what}'s time: the nearest is {abs(t - near[0]) * 1e3:.0f} ms away "
                          f"(pair_tolerance_s {self.p['pair_tolerance_s']:g})")
        return near[1], ""

    def _flush(self, release_before: float = -np.inf) -> None:
        """Map the clouds, then process the joint states, that the newest odometry has caught up with;
        those older than ``release_before`` (or beyond MAX_PENDING) go with the nearest there is
        (``stamp_sync.PairingQueue``)."""
        self.clouds.drain(lambda t, item, _: self._map_cloud(t, *item), release_before)
        self.pending.drain(lambda t, js, _: self._process(t, js), release_before)

    def _on_map(self, msg: ElevationMap) -> None:
        if self.builder is not None:
            return
        if msg.header.frame_id != self.p["odom_frame"]:
            self.warn("warning", f"ignoring /elevation_map in frame '{msg.header.frame_id}', expected '{self.p['odom_frame']}'")
            return
        h = np.asarray(msg.heights, dtype=np.float32)
        if h.size != msg.size_x * msg.size_y or msg.resolution <= 0:
            self.warn("warning", f"ignoring /elevation_map: {h.size} heights for {msg.size_x} x {msg.size_y} cells, "
                                 f"resolution {msg.resolution}")
            return
        h = np.where(np.isfinite(h), h, np.nan).reshape(msg.size_x, msg.size_y)  # inf is as unknown as NaN
        self.map = (to_seconds(msg.header.stamp), GridMap(h, np.array([msg.center.x, msg.center.y]), msg.resolution),
                    msg.header.stamp)

    def _cloud_points(self, msg: PointCloud2) -> tuple[np.ndarray | None, str]:
        """Points relative to the LiDAR origin in base axes, or (None, problem)."""
        if msg.header.frame_id not in (self.p["lidar_frame"], self.p["base_frame"]):
            return None, f"cloud in frame '{msg.header.frame_id}', expected '{self.p['lidar_frame']}' or '{self.p['base_frame']}'"
        try:
            pts = read_cloud_xyz(msg).astype(np.float64)
        except ValueError as e:
            return None, f"unreadable cloud: {e}"
        finite = np.isfinite(pts).all(axis=1)
        if not finite.all():
            self.warn("warning", f"dropping {int((~finite).sum())} NaN/inf points of {len(pts)} in /lidar/points")
            pts = pts[finite]
        if not len(pts):
            return None, "empty cloud"
        if msg.header.frame_id == self.p["base_frame"]:
            pts = pts - R.LIDAR_IN_BASE
        return pts, ""

    def _on_cloud(self, msg: PointCloud2) -> None:
        t = to_seconds(msg.header.stamp)
        pts, problem = self._cloud_points(msg)
        if pts is None:
            self.warn("warning", f"/lidar/points: {problem}")
            self.sparse = (t, np.full(self.cone.size, self.cone.max_range, np.float32), problem)
            return
        self.sparse = (t, self.cone.reduce(pts), "")
        if self.builder is not None:  # registered with the odometry of its own time: wait for it
            self.clouds.push(t, (pts, msg.header.stamp))
            self._flush(release_before=t - self.p["max_age_s"])

    def _map_cloud(self, t: float, pts: np.ndarray, cloud_stamp) -> None:
        od, problem = self._odom_of(t, "the cloud")
        if od is None:
            self.warn("warning", f"not mapping a cloud: {problem}")
            return
        pos, quat = pose_of(od)
        rot = R.quat_wxyz_to_matrix(quat)
        self.builder.update(pos + (pts + R.LIDAR_IN_BASE) @ rot.T, pos, t)
        self.map = (t, self.builder.grid(), cloud_stamp)
        self._publish_own_map(cloud_stamp)

    def _on_joints(self, msg: JointState) -> None:
        self.count += 1
        if (self.count - 1) % self.p["publish_every"]:
            return
        t = to_seconds(msg.header.stamp)
        self.pending.push(t, msg)
        self._flush(release_before=t - self.p["max_age_s"])

    def _process(self, t: float, js: JointState) -> None:
        self.pub_scan.publish(self._foot_scan(js, t))
        sparse = self._sparse_msg(t)
        self.pub_sparse.publish(sparse)
        if self.pub_markers is not None and self._outputs % self.p["marker_every"] == 0:
            self._publish_markers(js.header.stamp, sparse)
        self._outputs += 1

    def _publish_markers(self, js_stamp, sparse: SparseLidarScan) -> None:
        out = MarkerArray()
        if self._scan_samples is not None:
            xyz, valid = self._scan_samples
            out.markers.append(markers.foot_scan_samples(xyz, valid, self.p["odom_frame"], js_stamp))
        else:
            out.markers.append(markers.delete("foot_scan", 0, self.p["odom_frame"], js_stamp))
        if self.sparse is not None:
            out.markers += markers.cone_rays(R.LIDAR_IN_BASE, self.cone.directions, self.sparse[1], self.cone.max_range,
                                             self.p["base_frame"], sparse.header.stamp)
        self.pub_markers.publish(out)
        if self.map is not None and self.map[0] != self._map_drawn:  # each map once
            t_map, grid, _ = self.map
            xyz = markers.map_cells(grid.heights, grid.centre, grid.resolution)
            self.pub_map_points.publish(self._map_points.serialize(xyz, np.zeros(len(xyz), np.uint16), t_map))
            self._map_drawn = t_map

    # --- outputs ----------------------------------------------------------------------------
    def _foot_scan(self, js: JointState, t: float) -> FootHeightScan:
        out = FootHeightScan(foot_names=list(R.FOOT_NAMES), points_per_foot=self.pattern.points_per_foot)
        out.header.stamp, out.header.frame_id = js.header.stamp, self.p["odom_frame"]
        problem = ""
        try:
            q = R.reorder(np.asarray(js.position, dtype=np.float64), js.name)
            if not np.isfinite(q).all():
                raise ValueError("non-finite joint positions")
        except ValueError as e:
            problem = f"joint states unusable: {e}"
        od = None
        if not problem:
            od, problem = self._odom_of(t, "the joint state")
        if not problem and (self.map is None or abs(t - self.map[0]) > self.p["max_age_s"]):
            problem = "no elevation map within max_age_s of the joint state"
        if problem:
            self._scan_samples = None
            self.warn("warning", f"foot scan invalid: {problem}")
            out.heights = [0.0] * (4 * self.pattern.points_per_foot)
            out.foot_positions = [Point() for _ in R.FOOT_NAMES]
            out.valid, out.status = False, problem
            return out
        pos, quat = pose_of(od)
        out.map_stamp = self.map[2]
        feet = R.foot_positions_world(pos, quat, q)
        rel, unknown = foot_scan(self.map[1].height_at, self.pattern, feet, R.yaw_from_quat_wxyz(quat))
        out.heights = rel.astype(np.float32).ravel().tolist()
        out.foot_positions = [Point(x=float(f[0]), y=float(f[1]), z=float(f[2])) for f in feet]
        out.valid = bool(unknown <= self.p["max_unknown_fraction"])
        if self.pub_markers is not None:  # the samples at the terrain height read (foot height + relative)
            xy = sample_points(self.pattern, feet[:, :2], R.yaw_from_quat_wxyz(quat))
            self._scan_samples = (np.concatenate([xy, (rel + feet[:, None, 2])[..., None]], -1), out.valid)
        out.status = "ok" if out.valid else f"{unknown:.0%} of samples on unknown map cells"
        if not out.valid:
            self.warn("warning", f"foot scan invalid: {out.status}")
        return out

    def _sparse_msg(self, t: float) -> SparseLidarScan:
        c = self.cone
        out = SparseLidarScan(azimuth_edges=c.azimuth_edges.astype(np.float32).tolist(),
                              elevation_edges=c.elevation_edges.astype(np.float32).tolist(),
                              num_azimuth=c.num_azimuth, num_elevation=c.num_elevation, max_range=c.max_range)
        out.header.frame_id = self.p["base_frame"]
        if self.sparse is None:
            out.ranges, out.valid, out.status = [c.max_range] * c.size, False, "no cloud yet"
            return out
        t_cloud, ranges, problem = self.sparse
        out.header.stamp = stamp(t_cloud)
        out.ranges = ranges.tolist()
        if not problem and abs(t - t_cloud) > self.p["max_age_s"]:
            problem = f"cloud is {t - t_cloud:.2f} s older than the joint state"
            self.warn("warning", f"sparse LiDAR invalid: {problem}")
        out.valid, out.status = not problem, problem or "ok"
        return out

    def _publish_own_map(self, stamp) -> None:
        g = self.map[1]
        msg = ElevationMap(resolution=g.resolution, size_x=g.heights.shape[0], size_y=g.heights.shape[1])
        msg.header.stamp, msg.header.frame_id = stamp, self.p["odom_frame"]
        msg.center.x, msg.center.y = float(g.centre[0]), float(g.centre[1])
        msg.heights = g.heights.astype(np.float32).ravel().tolist()
        self.pub_map.publish(msg)


def main(args: list[str] | None = None) -> int:
    return spin_node(Perception, NODE_NAME, (ConfigError,), args)


if __name__ == "__main__":
    sys.exit(main())
