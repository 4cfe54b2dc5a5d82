"""The policy node through ROS: its inputs checked and paired, bad inputs refused or driving the safe
stop with recovery, exports checked before anything runs, and send_goal."""

import contextlib
import json
import math
import os
import shutil

import numpy as np
import pytest
from anymal_prior_msgs.msg import FootHeightScan, PolicyState, SparseLidarScan
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from anymal_prior_sim import robot as R
from anymal_prior_sim.ros_msgs import stamp, to_seconds
from ros_helpers import Probe, Process, bridge_args, unique_domain_id

DISCOVERY = 30.0
M = PolicyState


class FakeRobot:
    """The probe plays bridge and perception: it sends one joint state (+ odometry, scans) per tick
    and waits for the policy's answer to that stamp."""

    def __init__(self, probe: Probe):
        self.probe, n = probe, probe.node
        self.states = probe.collect(PolicyState, "/policy/state")
        self.targets = probe.collect(JointState, "/joint_targets")
        self.js = n.create_publisher(JointState, "/joint_states", 10)
        self.od = n.create_publisher(Odometry, "/odom", 10)
        self.scan = n.create_publisher(FootHeightScan, "/perception/foot_scan", 10)
        self.sparse = n.create_publisher(SparseLidarScan, "/perception/sparse_lidar", 10)
        self.goal = n.create_publisher(PoseStamped, "/goal_pose", 10)
        self.cmd = n.create_publisher(Twist, "/cmd_vel", 10)
        self.t = 100.0
        probe.spin_until(lambda: self.js.get_subscription_count() and self.od.get_subscription_count()
                         and self.goal.get_subscription_count() and n.count_publishers("/policy/state"),
                         DISCOVERY, "the policy node's subscriptions")

    def tick(self, q=None, with_odom=True, gap=0.0, scan_valid=True, with_scan=True, names=None) -> PolicyState:
        self.t += 0.02 + gap
        t = self.t
        q = R.DEFAULT_Q if q is None else q
        if with_odom:
            od = Odometry()
            od.header.stamp, od.header.frame_id, od.child_frame_id = stamp(t), "odom", "base"
            od.pose.pose.position.z, od.pose.pose.orientation.w = 0.55, 1.0
            self.od.publish(od)
        if with_scan:
            sp = SparseLidarScan(ranges=[10.0] * 288, valid=True, status="ok")
            sp.header.stamp = stamp(t)
            self.sparse.publish(sp)
            s = FootHeightScan(foot_names=list(R.FOOT_NAMES), points_per_foot=52, heights=[0.0] * 208,
                               valid=scan_valid, status="ok" if scan_valid else "no map")
            s.header.stamp = stamp(t)
            self.scan.publish(s)
        js = JointState(name=list(names or R.JOINT_NAMES), position=[float(x) for x in q], velocity=[0.0] * len(q))
        js.header.stamp = stamp(t)
        self.js.publish(js)
        at_t = lambda box: [m for m in box if abs(to_seconds(m.header.stamp) - t) < 1e-6]  # noqa: E731
        self.probe.spin_until(lambda: at_t(self.states) and at_t(self.targets), 10.0,
                              f"the policy's answer to the joint state at {t:.2f}")
        self.target = at_t(self.targets)[-1]
        return at_t(self.states)[-1]

    def send_goal(self, x, y, frame="odom"):
        g = PoseStamped()
        g.header.frame_id = frame
        g.pose.position.x, g.pose.position.y = float(x), float(y)
        self.goal.publish(g)
        self.probe.spin_for(0.2)


@contextlib.contextmanager
def _policy(**params):
    """A policy node started as `ros2 run` does, and a FakeRobot probe on its own domain."""
    domain = unique_domain_id()
    proc = Process("anymal_prior_policy", "policy", bridge_args(**params), domain)
    probe = Probe(domain)
    try:
        yield FakeRobot(probe), proc
    finally:
        probe.close()
        print(proc.stop())


@pytest.fixture()
def goal_node(tiny_exports):
    with _policy(lowlevel_path=str(tiny_exports["lowlevel"]), student_path=str(tiny_exports["student"]),
                 control="goal", max_age_s=0.1, max_goal_distance=10.0) as running:
        yield running


