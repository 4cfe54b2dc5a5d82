"""The perception node through ROS: equal to the training-side functions, and robust to bad input."""

import numpy as np
import pytest
from anymal_prior_msgs.msg import ElevationMap, FootHeightScan, SparseLidarScan
from anymal_prior_msgs.srv import ResetRobot
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState, PointCloud2

from anymal_prior_policy.foot_scan import RingPattern, foot_scan
from anymal_prior_policy.sparse_lidar import SparseCone
from anymal_prior_sim import robot as R
from anymal_prior_sim.robot import yaw_from_quat_wxyz
from anymal_prior_sim.ros_msgs import make_cloud, read_cloud_xyz, stamp, to_seconds
from anymal_prior_sim.sensors import GridMap
from ros_helpers import Probe, Process, bridge_args, unique_domain_id
from test_bridge_ros import DISCOVERY, Lockstep


@pytest.fixture(scope="module")
def running():
    domain = unique_domain_id()
    bridge = Process("anymal_prior_sim", "bridge", bridge_args(mode="lockstep", terrain="stairs_down", difficulty=0.6),
                     domain)
    perception = Process("anymal_prior_policy", "perception", [], domain)
    probe = Probe(domain)
    try:
        scans = probe.collect(FootHeightScan, "/perception/foot_scan")
        sparse = probe.collect(SparseLidarScan, "/perception/sparse_lidar")
        drv = Lockstep(probe)
        node = probe.node
        probe.spin_until(lambda: node.count_subscribers("/joint_states") >= 2 and node.count_publishers("/perception/foot_scan")
                         and node.count_publishers("/perception/sparse_lidar"), DISCOVERY, "the perception node")
        # front feet 0.2 m from the edge of the top platform, so that the scans see the first step down
        assert probe.call(ResetRobot, "/sim/reset", ResetRobot.Request(use_spawn=False, x=0.45, y=0.0)).success
        for _ in range(100):  # until the perception node's outputs reach the probe
            drv.step(1)
            probe.spin_for(0.02)
            if scans and scans[-1].valid:
                break
        # one state at a time, each waiting for its foot scan: stepped 60 at once, a slow machine's perception
        # falls max_age_s behind and pairs some joint states with a neighbouring odometry (its documented
        # fallback, not what these tests compare)
        for _ in range(60):
            drv.step(1)
            probe.spin_until(lambda: scans and to_seconds(scans[-1].header.stamp) >= drv.last_time() - 1e-9, 10.0,
                             "the foot scan of the last state")
        probe.spin_until(lambda: to_seconds(drv.odom[-1].header.stamp) >= drv.last_time() - 1e-9, 10.0,
                         "the odometry of the last state")
        yield drv, scans, sparse
    finally:
        probe.close()
        print(perception.stop(), bridge.stop())


def test_foot_scans_equal_the_training_side_function(running):
    drv, scans, _ = running
    pattern = RingPattern()
    maps = {(m.header.stamp.sec, m.header.stamp.nanosec): m for m in drv.maps}
    checked = 0
    for scan in scans[-20:]:
        assert scan.valid, scan.status
        key = (scan.header.stamp.sec, scan.header.stamp.nanosec)
        # a reset republishes the state under the same stamp: such stamps are ambiguous, and not among these
        [js] = [j for j in drv.joints if (j.header.stamp.sec, j.header.stamp.nanosec) == key]
        [od] = [o for o in drv.odom if (o.header.stamp.sec, o.header.stamp.nanosec) == key]
        em = maps[(scan.map_stamp.sec, scan.map_stamp.nanosec)]
        grid = GridMap(np.asarray(em.heights, np.float32).reshape(em.size_x, em.size_y),
                       np.array([em.center.x, em.center.y]), em.resolution)
        p, q = od.pose.pose.position, od.pose.pose.orientation
        quat = np.array([q.w, q.x, q.y, q.z])
        feet = R.foot_positions_world(np.array([p.x, p.y, p.z]), quat, R.reorder(np.array(js.position), js.name))
        rel, _ = foot_scan(grid.height_at, pattern, feet, yaw_from_quat_wxyz(quat))
        np.testing.assert_allclose(np.array(scan.heights).reshape(4, -1), rel, atol=1e-6)
        checked += 1
    assert checked == 20
    # on top of the stairs_down pyramid, the outer samples of the front feet see the first step down
    assert min(scans[-1].heights) < -0.15  # risers are 0.17 m at difficulty 0.6


