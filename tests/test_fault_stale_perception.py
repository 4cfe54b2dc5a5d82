"""Found by the fault harness (perception SIGKILLed, goal control): a joint state held for its foot
scan was released once a newer one was more than max_age_s ahead, and answered with the newest
scan there was (one period older than it, so it passed the age check): the policy walked on for
max_age_s on states that old and stopped two periods after its input went stale. A state released
so is now a safe stop, on the first joint state max_age_s newer: within one control period."""

import pathlib

import numpy as np
from anymal_prior_msgs.msg import PolicyState
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from anymal_prior_sim import robot as R
from anymal_prior_sim.ros_msgs import stamp, to_seconds
from test_policy_ros import _policy

ROOT = pathlib.Path(__file__).resolve().parents[1]
SHIPPED, STUDENT = ROOT / "training" / "artifacts" / "lowlevel", ROOT / "training" / "artifacts" / "student_wip"
MAX_AGE = 0.2


def test_a_joint_state_whose_perception_never_comes_stops_one_period_after_it_is_stale():
    # pair_timeout_s long: only the newer joint states may release the held one
    with _policy(lowlevel_path=str(SHIPPED), student_path=str(STUDENT), control="goal", max_age_s=MAX_AGE,
                 pair_timeout_s=10.0) as (robot, _):
        s = robot.tick()
        for _ in range(5):
            if s.mode == PolicyState.MODE_STANDING:
                break
            s = robot.tick()
        robot.send_goal(3.0, 0.0)
        s = robot.tick()
        assert s.mode == PolicyState.MODE_WALKING, s.status
        last_scan = robot.t
        probe, states = robot.probe, robot.states
        answered = lambda t: [m for m in states if abs(to_seconds(m.header.stamp) - t) < 1e-6]  # noqa: E731
        first = last_scan + 0.02
        # joint states and odometry go on, perception has stopped: nothing is answered until the first
        # state without a scan is max_age_s old, i.e. on the joint state at last_scan + max_age_s + one period
        for k in range(1, 12):
            t = last_scan + 0.02 * k
            od = Odometry()
            od.header.stamp, od.header.frame_id, od.child_frame_id = stamp(t), "odom", "base"
            od.pose.pose.position.z, od.pose.pose.orientation.w = 0.55, 1.0
            robot.od.publish(od)
            js = JointState(name=list(R.JOINT_NAMES), position=[float(x) for x in R.DEFAULT_Q], velocity=[0.0] * 12)
            js.header.stamp = stamp(t)
            robot.js.publish(js)
            if t - first < MAX_AGE - 1e-6:
                probe.spin_for(0.1)
                assert not answered(first), f"answered before its scan was stale, at k={k}: {answered(first)[-1].status}"
        probe.spin_until(lambda: answered(first), 5.0, "the answer to the first joint state without a scan")
        stop = answered(first)[-1]
        assert stop.mode == PolicyState.MODE_SAFE_STOP and "no perception" in stop.status, stop.status
        targets = lambda: [m for m in robot.targets if abs(to_seconds(m.header.stamp) - first) < 1e-6]  # noqa: E731
        probe.spin_until(targets, 5.0, "the joint targets of that answer")  # its own topic: it may come after the state
        assert np.allclose(targets()[-1].position, R.DEFAULT_Q)
