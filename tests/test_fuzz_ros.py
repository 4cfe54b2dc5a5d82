"""Every node's inputs fuzzed: each bad input is refused or handled as documented, with a message;
no node crashes, hangs or publishes a NaN. The README lists the cases (with those of
test_bridge_ros, test_perception_ros and test_policy_ros that came before)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from anymal_prior_msgs.msg import FootHeightScan, PolicyState, SparseLidarScan
from anymal_prior_msgs.srv import ResetRobot, SetTerrain
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from anymal_prior_sim import robot as R
from anymal_prior_sim.ros_msgs import stamp
from ros_helpers import Process, unique_domain_id
from test_bridge_ros import lockstep_flat, target  # noqa: F401 - a fixture
from test_perception_ros import _inputs, _send_and_get, perception_alone  # noqa: F401 - a fixture
from test_policy_ros import _policy

M = PolicyState


def _finite(msgs, *fields) -> bool:
    for m in msgs:
        for f in fields:
            v = m
            for part in f.split("."):
                v = getattr(v, part)
            if not np.isfinite(np.asarray(v, dtype=np.float64)).all():
                return False
    return True


# --- bridge --------------------------------------------------------------------------------
def test_bridge_fuzz(lockstep_flat):  # noqa: F811 - the fixture
    drv, proc = lockstep_flat
    probe = drv.probe
    names = list(R.JOINT_NAMES)

    def no_step(msg: JointState) -> None:
        """A refused command does not advance a lockstep bridge; the next good one does."""
        t = drv.last_time()
        drv.pub.publish(msg)
        probe.spin_for(0.2)
        assert drv.last_time() == t
        drv.step(1)

    no_step(JointState())                                                          # empty
    no_step(JointState(name=[f"J{i}" for i in range(50_000)], position=[0.0] * 50_000))  # huge
    no_step(JointState(name=names, position=[0.0] * 12, effort=[1.0] * 12))        # effort control
    drv.step(3, np.full(12, 1e6))                                                  # far beyond limits: clamped
    t = drv.last_time()
    for _ in range(200):  # a burst: queues keep the newest (depth 10), each command kept is one period
        drv.pub.publish(target(R.DEFAULT_Q))
    probe.spin_until(lambda: drv.last_time() >= t + 0.02 - 1e-6, 10.0, "a period after a burst of 200")
    probe.spin_for(1.0)
    assert drv.last_time() <= t + 200 * 0.02 + 1e-6
    bad_resets = {"not finite": ResetRobot.Request(use_spawn=False, x=math.nan, y=0.0),
                  "yaw": ResetRobot.Request(use_spawn=False, x=0.0, y=0.0, yaw=math.inf),
                  "off the terrain": ResetRobot.Request(use_spawn=False, x=1e9, y=0.0)}
    for words, req in bad_resets.items():
        res = probe.call(ResetRobot, "/sim/reset", req)
        assert not res.success and ("finite" in res.message or words in res.message), res.message
    bad_terrains = {"unknown terrain": SetTerrain.Request(name="moon", difficulty=0.5),
                    "difficulty nan": SetTerrain.Request(name="stairs_up", difficulty=math.nan),
                    "difficulty 5": SetTerrain.Request(name="stairs_up", difficulty=5.0),
                    "empty name": SetTerrain.Request(name="", difficulty=0.5)}
    for what, req in bad_terrains.items():
        res = probe.call(SetTerrain, "/sim/set_terrain", req)
        assert not res.success and res.message, what
    assert probe.call(ResetRobot, "/sim/reset", ResetRobot.Request(use_spawn=True)).success
    drv.step(50)
    assert _finite(drv.joints, "position", "velocity", "effort") and _finite(drv.odom, "pose.pose.position.z")
    assert 0.4 < drv.odom[-1].pose.pose.position.z < 0.65  # it works as before: stands after a reset
    out = proc.stop()
    assert "exit code 0" in out, out
    for words in ("rejected /joint_targets", "only position", "clamped to joint limits", "/sim/reset refused",
                  "off the terrain", "/sim/set_terrain refused"):
        assert words in out, f"no message for: {words}\n{out}"


@pytest.mark.parametrize("pkg, exe, args, words", [
    ("anymal_prior_sim", "bridge", ["-p", "terrain:=moon"], "parameter 'terrain'"),
    ("anymal_prior_sim", "bridge", ["-p", "difficulty:=hard"], "parameter 'difficulty'"),
    ("anymal_prior_sim", "bridge", ["-p", "seed:=-3"], "parameter 'seed'"),
    ("anymal_prior_policy", "perception", ["-p", "max_age_s:=-1.0"], "parameter 'max_age_s'"),
    ("anymal_prior_policy", "policy", ["-p", "control:=dance"], "parameter 'control'"),
    ("anymal_prior_policy", "policy", ["-p", "lowlevel_path:=/nonexistent/export"], "/nonexistent/export"),
])
def test_bad_parameters_exit_with_the_key(pkg, exe, args, words):
    proc = Process(pkg, exe, ["--ros-args", *args], unique_domain_id())
    assert proc.wait(30) == 2, proc.output()
    assert words in proc.output() and "Traceback" not in proc.output()


# --- perception ----------------------------------------------------------------------------
def test_perception_fuzz(perception_alone):  # noqa: F811
    probe, proc, pubs, scans, sparse = perception_alone
    t0 = 20.0

    def send(msgs, what):
        """The map first, given a second to land (40 kB in UDP fragments, slow under load), then the rest."""
        if msgs[0][0] == "map":
            pubs["map"].publish(msgs[0][1])
            probe.spin_for(1.0)
            msgs = msgs[1:]
        return _send_and_get(probe, pubs, scans, msgs, what)

    def good(t: float):
        js, od, em = _inputs(t)
        return send([("map", em), ("odom", od), ("js", js)], f"a scan at {t}")

    assert good(t0).valid
    js, od, em = _inputs(t0 + 1)
    od.pose.pose.position.x = math.nan                                               # NaN odometry: ignored
    # the joint state waits for odometry of its time until a newer one is max_age_s ahead
    release = lambda t: ("js", _inputs(t + 0.31)[0])  # noqa: E731
    s = send([("map", em), ("odom", od), ("js", js), release(t0 + 1)],
                      "a scan after NaN odometry")
    assert not s.valid and "odometry" in s.status
    assert good(t0 + 2).valid
    js, od, em = _inputs(t0 + 3)
    od.pose.pose.orientation.w = 0.0                                                 # zero quaternion
    s = send([("map", em), ("odom", od), ("js", js), release(t0 + 3)],
                      "a scan after a zero quaternion")
    assert not s.valid
    js, od, em = _inputs(t0 + 4)
    em.heights = [math.nan] * 10000                                                  # a map of unknown cells only
    s = send([("map", em), ("odom", od), ("js", js)], "a scan on an all-NaN map")
    assert not s.valid and "unknown" in s.status
    js, od, em = _inputs(t0 + 5)
    em.size_x = em.size_y = 0                                                        # empty map
    em.heights = []
    pubs["map"].publish(em)
    probe.spin_for(0.2)
    js.position = [math.inf] + list(js.position[1:])                                 # inf joint position
    s = send([("odom", od), ("js", js)], "a scan from an inf joint")
    assert not s.valid and "joint" in s.status
    js, od, em = _inputs(t0 + 6)
    js.name = list(js.name[:-1]) + [js.name[0]]                                      # duplicate joint name
    s = send([("map", em), ("odom", od), ("js", js)], "a scan with a duplicate name")
    assert not s.valid and "joint" in s.status
    js, od, em = _inputs(t0 + 7)
    js.name, js.position = [f"J{i}" for i in range(20_000)], [0.0] * 20_000           # huge
    s = send([("map", em), ("odom", od), ("js", js)], "a scan from a huge joint state")
    assert not s.valid
    # out-of-order stamps and a burst: every joint state gets its scan, none with a NaN
    n = len(scans)
    _, od, em = _inputs(t0 + 9)
    pubs["map"].publish(em)
    probe.spin_for(1.0)
    pubs["odom"].publish(od)
    stamps = [t0 + 9 - 0.01 * k for k in range(100)]                                  # newest first, then older
    for t in stamps:
        js, _, _ = _inputs(t)
        pubs["js"].publish(js)
    # the subscription keeps the newest 10 of a burst (depth 10); each joint state kept gets its scan
    probe.spin_until(lambda: len(scans) - n >= 10, 20.0, "the scans of a burst of 100 joint states")
    probe.spin_for(0.5)
    print("scans from the burst:", len(scans) - n)
    assert len(scans) - n <= 100
    assert _finite(scans, "heights") and _finite(sparse, "ranges")
    assert good(t0 + 10).valid  # recovered
    assert proc.proc.poll() is None
    out = proc.stop()
    assert "non-finite or zero pose" in out, out


# --- policy --------------------------------------------------------------------------------
@pytest.fixture()
def policy_goal(tiny_exports):
    with _policy(lowlevel_path=str(tiny_exports["lowlevel"]), student_path=str(tiny_exports["student"]),
                 control="goal", max_age_s=0.1, max_goal_distance=10.0) as running:
        yield running


def _pose(x, y, frame="odom") -> PoseStamped:
    g = PoseStamped()
    g.header.frame_id = frame
    g.pose.position.x, g.pose.position.y = float(x), float(y)
    return g


def test_policy_fuzz(policy_goal):
    robot, proc = policy_goal
    assert robot.tick(with_scan=False).mode == M.MODE_STANDING
    robot.send_goal(3.0, 0.0)
    assert robot.tick().mode == M.MODE_WALKING
    n = robot.probe.node
    motion = n.create_publisher(String, "/policy/motion", 10)
    robot.probe.spin_until(lambda: motion.get_subscription_count(), 30.0, "the policy's /policy/motion subscription")

    def still_walking(what: str) -> None:
        s = robot.tick()
        assert s.mode == M.MODE_WALKING and abs(s.goal_distance - 3.0) < 1e-3, (what, s.status)
        assert np.isfinite(robot.target.position).all(), what

    # commands that are refused and leave the goal as it was
    for what, send in [
        ("cmd_vel NaN", lambda: robot.cmd.publish(Twist())),  # replaced below with NaN
        ("goal inf", lambda: robot.goal.publish(_pose(math.inf, 0.0))),
        ("goal empty frame", lambda: robot.goal.publish(_pose(1.0, 1.0, ""))),
        ("motion unknown", lambda: motion.publish(String(data="moonwalk"))),
        ("motion empty", lambda: motion.publish(String(data=""))),
    ]:
        if what == "cmd_vel NaN":
            tw = Twist()
            tw.linear.x = math.nan
            send = lambda tw=tw: robot.cmd.publish(tw)  # noqa: E731
        send()
        robot.probe.spin_for(0.2)
        still_walking(what)
    # inputs that drive the safe stop within one tick, and recovery on the next good tick
    def bad_tick(what, words, **kw):
        s = robot.tick(**kw)
        assert s.mode == M.MODE_SAFE_STOP and words in s.status, (what, s.status)
        np.testing.assert_allclose(robot.target.position, R.DEFAULT_Q, err_msg=what)
        still_walking(what)

    bad_tick("duplicate joint", "joint states unusable", names=R.JOINT_NAMES[:11] + (R.JOINT_NAMES[0],))
    bad_tick("huge joint state", "joint states unusable", q=np.zeros(5000), names=[f"J{i}" for i in range(5000)])
    bad_tick("empty joint state", "joint states unusable", q=np.zeros(0), names=[])
    bad_tick("inf joint", "not finite", q=np.where(np.arange(12) == 0, np.inf, R.DEFAULT_Q))
    # perception messages of the wrong size or with NaN
    t = robot.t + 0.02
    sc = FootHeightScan(foot_names=list(R.FOOT_NAMES), points_per_foot=52, heights=[0.0] * 10, valid=True, status="ok")
    sc.header.stamp = stamp(t)
    robot.scan.publish(sc)
    robot.probe.spin_for(0.1)
    bad_tick("foot scan of 10 heights", "10 heights", with_scan=False)
    sp = SparseLidarScan(ranges=[math.nan] * 288, valid=True, status="ok")
    sp.header.stamp = stamp(robot.t + 0.02)
    robot.sparse.publish(sp)
    robot.probe.spin_for(0.1)
    s = robot.tick(with_scan=False)
    assert s.mode == M.MODE_SAFE_STOP and "not finite" in s.status, s.status
    # the cone is not paired by stamp (it comes at 10 Hz): the newest counts, so a good one first
    sp = SparseLidarScan(ranges=[10.0] * 288, valid=True, status="ok")
    sp.header.stamp = stamp(robot.t + 0.02)
    robot.sparse.publish(sp)
    robot.probe.spin_for(0.1)
    still_walking("NaN sparse ranges")
    # NaN odometry
    t = robot.t + 0.02
    od = Odometry()
    od.header.stamp, od.header.frame_id, od.child_frame_id = stamp(t), "odom", "base"
    od.pose.pose.position.x, od.pose.pose.orientation.w = math.nan, 1.0
    robot.od.publish(od)
    robot.probe.spin_for(0.1)
    s = robot.tick(with_odom=False)
    assert s.mode == M.MODE_SAFE_STOP and "odometry" in s.status, s.status
    still_walking("NaN odometry")
    # an out-of-order joint state is dropped (no answer), the next in order is answered
    js = JointState(name=list(R.JOINT_NAMES), position=R.DEFAULT_Q.tolist(), velocity=[0.0] * 12)
    js.header.stamp = stamp(robot.t - 1.0)
    n_targets = len(robot.targets)
    robot.js.publish(js)
    robot.probe.spin_for(0.2)
    assert len(robot.targets) == n_targets
    still_walking("out-of-order joint state")
    # a burst of goals: the last one is followed
    for k in range(100):
        robot.goal.publish(_pose(1.0 + 0.01 * k, 0.0))
    robot.probe.spin_for(0.5)
    s = robot.tick()
    assert s.mode == M.MODE_WALKING and abs(s.goal_distance - 1.99) < 1e-3, s.goal_distance
    assert _finite(robot.targets, "position") and _finite(robot.states, "latent_command", "joint_residuals", "goal_distance")
    assert proc.returncode is None
    out = proc.stop()
    for words in ("cmd_vel refused: not finite", "frame ''", "unknown motion", "older than the previous one"):
        assert words in out, f"no message for: {words}\n{out}"
