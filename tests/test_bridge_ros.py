"""The bridge as a separate process, started through the ament index as `ros2 run` would."""

import signal

import numpy as np
import pytest
from anymal_prior_msgs.msg import ElevationMap, FootContacts
from anymal_prior_msgs.srv import ResetRobot, SetTerrain
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState, PointCloud2

from anymal_prior_sim import robot as R
from anymal_prior_sim.ros_msgs import read_cloud_xyz, to_seconds
from anymal_prior_sim.terrain import generate
from ros_helpers import Probe, Process, bridge_args, unique_domain_id

PERIOD = R.Timing().control_dt  # [s] the bridge runs on these defaults
DISCOVERY = 15.0  # [s] generous: first message typically ~0.4 s, seen up to ~1.9 s


def target(q: np.ndarray, names=R.JOINT_NAMES) -> JointState:
    return JointState(name=list(names), position=[float(v) for v in q])


class Lockstep:
    """Drives a lockstep bridge: every command advances exactly one control period."""

    def __init__(self, probe: Probe):
        self.probe = probe
        self.joints = probe.collect(JointState, "/joint_states")
        self.odom = probe.collect(Odometry, "/odom")
        self.clouds = probe.collect(PointCloud2, "/lidar/points", reliable=False)
        self.maps = probe.collect(ElevationMap, "/elevation_map", depth=10)
        self.contacts = probe.collect(FootContacts, "/foot_contacts")
        self.imu = probe.collect(Imu, "/imu/data", reliable=False)
        self.clock = probe.collect(Clock, "/clock")
        self.pub = probe.node.create_publisher(JointState, "/joint_targets", 10)
        probe.spin_until(lambda: self.pub.get_subscription_count() > 0 and len(self.joints) > 0, DISCOVERY,
                         "the bridge's /joint_targets subscription and first /joint_states")

    def step(self, n: int, q: np.ndarray = R.DEFAULT_Q) -> None:
        """Send n commands, each after the state of the previous one arrived.

        Waits by stamp, not by message count: the bridge republishes its state when a subscriber
        appears or on a reset, and such a copy arriving late must not be taken for the next period.
        """
        for _ in range(n):
            t_next = self.last_time() + PERIOD - 1e-6
            self.pub.publish(target(q))
            self.probe.spin_until(lambda: self.last_time() >= t_next, 10.0, "the next /joint_states")

    def last_time(self) -> float:
        return to_seconds(self.joints[-1].header.stamp)


@pytest.fixture(scope="module")
def lockstep_flat():
    domain = unique_domain_id()
    proc = Process("anymal_prior_sim", "bridge", bridge_args(mode="lockstep", terrain="flat", command_timeout_s=10.0),
                   domain)
    probe = Probe(domain)
    try:
        drv = Lockstep(probe)
        drv.step(150)  # 3 s of simulated time standing under default targets
        yield drv, proc
    finally:
        probe.close()
        out = proc.stop()
        print(out)


def test_joint_names_and_order(lockstep_flat):
    drv, _ = lockstep_flat
    msg = drv.joints[-1]
    assert list(msg.name) == list(R.JOINT_NAMES)
    assert len(msg.position) == len(msg.velocity) == len(msg.effort) == 12
    np.testing.assert_allclose(msg.position, R.DEFAULT_Q, atol=0.4)


def test_lockstep_advances_exactly_one_period_per_command(lockstep_flat):
    drv, _ = lockstep_flat
    t0, n0 = drv.last_time(), len(drv.joints)
    drv.step(5)
    new = [to_seconds(m.header.stamp) for m in drv.joints[n0:]]
    np.testing.assert_allclose(new, t0 + PERIOD * np.arange(1, 6), atol=1e-6)  # one state per command, in order
    drv.probe.spin_until(lambda: drv.clock and abs(to_seconds(drv.clock[-1].clock) - drv.last_time()) < 1e-9,
                         5.0, "/clock to show the same simulation time as /joint_states")