def test_sparse_lidar_equals_the_training_side_reduction(running):
    drv, _, sparse = running
    cone = SparseCone()
    clouds = {(c.header.stamp.sec, c.header.stamp.nanosec): c for c in drv.clouds}
    matched = [s for s in sparse if (s.header.stamp.sec, s.header.stamp.nanosec) in clouds]
    assert matched, "no sparse scan whose cloud the probe received"
    for s in matched[-3:]:
        assert s.valid, s.status
        assert (s.num_azimuth, s.num_elevation, len(s.ranges)) == (36, 8, 288)
        pts = read_cloud_xyz(clouds[(s.header.stamp.sec, s.header.stamp.nanosec)])
        np.testing.assert_allclose(s.ranges, cone.reduce(pts), atol=1e-6)
    assert min(matched[-1].ranges) < cone.max_range  # the steps below are in the cone


@pytest.fixture()
def perception_alone():
    domain = unique_domain_id()
    proc = Process("anymal_prior_policy", "perception", ["--ros-args", "-p", "max_age_s:=0.3"], domain)
    probe = Probe(domain)
    pubs = {
        "js": probe.node.create_publisher(JointState, "/joint_states", 10),
        "odom": probe.node.create_publisher(Odometry, "/odom", 10),
        "map": probe.node.create_publisher(ElevationMap, "/elevation_map", 1),
        "cloud": probe.node.create_publisher(PointCloud2, "/lidar/points", 10),
    }
    scans = probe.collect(FootHeightScan, "/perception/foot_scan")
    sparse = probe.collect(SparseLidarScan, "/perception/sparse_lidar")
    probe.spin_until(lambda: all(p.get_subscription_count() for p in pubs.values()), DISCOVERY, "perception discovery")
    yield probe, proc, pubs, scans, sparse
    probe.close()
    proc.stop()


def _inputs(t: float, odom_t: float | None = None, map_frame: str = "odom"):
    js = JointState(name=list(R.JOINT_NAMES), position=R.DEFAULT_Q.tolist())
    js.header.stamp = stamp(t)
    od = Odometry()
    od.header.stamp, od.header.frame_id, od.child_frame_id = stamp(t if odom_t is None else odom_t), "odom", "base"
    od.pose.pose.position.z, od.pose.pose.orientation.w = 0.55, 1.0
    em = ElevationMap(resolution=0.04, size_x=100, size_y=100, heights=[0.0] * 10000)
    em.header.stamp, em.header.frame_id = stamp(t), map_frame
    return js, od, em


def _send_and_get(probe, pubs, box, msgs, what):
    """Publish in order; return the first new output stamped like the first joint state or cloud sent."""
    want = next(m.header.stamp for k, m in msgs if k in ("cloud", "js"))
    n = len(box)
    for key, msg in msgs:
        pubs[key].publish(msg)
        # keep the order: map and cloud must land before the joint state that triggers (the node takes
        # the newest of each; its executor serves /joint_states first when several are waiting)
        probe.spin_for(0.2 if key in ("map", "cloud") else 0.05)
    find = lambda: [b for b in box[n:] if b.header.stamp == want]  # noqa: E731
    probe.spin_until(find, 10.0, what)
    return find()[0]