def test_goal_control_bad_inputs_stop_safely_and_recover(goal_node):
    robot, proc = goal_node
    assert robot.tick(with_scan=False).mode == M.MODE_STANDING  # no goal: the prior stands, no perception needed
    robot.send_goal(3.0, 0.0)
    s = robot.tick()
    assert s.mode == M.MODE_WALKING and s.motion == "student" and len(s.latent_command) == 16, s.status
    assert math.isfinite(s.goal_distance) and abs(s.goal_distance - 3.0) < 1e-3
    targets = robot.target
    assert list(targets.name) == list(R.JOINT_NAMES) and np.isfinite(targets.position).all()
    cases = [
        ("NaN joint position", dict(q=np.where(np.arange(12) == 3, np.nan, R.DEFAULT_Q)), "not finite"),
        ("missing joint", dict(q=R.DEFAULT_Q[:11], names=R.JOINT_NAMES[:11]), "joint states unusable"),
        ("odometry lost", dict(with_odom=False, gap=0.3), "max_age_s"),
        ("invalid foot scan", dict(scan_valid=False), "foot scan invalid"),
    ]
    for what, kw, status in cases:
        bad = robot.tick(**kw)
        assert bad.mode == M.MODE_SAFE_STOP and status in bad.status, (what, bad.status)
        np.testing.assert_allclose(robot.target.position, R.DEFAULT_Q, err_msg=what)  # the stance, held by the PD
        good = robot.tick()
        assert good.mode == M.MODE_WALKING, (what, good.status)  # recovered on the next valid tick
    # goals that are refused leave the current one in place
    for x, y, frame in ((float("nan"), 0.0, "odom"), (1.0, 0.0, "map"), (50.0, 0.0, "odom")):
        robot.send_goal(x, y, frame)
        assert abs(robot.tick().goal_distance - 3.0) < 1e-3
    out = proc.output()
    assert "frame 'map'" in out and "beyond max_goal_distance" in out and "not finite" in out
    robot.send_goal(0.0, 2.0, frame="base")  # base frame, placed with the odometry: replaces the goal
    assert abs(robot.tick().goal_distance - 2.0) < 1e-3
    assert proc.returncode is None


@pytest.fixture()
def motion_node(tiny_exports):
    with _policy(lowlevel_path=str(tiny_exports["lowlevel"]), control="motion") as running:
        yield running


def test_motion_control_follows_cmd_vel_and_goals_with_the_prior_alone(motion_node):
    robot, _ = motion_node
    assert robot.tick(with_scan=False).mode == M.MODE_STANDING
    tw = Twist()
    tw.angular.z = 0.6
    robot.cmd.publish(tw)
    robot.probe.spin_for(0.2)
    s = robot.tick(with_scan=False)
    assert s.mode == M.MODE_WALKING and "wz+0.60" in s.motion and s.control == "motion"
    robot.send_goal(0.0, -3.0)  # to the right: the prior turns right
    s = robot.tick(with_scan=False)
    assert "wz-0.60" in s.motion and abs(s.goal_distance - 3.0) < 1e-3


def test_an_export_that_disagrees_stops_the_node_naming_the_field(tiny_exports, tmp_path):
    folder = tmp_path / "ll"
    shutil.copytree(tiny_exports["lowlevel"], folder)
    m = json.loads((folder / "manifest.json").read_text())
    m["actuation"]["kd"] = 5.0
    m["files"]["fld"]["path"] = str(tiny_exports["fld"] / "fld.pt")  # absolute: refused before the gains
    (folder / "manifest.json").write_text(json.dumps(m))
    proc = Process("anymal_prior_policy", "policy", bridge_args(lowlevel_path=str(folder)), unique_domain_id())
    assert proc.wait(60) == 2
    assert "absolute path" in proc.output()
    m["files"]["fld"]["path"] = os.path.relpath(tiny_exports["fld"] / "fld.pt", folder)
    (folder / "manifest.json").write_text(json.dumps(m))
    proc = Process("anymal_prior_policy", "policy", bridge_args(lowlevel_path=str(folder)), unique_domain_id())
    assert proc.wait(60) == 2
    assert "actuation.kd: the policy has 5.0, this runtime 2.0" in proc.output()
    m["actuation"]["kd"] = 2.0
    (folder / "manifest.json").write_text(json.dumps(m))
    proc = Process("anymal_prior_policy", "policy", bridge_args(lowlevel_path=str(folder), control="goal"),
                   unique_domain_id())
    assert proc.wait(60) == 2
    assert "needs a student export" in proc.output()


def test_send_goal_reaches_the_policy_node(motion_node):
    robot, proc = motion_node
    robot.tick(with_scan=False)
    domain = robot.probe.ctx.get_domain_id()
    sender = Process("anymal_prior_policy", "send_goal", ["1.5", "0.5", "--frame", "odom"], domain)
    assert sender.wait(60) == 0, sender.output()
    robot.probe.spin_until(lambda: "goal (1.50, 0.50)" in proc.output(), 10.0, "the goal in the policy's log")
    assert abs(robot.tick(with_scan=False).goal_distance - math.hypot(1.5, 0.5)) < 1e-3
