"""Markers: the perception node draws its foot scan samples and sparse cone rays, the policy node the
goal and the path walked; `publish_markers: false` turns each off."""

import numpy as np
import pytest
from anymal_prior_msgs.msg import ElevationMap, FootHeightScan, PolicyState, SparseLidarScan
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState, PointCloud2
from visualization_msgs.msg import Marker, MarkerArray

from anymal_prior_policy.foot_scan import RingPattern, sample_points
from anymal_prior_policy.sparse_lidar import SparseCone
from anymal_prior_sim import robot as R
from anymal_prior_sim.ros_msgs import make_cloud, read_cloud_xyz, stamp, to_seconds
from ros_helpers import Probe, Process, bridge_args, unique_domain_id
from test_policy_ros import FakeRobot

DISCOVERY = 30.0
MAP_HEIGHT = 0.07
HIT_BINS, HIT_RANGES = (0, 100, 200), (2.0, 3.0, 4.0)  # returns in three bins of the sparse cone


def _by_ns(arr: MarkerArray) -> dict[str, Marker]:
    return {m.ns: m for m in arr.markers}


class FakeSensors:
    """The probe plays the bridge for the perception node: one map, cloud, odometry and joint state a tick."""

    def __init__(self, probe: Probe):
        n = probe.node
        self.probe = probe
        self.scans = probe.collect(FootHeightScan, "/perception/foot_scan")
        self.sparse = probe.collect(SparseLidarScan, "/perception/sparse_lidar")
        self.markers = probe.collect(MarkerArray, "/perception/markers")
        self.map_points = probe.collect(PointCloud2, "/perception/map_points")
        self.js = n.create_publisher(JointState, "/joint_states", 10)
        self.od = n.create_publisher(Odometry, "/odom", 10)
        self.map = n.create_publisher(ElevationMap, "/elevation_map", 10)
        self.cloud = n.create_publisher(PointCloud2, "/lidar/points", 10)
        self.t = 50.0
        self.centres: dict[float, float] = {}  # map stamp -> its centre x
        probe.spin_until(lambda: all(p.get_subscription_count() for p in (self.js, self.od, self.map, self.cloud))
                         and n.count_publishers("/perception/foot_scan"), DISCOVERY, "the perception node")

    def tick(self, x: float) -> FootHeightScan:
        self.t += 0.02
        t = self.t
        em = ElevationMap(resolution=0.04, size_x=100, size_y=100, heights=[MAP_HEIGHT] * 10000)
        em.header.stamp, em.header.frame_id = stamp(t), "odom"
        em.center.x = x
        self.centres[round(t, 6)] = x
        self.map.publish(em)
        pts = (SparseCone().directions[list(HIT_BINS)] * np.array(HIT_RANGES)[:, None]).astype(np.float32)  # on the bins' rays
        self.cloud.publish(make_cloud(pts, np.zeros(3, np.uint16), "lidar", t))
        od = Odometry()
        od.header.stamp, od.header.frame_id, od.child_frame_id = stamp(t), "odom", "base"
        od.pose.pose.position.x, od.pose.pose.position.z, od.pose.pose.orientation.w = x, 0.55, 1.0
        self.od.publish(od)
        js = JointState(name=list(R.JOINT_NAMES), position=[float(q) for q in R.DEFAULT_Q])
        js.header.stamp = stamp(t)
        self.js.publish(js)
        self.probe.spin_until(lambda: self.scans and abs(to_seconds(self.scans[-1].header.stamp) - t) < 1e-6, 10.0,
                              f"the foot scan of {t:.2f}")
        return self.scans[-1]

    def warm_up(self) -> None:
        """Tick until a scan is valid: the first map can reach the node after the first joint states."""
        for _ in range(100):
            if self.tick(0.0).valid:
                return
        raise AssertionError(f"no valid foot scan in 100 ticks: {self.scans[-1].status}")


@pytest.fixture()
def perception(request):
    domain = unique_domain_id()
    proc = Process("anymal_prior_policy", "perception", bridge_args(**request.param), domain)
    probe = Probe(domain)
    try:
        yield FakeSensors(probe), proc
    finally:
        probe.close()
        print(proc.stop())