def test_bad_inputs_give_invalid_outputs_not_crashes(perception_alone):
    probe, proc, pubs, scans, sparse = perception_alone
    js, od, em = _inputs(1.0)
    pubs["map"].publish(em)
    probe.spin_for(0.5)  # 40 kB in UDP fragments: let it land before the joint state that triggers
    ok = _send_and_get(probe, pubs, scans, [("map", em), ("odom", od), ("js", js)], "a scan from good inputs")
    assert ok.valid and np.allclose(ok.heights, -np.array(ok.foot_positions[0].z), atol=0.02)

    js, od, em = _inputs(2.0)
    js.name, js.position = js.name[:-1], js.position[:-1]
    s = _send_and_get(probe, pubs, scans, [("map", em), ("odom", od), ("js", js)], "a scan from missing joints")
    assert not s.valid and "missing" in s.status and np.isfinite(s.heights).all()

    js, od, em = _inputs(3.0, odom_t=1.5)
    later, _, _ = _inputs(3.31)  # a joint state waits for its odometry until a newer one is max_age_s ahead
    s = _send_and_get(probe, pubs, scans, [("map", em), ("odom", od), ("js", js), ("js", later)],
                      "a scan with stale odometry")
    assert not s.valid and "odometry" in s.status
    # its own odometry lost, a neighbouring one within max_age_s: the pose of another time, not a valid scan
    js, od, em = _inputs(3.5, odom_t=3.44)
    later, _, _ = _inputs(3.81)
    s = _send_and_get(probe, pubs, scans, [("map", em), ("odom", od), ("js", js), ("js", later)],
                      "a scan whose nearest odometry is 60 ms away")
    assert not s.valid and "pair_tolerance_s" in s.status and "60 ms" in s.status

    js, od, em = _inputs(4.0, map_frame="map")
    s = _send_and_get(probe, pubs, scans, [("map", em), ("odom", od), ("js", js)], "a scan with a map in the wrong frame")
    assert not s.valid and "elevation map" in s.status  # the last good map (t=3) is too old now

    js, od, em = _inputs(5.0)
    pts = np.array([3.0 * SparseCone().directions[100], [np.nan, 0.0, 0.0], [np.inf, 1.0, 1.0]], np.float32)  # one bin's ray
    s = _send_and_get(probe, pubs, sparse, [("cloud", make_cloud(pts, np.zeros(3, np.uint16), "lidar", 5.0)), ("odom", od), ("js", js)],
                      "sparse from a cloud with NaN points")
    assert s.valid and np.isfinite(s.ranges).all() and min(s.ranges) == pytest.approx(np.linalg.norm(pts[0]), abs=1e-5)

    js, od, em = _inputs(6.0)
    s = _send_and_get(probe, pubs, sparse, [("cloud", make_cloud(np.zeros((0, 3)), np.zeros(0), "lidar", 6.0)), ("odom", od), ("js", js)],
                      "sparse from an empty cloud")
    assert not s.valid and "empty" in s.status

    js, od, em = _inputs(7.0)
    s = _send_and_get(probe, pubs, sparse, [("cloud", make_cloud(pts[:1], np.zeros(1), "camera", 7.0)), ("odom", od), ("js", js)],
                      "sparse from a cloud in the wrong frame")
    assert not s.valid and "frame" in s.status

    js, od, em = _inputs(9.0)
    pts_ok = make_cloud(pts[:1], np.zeros(1), "lidar", 7.5)
    s = _send_and_get(probe, pubs, sparse, [("cloud", pts_ok), ("odom", od), ("js", js)], "sparse with a stale cloud")
    assert not s.valid and "older" in s.status
    # two joint states ahead of their odometry (a busy executor): each goes with the pose of its own time
    em = _inputs(10.0)[2]
    (js1, od1, _), (js2, od2, _) = _inputs(10.0), _inputs(10.02)
    od2.pose.pose.position.x = 0.1
    n = len(scans)
    for key, msg in [("map", em), ("js", js1), ("js", js2), ("odom", od1), ("odom", od2)]:
        pubs[key].publish(msg)
        probe.spin_for(0.2 if key == "map" else 0.05)
    probe.spin_until(lambda: len([s for s in scans[n:] if s.header.stamp in (js1.header.stamp, js2.header.stamp)]) == 2,
                     10.0, "the scans of two joint states that came before their odometry")
    s1, s2 = [next(s for s in scans[n:] if s.header.stamp == j.header.stamp) for j in (js1, js2)]
    assert s1.valid and s2.valid
    assert s2.foot_positions[0].x - s1.foot_positions[0].x == pytest.approx(0.1, abs=1e-9)
    assert proc.proc.poll() is None  # still running
    out = proc.stop()
    assert "NaN/inf points" in out and "missing" in out


def test_node_builds_its_own_map_from_lidar():
    domain = unique_domain_id()
    bridge = Process("anymal_prior_sim", "bridge", bridge_args(mode="lockstep", terrain="boxes", difficulty=1.0,
                                                               elevation_map_enabled=False), domain)
    perception = Process("anymal_prior_policy", "perception",
                         ["--ros-args", "-p", "terrain_source:=lidar", "-p", "map_size_m:=8.0"], domain)
    probe = Probe(domain)
    try:
        maps = probe.collect(ElevationMap, "/perception/elevation_map", depth=10)
        drv = Lockstep(probe)
        node = probe.node
        probe.spin_until(lambda: node.count_subscribers("/lidar/points") >= 1 and node.count_publishers("/perception/elevation_map"),
                         DISCOVERY, "the perception node")
        for _ in range(100):
            drv.step(5)  # a cloud every 5 periods
            if len(maps) >= 3:
                break
        assert len(maps) >= 3
        m = maps[-1]
        h = np.asarray(m.heights, np.float32).reshape(m.size_x, m.size_y)
        seen = np.isfinite(h)
        assert 0.05 < seen.mean() < 0.9  # a standing VLP-16 sees a ring beyond ~2.2 m, not its feet
        from anymal_prior_sim.terrain import generate

        off = (np.arange(m.size_x) - m.size_x / 2 + 0.5) * m.resolution
        gx, gy = np.meshgrid(m.center.x + off, m.center.y + off, indexing="ij")
        truth = generate("boxes", 1.0, 0).height_at(np.stack([gx, gy], -1))
        assert np.median(np.abs(h[seen] - truth[seen])) < 0.01
    finally:
        probe.close()
        perception.stop()
        bridge.stop()