def test_lockstep_does_not_step_again_on_a_second_answer_to_an_old_state(lockstep_flat):
    drv, _ = lockstep_flat
    t0, n0 = drv.last_time(), len(drv.joints)
    old = target(R.DEFAULT_Q)
    old.header.stamp = drv.joints[-2].header.stamp  # an answer to the state before the current one
    drv.pub.publish(old)
    # before the fix it stepped the world with a target computed for the state before
    drv.probe.spin_for(0.5)
    assert len(drv.joints) == n0, [to_seconds(m.header.stamp) for m in drv.joints[n0:]]
    drv.step(1)  # an answer to the current state (unstamped) steps it, once
    new = [to_seconds(m.header.stamp) for m in drv.joints[n0:]]
    assert new == pytest.approx([t0 + PERIOD], abs=1e-6), new


def test_stands_at_plausible_height(lockstep_flat):
    drv, _ = lockstep_flat
    assert drv.last_time() >= 3.0
    z = np.array([m.pose.pose.position.z for m in drv.odom[-50:]])
    assert 0.45 < z.min() and z.max() < 0.62 and np.ptp(z) < 0.01
    assert drv.odom[-1].header.frame_id == "odom" and drv.odom[-1].child_frame_id == "base"
    assert all(drv.contacts[-1].in_contact)
    assert drv.imu[-1].linear_acceleration.z == pytest.approx(9.81, abs=0.3)  # standing still: gravity


def test_lidar_ranges_match_mount_geometry(lockstep_flat):
    drv, _ = lockstep_flat
    cloud = drv.clouds[-1]
    assert cloud.header.frame_id == "lidar"
    pts = read_cloud_xyz(cloud).astype(np.float64)
    od = next(o for o in reversed(drv.odom) if o.header.stamp == cloud.header.stamp)
    p, q = od.pose.pose.position, od.pose.pose.orientation
    rot = R.quat_wxyz_to_matrix(np.array([q.w, q.x, q.y, q.z]))
    world = np.array([p.x, p.y, p.z]) + (R.LIDAR_IN_BASE + pts) @ rot.T
    np.testing.assert_allclose(world[:, 2], 0.0, atol=2e-4)  # all returns on the ground, none on the robot
    assert len(pts) == 8 * 1800  # 8 downward channels x 0.2 deg
    mount = p.z + R.LIDAR_IN_BASE[2]
    rng = np.linalg.norm(pts, axis=1)
    assert rng.min() == pytest.approx(mount / np.sin(np.deg2rad(15)), rel=0.02)


def test_reset_and_terrain_services_and_map_agrees_with_generator(lockstep_flat):
    drv, _ = lockstep_flat
    probe = drv.probe
    res = probe.call(SetTerrain, "/sim/set_terrain", SetTerrain.Request(name="volcano", difficulty=0.5, seed=0))
    assert not res.success and "unknown terrain" in res.message
    res = probe.call(SetTerrain, "/sim/set_terrain", SetTerrain.Request(name="stairs_down", difficulty=0.6, seed=3))
    assert res.success, res.message
    res = probe.call(ResetRobot, "/sim/reset", ResetRobot.Request(use_spawn=False, x=2.2, y=0.9, yaw=0.3))
    assert res.success
    t_reset = drv.last_time()
    drv.step(5)  # the map is published at 10 Hz = every 5th period
    assert drv.last_time() > t_reset  # simulation time does not jump back on reset
    probe.spin_until(lambda: drv.maps and to_seconds(drv.maps[-1].header.stamp) > t_reset, 5.0,
                     "an elevation map after the reset")
    msg = drv.maps[-1]
    assert (msg.size_x, msg.size_y, msg.header.frame_id) == (100, 100, "odom")
    h = np.asarray(msg.heights, dtype=np.float64).reshape(msg.size_x, msg.size_y)
    assert abs(msg.center.x - 2.2) < 0.05 and abs(msg.center.y - 0.9) < 0.05
    off = (np.arange(100) - 50 + 0.5) * msg.resolution
    gx, gy = np.meshgrid(msg.center.x + off, msg.center.y + off, indexing="ij")
    truth = generate("stairs_down", 0.6, 3).height_at(np.stack([gx, gy], -1))
    np.testing.assert_allclose(h, truth, atol=1e-5)
    assert np.unique(np.round(h, 3)).size >= 4


@pytest.fixture()
def realtime_bridge():
    domain = unique_domain_id()
    proc = Process("anymal_prior_sim", "bridge",
                   bridge_args(mode="realtime", terrain="flat", command_timeout_s=1.0, lidar_enabled=False), domain)
    probe = Probe(domain)
    yield probe, proc
    probe.close()
    proc.stop()


