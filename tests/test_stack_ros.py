"""The stack as users run it: bridge, perception and policy as separate processes (resolved through
the ament index), goals on /goal_pose, every topic recorded; and the recorded run replayed through
a fresh policy node."""

import json
import math
import pathlib
import subprocess

import numpy as np
import pytest
from anymal_prior_msgs.msg import PolicyState
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rosbags.rosbag2 import Reader
from sensor_msgs.msg import JointState

from anymal_prior_sim import robot as R
from anymal_prior_sim.ros_msgs import to_seconds
from ros_helpers import Probe, Process, bridge_args, ros2_run_path, ros_env, unique_domain_id

DISCOVERY = 30.0
SHIPPED = pathlib.Path(__file__).resolve().parents[1] / "training" / "artifacts" / "lowlevel"


def _yaw(o: Odometry) -> float:
    q = o.pose.pose.orientation
    return float(R.yaw_from_quat_wxyz(np.array([q.w, q.x, q.y, q.z])))


def _goal(x: float, y: float) -> PoseStamped:
    g = PoseStamped()
    g.header.frame_id = "odom"
    g.pose.position.x, g.pose.position.y = float(x), float(y)
    return g


def _sim_time(odom: list) -> float:
    return to_seconds(odom[-1].header.stamp) if odom else -1.0


@pytest.fixture()
def stack(request):
    """bridge (lockstep, flat) + perception + policy; the probe only watches and sends goals."""
    lowlevel, extra = request.param
    domain = unique_domain_id()
    bridge = Process("anymal_prior_sim", "bridge", bridge_args(mode="lockstep", terrain="flat", lidar_azimuth_resolution_deg=1.0),
                     domain)
    perception = Process("anymal_prior_policy", "perception", [], domain)
    policy = Process("anymal_prior_policy", "policy", bridge_args(lowlevel_path=str(lowlevel), control="motion",
                                                                  use_sim_time=True, **extra), domain)
    probe = Probe(domain)
    try:
        odom = probe.collect(Odometry, "/odom")
        states = probe.collect(PolicyState, "/policy/state")
        goal = probe.node.create_publisher(PoseStamped, "/goal_pose", 10)
        probe.spin_until(lambda: goal.get_subscription_count() and len(states) > 5, DISCOVERY,
                         "the policy node driving the lock-step bridge")
        yield probe, odom, states, goal, domain
    finally:
        probe.close()
        print(policy.stop(), perception.stop(), bridge.stop())


def shipped_prior_walks() -> tuple[bool, str]:
    """Whether the shipped prior's committed evaluation (eval_lowlevel, propagated latents, as the
    node forms them) walks forward and turns left at all: the walk-to-a-goal test needs both."""
    path = SHIPPED / "eval" / "metrics.json"
    if not path.is_file():
        return False, f"no evaluation at {path}"
    rows = json.loads(path.read_text())["motions"].values()
    ok = [r for r in rows if not r["propagated"]["fell"]]
    fwd = max((r["propagated"]["twist"][0] for r in ok if r["kind"] == "forward" and r["gait"] == "walk"), default=0.0)
    left = max((r["propagated"]["twist"][2] for r in ok if r["kind"] == "turn"), default=0.0)
    return fwd >= 0.25 and left >= 0.3, (f"the shipped prior's evaluation: forward walk {fwd:.2f} m/s, "
                                         f"turning {left:.2f} rad/s (the test needs >= 0.25 and >= 0.3)")


@pytest.fixture()
def capable_prior():
    walks, why = shipped_prior_walks()
    if not walks:
        pytest.skip(why)


@pytest.mark.parametrize("stack", [(SHIPPED, {})], indirect=True, ids=["shipped_prior"])
def test_three_processes_walk_to_a_goal_and_follow_a_replaced_one(capable_prior, stack):
    probe, odom, states, goal, _ = stack
    probe.spin_until(lambda: _sim_time(odom) > 2.0, 60.0, "2 s of simulated standing")
    assert states[-1].mode == PolicyState.MODE_STANDING, states[-1].status
    start = odom[-1].pose.pose.position
    goal.publish(_goal(start.x + 3.0, start.y))
    t0 = _sim_time(odom)
    probe.spin_until(lambda: _sim_time(odom) > t0 + 8.0, 240.0, "8 s of simulated walking")
    p = odom[-1].pose.pose.position
    assert p.z > 0.35, "the robot fell"
    assert p.x - start.x > 0.8, f"moved {p.x - start.x:.2f} m toward a goal 3 m ahead in 8 s"
    assert any(s.mode == PolicyState.MODE_WALKING for s in states)
    # a new goal to the left replaces the old one: the robot turns toward it
    yaw0 = _yaw(odom[-1])
    goal.publish(_goal(p.x, p.y + 3.0))
    t1 = _sim_time(odom)
    probe.spin_until(lambda: _sim_time(odom) > t1 + 4.0, 240.0, "4 s of simulated turning")
    turned = (_yaw(odom[-1]) - yaw0 + math.pi) % (2 * math.pi) - math.pi
    assert turned > 0.5, f"turned {turned:.2f} rad toward a goal 90 deg to the left in 4 s"
    assert odom[-1].pose.pose.position.z > 0.35


