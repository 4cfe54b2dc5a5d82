"""Found by the fault harness: with its sensor inputs delayed 50-200 ms on their way (a relay), the
policy acted on states of a robot that had moved on and the prior fell. A joint state older than
``max_latency_s`` against the bridge's /clock when its tick comes now gives a safe stop, and the
next timely one recovers."""

import pathlib

import numpy as np
from anymal_prior_msgs.msg import PolicyState
from rosgraph_msgs.msg import Clock

from anymal_prior_policy.policy_core import CoreParams, Joints, Mode, Odom, PolicyCore
from anymal_prior_policy.runtime import LowLevel
from anymal_prior_sim import robot as R
from anymal_prior_sim.ros_msgs import stamp
from test_policy_ros import _policy

SHIPPED = pathlib.Path(__file__).resolve().parents[1] / "training" / "artifacts" / "lowlevel"


def _inputs(t):
    return Joints(t, R.DEFAULT_Q.copy(), np.zeros(12)), Odom(t, np.array([0.0, 0.0, 0.55]), np.array([1.0, 0, 0, 0]),
                                                            np.zeros(3), np.zeros(3))


def test_core_stops_on_a_late_joint_state_and_recovers():
    core = PolicyCore(LowLevel(SHIPPED), CoreParams(control="motion", max_latency_s=0.06))
    assert core.tick(*_inputs(1.0), now=1.01).mode == Mode.STANDING
    r = core.tick(*_inputs(1.02), now=1.1)
    assert r.mode == Mode.SAFE_STOP and "max_latency_s" in r.status and np.allclose(r.q_target, R.DEFAULT_Q)
    assert core.tick(*_inputs(1.12), now=1.12).mode == Mode.STANDING
    assert core.tick(*_inputs(1.14), now=None).mode == Mode.STANDING  # no clock: no check
    off = PolicyCore(LowLevel(SHIPPED), CoreParams(control="motion"))  # 0: off
    assert off.tick(*_inputs(1.0), now=9.0).mode == Mode.STANDING


def test_node_on_sim_time_stops_on_joint_states_late_against_the_clock():
    with _policy(lowlevel_path=str(SHIPPED), control="motion", use_sim_time=True) as (robot, _):
        clock = robot.probe.node.create_publisher(Clock, "/clock", 10)
        robot.probe.spin_until(lambda: clock.get_subscription_count() > 0, 30.0, "the policy's /clock subscription")

        def tick_at(clock_ahead: float) -> PolicyState:
            clock.publish(Clock(clock=stamp(robot.t + 0.02 + clock_ahead)))
            robot.probe.spin_for(0.1)  # the clock first (another topic: no order between the two)
            return robot.tick()

        s = tick_at(0.0)
        for _ in range(5):
            if s.mode == PolicyState.MODE_STANDING:
                break
            s = tick_at(0.0)
        assert s.mode == PolicyState.MODE_STANDING, s.status
        s = tick_at(0.1)  # this joint state comes 0.1 s after its time
        assert s.mode == PolicyState.MODE_SAFE_STOP and "max_latency_s" in s.status, s.status
        assert np.allclose(robot.target.position, R.DEFAULT_Q)
        assert tick_at(0.0).mode == PolicyState.MODE_STANDING  # on time again: back at once


def test_a_clock_that_stops_and_comes_back_does_not_fire_the_watchdog():
    """Found by the fault harness (`clock_stop`): /clock stopped for 3 s while joint states kept
    coming; when it came back the node's clock jumped and the watchdog ("no joint states for 3 s")
    published a safe stop. Silence now counts on the node's clock and in steady time."""
    with _policy(lowlevel_path=str(SHIPPED), control="motion", use_sim_time=True, watchdog_s=0.3) as (robot, _):
        clock = robot.probe.node.create_publisher(Clock, "/clock", 10)
        robot.probe.spin_until(lambda: clock.get_subscription_count() > 0, 30.0, "the policy's /clock subscription")
        for _ in range(5):
            clock.publish(Clock(clock=stamp(robot.t + 0.02)))
            robot.probe.spin_for(0.05)
            if robot.tick().mode == PolicyState.MODE_STANDING:
                break
        for _ in range(40):  # 0.8 s of joint states, /clock stopped
            robot.tick()
        clock.publish(Clock(clock=stamp(robot.t + 0.02)))  # back, 0.8 s on
        robot.probe.spin_for(0.5)  # the watchdog's timer runs on the node's clock: it fires now if at all
        s = robot.tick()
        stops = [m.status for m in robot.states if "no joint states" in m.status]
        assert not stops and s.mode == PolicyState.MODE_STANDING, (stops, s.status)