def test_malformed_commands_are_rejected_and_the_robot_keeps_standing(realtime_bridge):
    probe, proc = realtime_bridge
    joints = probe.collect(JointState, "/joint_states")
    odom = probe.collect(Odometry, "/odom")
    pub = probe.node.create_publisher(JointState, "/joint_targets", 10)
    probe.spin_until(lambda: pub.get_subscription_count() > 0 and joints, DISCOVERY, "bridge discovery")
    now = lambda: to_seconds(joints[-1].header.stamp)  # noqa: E731
    t = now()
    probe.spin_until(lambda: now() > t + 1.0, 10.0, "1 s of standing")
    q_stand = np.array(joints[-1].position)
    # a valid target visibly not the default stance (front knees bent 0.25 rad more), repeated
    # every 0.05 s as a controller would; the 1 s timeout leaves margin for a starved test process
    good = R.DEFAULT_Q.copy()
    good[[2, 5]] -= 0.25
    names = list(R.JOINT_NAMES)
    bad = [
        JointState(name=names, position=list(good[:-1])),                       # wrong length
        JointState(name=names[:-1], position=list(good[:-1])),                   # missing joint
        JointState(name=names[:-1] + ["LF_FOO"], position=list(good)),           # unknown name
        JointState(name=names[:-1] + ["LF_HAA"], position=list(good)),           # duplicate
        JointState(name=names, position=[float("nan")] + list(good[1:])),        # NaN
        JointState(name=names, position=list(good[:-1]) + [float("inf")]),       # inf
        JointState(name=names, position=list(good), velocity=[0.0] * 12),        # velocity control
    ]
    timer = probe.node.create_timer(0.05, lambda: pub.publish(target(good)))
    t = now()
    probe.spin_until(lambda: now() > t + 2.0, 10.0, "2 s under the valid target")  # settled
    q_good = np.array(joints[-1].position)
    assert q_good[2] < q_stand[2] - 0.1 and q_good[5] < q_stand[5] - 0.1  # the target took effect
    for b in bad:  # the valid target keeps coming from the timer in between
        pub.publish(b)
        probe.spin_for(0.1)
    t = now()
    probe.spin_until(lambda: now() > t + 0.3, 10.0, "0.3 s more")
    q = np.array(joints[-1].position)
    # still under the valid target: the 0.25 rad bend kept (0.05: the feet may slide a little)
    assert np.all(np.isfinite(q)) and np.abs(q - q_good).max() < 0.05
    assert 0.4 < odom[-1].pose.pose.position.z < 0.62
    # no commands: after the timeout the bridge returns to the default stance and keeps standing
    timer.cancel()
    t = now()
    probe.spin_until(lambda: now() > t + 2.5, 10.0, "2.5 s without commands")
    # back to the stance (the feet may have slid a little: 0.05 rad, vs 0.25 rad of bent knees)
    assert np.abs(np.array(joints[-1].position) - q_stand).max() < 0.05
    assert odom[-1].pose.pose.position.z > 0.45
    out = proc.stop()
    assert proc.returncode == 0, out
    for reason in ("12 names but 11 positions", "missing", "unknown", "duplicate", "non-finite", "only position"):
        assert reason in out, f"no error logged for: {reason}\n{out}"
    assert "rejected 7" in out, out


def test_sigterm_stops_the_bridge_in_order():
    domain = unique_domain_id()
    proc = Process("anymal_prior_sim", "bridge", bridge_args(mode="fast", terrain="flat", lidar_enabled=False), domain)
    probe = Probe(domain)
    try:
        joints = probe.collect(JointState, "/joint_states")
        probe.spin_until(lambda: joints, DISCOVERY, "the bridge's first /joint_states")
        proc.proc.send_signal(signal.SIGTERM)  # what a process manager sends
        assert proc.wait(30) == 0, proc.output()
        assert "stopped at sim time" in proc.output()  # the shutdown path ran (an MP4 would be closed)
    finally:
        probe.close()
        proc.stop()


def test_bad_parameters_exit_with_a_message():
    proc = Process("anymal_prior_sim", "bridge", bridge_args(difficulty=2.0), unique_domain_id())
    assert proc.wait(30) == 2
    assert "parameter 'difficulty': expected float in [0.0, 1.0], got 2.0" in proc.output()