def test_a_lockstep_run_replays_through_a_fresh_policy_node(tiny_exports, tmp_path):
    domain = unique_domain_id()
    bag = tmp_path / "run"
    rec = Process("anymal_prior_sim", "record_bag", [str(bag), "--until-gone", "--discovery-timeout", "30"], domain)
    bridge = Process("anymal_prior_sim", "bridge", bridge_args(mode="lockstep", terrain="flat", lidar_enabled=False,
                                                               elevation_map_enabled=False), domain)
    # on the bridge's clock, as a user runs it: the watchdog then measures silence in simulated time
    # and never fires while the lock-step bridge waits on a slow machine (on wall time it did, and the
    # safe stop it published was not in the bag)
    node_args = bridge_args(lowlevel_path=str(tiny_exports["lowlevel"]), control="motion", use_sim_time=True)
    probe = Probe(domain)
    policy = None
    try:
        odom = probe.collect(Odometry, "/odom")
        # the recorder on the bridge's topics first: a /joint_states subscriber joining mid-run makes
        # the lock-step bridge republish its state, which the recorder might see and the policy not
        probe.spin_until(lambda: probe.node.count_subscribers("/joint_states") >= 1 and
                         probe.node.count_subscribers("/odom") >= 2, DISCOVERY, "the recorder")
        policy = Process("anymal_prior_policy", "policy", node_args, domain)
        # the recorder subscribes the policy's topics once it discovers them, seconds into the run on a
        # loaded machine (its bag then starts mid-run: the replay still feeds every recorded input from
        # the first, so the fresh node ticks through the same states). Count 2 s of simulation from then on.
        probe.spin_until(lambda: probe.node.count_subscribers("/policy/state") >= 1 and
                         probe.node.count_subscribers("/joint_targets") >= 2, DISCOVERY,
                         "the recorder on the policy's topics")
        t1 = _sim_time(odom)
        probe.spin_until(lambda: _sim_time(odom) > t1 + 2.0, 60.0, "2 s of simulation")
    finally:
        probe.close()
        print(policy.stop() if policy else "", bridge.stop())
    assert rec.wait(60) == 0, rec.output()
    with Reader(bag) as r:
        counts = {c.topic: c.msgcount for c in r.connections}
    assert counts["/joint_targets"] > 50, counts
    out = subprocess.run([ros2_run_path("anymal_prior_policy", "replay_policy"), str(bag), "--tolerance", "1e-5", "--",
                          *node_args], env=ros_env(unique_domain_id()), capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "largest difference" in out.stdout
    compared = int(out.stdout.split("compared ")[1].split(" ")[0])
    assert compared >= counts["/joint_targets"] - 2, out.stdout


def test_replay_refuses_a_bag_that_is_not_one(tmp_path):
    (tmp_path / "nobag").mkdir()
    out = subprocess.run([ros2_run_path("anymal_prior_policy", "replay_policy"), str(tmp_path / "nobag")],
                         env=ros_env(unique_domain_id()), capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "nobag: no metadata.yaml" in out.stderr, out.stderr


def test_replay_puts_each_odometry_before_its_joint_state():
    """The recorder may record an odometry after the next joint state (its own delivery order); the
    replay moves it back, so the node pairs it as the live node did. Nothing else moves."""
    from geometry_msgs.msg import Twist

    from anymal_prior_policy.replay import paired_first
    from anymal_prior_sim.ros_msgs import stamp

    def msg(kind, t):
        m = kind()
        m.header.stamp = stamp(t)
        return m

    recorded = [("/joint_states", msg(JointState, 0.42)), ("/odom", msg(Odometry, 0.42)),
                ("/joint_states", msg(JointState, 0.44)), ("/cmd_vel", Twist()), ("/joint_states", msg(JointState, 0.46)),
                ("/odom", msg(Odometry, 0.44)), ("/odom", msg(Odometry, 0.46))]
    order = [(topic, round(to_seconds(m.header.stamp), 2) if hasattr(m, "header") else None) for topic, m in paired_first(recorded)]
    assert order == [("/odom", 0.42), ("/joint_states", 0.42), ("/odom", 0.44), ("/joint_states", 0.44), ("/cmd_vel", None),
                     ("/odom", 0.46), ("/joint_states", 0.46)]