@pytest.mark.parametrize("perception", [{}], indirect=True)
def test_perception_draws_the_foot_scan_and_the_cone(perception):
    sensors, _ = perception
    sensors.warm_up()
    for k in range(1, 6):
        scan = sensors.tick(0.1 * k)
    assert scan.valid, scan.status
    n = len(sensors.scans)  # markers go with outputs 0, 5, 10, ...: the last tick's when n - 1 is one of them
    for k in range(6, 6 + (5 - (n - 1) % 5) % 5):
        scan = sensors.tick(0.5)
    sensors.probe.spin_until(lambda: sensors.markers and abs(to_seconds(sensors.markers[-1].markers[0].header.stamp)
                                                             - sensors.t) < 1e-6, 10.0, "the markers of the last output")
    ns = _by_ns(sensors.markers[-1])
    m = ns["foot_scan"]
    assert m.type == Marker.SPHERE_LIST and m.header.frame_id == "odom" and to_seconds(m.header.stamp) == pytest.approx(sensors.t)
    xyz = np.array([[p.x, p.y, p.z] for p in m.points])
    feet = R.foot_positions_world(np.array([0.5, 0.0, 0.55]), np.array([1.0, 0, 0, 0]), R.DEFAULT_Q)
    expected_xy = sample_points(RingPattern(), feet[:, :2], np.array(0.0)).reshape(-1, 2)
    np.testing.assert_allclose(xyz[:, :2], expected_xy, atol=1e-9)
    np.testing.assert_allclose(xyz[:, 2], MAP_HEIGHT, atol=1e-6)  # the terrain height each sample read
    # the cone: rays from the LiDAR origin (base frame) to the returns of the bins that have one
    rays, cone = ns["sparse_cone"], SparseCone()
    assert rays.type == Marker.LINE_LIST and rays.header.frame_id == "base"
    seg = np.array([[p.x, p.y, p.z] for p in rays.points]).reshape(-1, 2, 3)
    np.testing.assert_allclose(seg[:, 0], np.broadcast_to(R.LIDAR_IN_BASE, seg[:, 0].shape), atol=1e-12)
    ranges = np.asarray(sensors.sparse[-1].ranges)
    hit = ranges < cone.max_range
    assert list(np.flatnonzero(hit)) == list(HIT_BINS) and len(seg) == 3
    np.testing.assert_allclose(seg[:, 1] - seg[:, 0], cone.directions[list(HIT_BINS)] * np.array(HIT_RANGES)[:, None],
                               atol=1e-5)
    assert len(ns["sparse_cone_empty"].points) == 2 * (cone.size - 3)
    # the map the scans read, as a cloud of its known cells, drawn with the markers
    sensors.probe.spin_until(lambda: len(sensors.map_points) >= 2, 10.0, "two maps' clouds")
    last = sensors.map_points[-1]
    cloud = read_cloud_xyz(last)
    assert last.header.frame_id == "odom" and cloud.shape == (10000, 3)
    np.testing.assert_allclose(cloud[:, 2], MAP_HEIGHT, atol=1e-6)
    cx = sensors.centres[round(to_seconds(last.header.stamp), 6)]
    np.testing.assert_allclose([cloud[:, 0].min(), cloud[:, 0].max()], [cx - 1.98, cx + 1.98], atol=1e-5)
    np.testing.assert_allclose([cloud[:, 1].min(), cloud[:, 1].max()], [-1.98, 1.98], atol=1e-5)


@pytest.mark.parametrize("perception", [{"publish_markers": False}], indirect=True)
def test_perception_markers_switched_off(perception):
    sensors, _ = perception
    sensors.warm_up()
    for k in range(6):
        assert sensors.tick(0.1 * k).valid
    assert sensors.probe.node.count_publishers("/perception/markers") == 0
    assert sensors.probe.node.count_publishers("/perception/map_points") == 0
    sensors.probe.spin_for(0.3)
    assert sensors.markers == [] and sensors.map_points == []


def _policy(tiny_exports, **params):
    domain = unique_domain_id()
    proc = Process("anymal_prior_policy", "policy",
                   bridge_args(lowlevel_path=str(tiny_exports["lowlevel"]), control="motion", **params), domain)
    probe = Probe(domain)
    return proc, probe


def _walk(robot: FakeRobot, x: float) -> PolicyState:
    """One tick with the base at (x, 0): odometry, joint state, the policy's answer."""
    robot.t += 0.02
    t = robot.t
    od = Odometry()
    od.header.stamp, od.header.frame_id, od.child_frame_id = stamp(t), "odom", "base"
    od.pose.pose.position.x, od.pose.pose.position.z, od.pose.pose.orientation.w = x, 0.6, 1.0
    robot.od.publish(od)
    js = JointState(name=list(R.JOINT_NAMES), position=[float(q) for q in R.DEFAULT_Q], velocity=[0.0] * 12)
    js.header.stamp = stamp(t)
    robot.js.publish(js)
    robot.probe.spin_until(lambda: robot.states and abs(to_seconds(robot.states[-1].header.stamp) - t) < 1e-6, 10.0,
                           f"the policy's answer at {t:.2f}")
    return robot.states[-1]


def test_policy_draws_the_goal_and_the_path_walked(tiny_exports):
    proc, probe = _policy(tiny_exports)
    try:
        robot = FakeRobot(probe)
        got = probe.collect(MarkerArray, "/policy/markers")
        _walk(robot, 0.0)
        probe.spin_until(lambda: got, 10.0, "the first /policy/markers")
        first = _by_ns(got[-1])
        assert first["goal"].action == Marker.DELETE and first["path"].action == Marker.DELETE  # nothing yet
        robot.send_goal(3.0, 1.0)
        for k in range(1, 11):
            _walk(robot, 0.1 * k)
        probe.spin_until(lambda: len(got) >= 3, 10.0, "markers of ticks 0, 5 and 10")
        arr = got[-1]
        goals = [m for m in arr.markers if m.ns == "goal"]
        sphere = next(m for m in goals if m.type == Marker.SPHERE)
        assert sphere.action == Marker.ADD and sphere.header.frame_id == "odom"
        assert (sphere.pose.position.x, sphere.pose.position.y) == pytest.approx((3.0, 1.0))
        disc = next(m for m in goals if m.type == Marker.CYLINDER)
        assert disc.scale.x == pytest.approx(2 * 0.3)  # reach_distance of policy.yaml
        path = _by_ns(arr)["path"]
        assert path.type == Marker.LINE_STRIP
        xs = [p.x for p in path.points]
        assert xs == pytest.approx([0.1 * k for k in range(0, 11)])  # every 10 cm step (> 5 cm) is kept
        assert to_seconds(path.header.stamp) == pytest.approx(robot.t)
    finally:
        probe.close()
        print(proc.stop())


def test_policy_markers_switched_off(tiny_exports):
    proc, probe = _policy(tiny_exports, publish_markers=False)
    try:
        robot = FakeRobot(probe)
        got = probe.collect(MarkerArray, "/policy/markers")
        for k in range(6):
            _walk(robot, 0.1 * k)
        assert probe.node.count_publishers("/policy/markers") == 0
        probe.spin_for(0.3)
        assert got == []
    finally:
        probe.close()
        print(proc.stop())
