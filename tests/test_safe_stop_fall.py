"""Found by the fault harness: a safe stop mid-gait (policy killed: the bridge's stance; inputs
delayed: the policy's) made the robot fall on flat ground. The walk's momentum rocked the robot,
snapped to the default stance, over its planted feet until it rolled over: the PD's own kd (2 N m
s/rad) barely damps it. The stop's target (``commands.stop_target``) now damps the joints through
the position target (``stop_damping``, 5 N m s/rad in the nodes' parameter files).

ROS-free: the simulator walks the shipped prior through the policy core toward a goal 5 m ahead on
flat ground, the odometry goes stale (0.5 s old) at seeded moments of the walk, and the core's safe stop holds
the robot for 2.5 s. With ``stop_damping`` 0 (the snap to the plain default stance) some of these
stops fall (1 of these 40 with the simulator's earlier spawn, none with today's, 2 cm higher) and
the base rocks further; with the shipped value it rocks less.

Falls are rare either way (the simulator's sweep: 22 of 240 stops undamped, 5 of 240 damped), so 40
stops cannot tell the rules apart by falls alone without luck; the test asserts the rocking, a
continuous measure: the median over the stops of the base's peak tilt after the stop (measured:
0.127 rad undamped, 0.101 damped; with the earlier spawn 0.117 and 0.081), and at most one fall."""

from __future__ import annotations

import math
import pathlib

import numpy as np
import pytest

from anymal_prior_policy.policy_core import CoreParams, Joints, Mode, Odom, PolicyCore
from anymal_prior_policy.runtime import LowLevel
from anymal_prior_sim import robot as R
from anymal_prior_sim.params import load_ros_params
from anymal_prior_sim.simulator import SimConfig, Simulator

ROOT = pathlib.Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "training" / "artifacts" / "lowlevel"
POLICY_YAML = ROOT / "src" / "anymal_prior_policy" / "config" / "policy.yaml"
BRIDGE_YAML = ROOT / "src" / "anymal_prior_sim" / "config" / "bridge.yaml"
MIN_BASE_HEIGHT, MAX_TILT = 0.25, 0.7  # the fault harness's fall rule (training/configs/highlevel.yaml)
MAX_MEDIAN_TILT = 0.115  # [rad] between the two rules' medians (0.127 undamped, 0.101 damped)
STOPS = 1.0 + np.random.default_rng(1).uniform(1.5, 4.0, size=40)  # [s] of walking before each stop
HOLD_S = 2.5


def fallen(sim: Simulator) -> bool:
    b = sim.base_state()
    ground = float(sim.terrain.height_at(b.position[None, :2])[0])
    return b.position[2] - ground < MIN_BASE_HEIGHT or R.quat_wxyz_to_matrix(b.quat_wxyz)[2, 2] < math.sqrt(1 - MAX_TILT ** 2)


def tilt(sim: Simulator) -> float:
    return math.acos(min(1.0, float(R.quat_wxyz_to_matrix(sim.base_state().quat_wxyz)[2, 2])))


def stop_mid_gait(ll: LowLevel, walk_s: float, damping: float) -> tuple[str, float]:
    """('' if the robot stood through the stop, else when it fell; the base's peak tilt [rad] after the stop)."""
    sim = Simulator(SimConfig(terrain="flat", seed=0, lidar_caster="mujoco"))
    core = PolicyCore(ll, CoreParams(control="motion", stop_damping=damping))
    dt = R.Timing().control_dt
    spawn = sim.base_state().position.copy()
    peak = 0.0
    for k in range(int(round((1.0 + walk_s + HOLD_S) / dt))):
        q, qd, _ = sim.joint_state()
        b = sim.base_state()
        joints = Joints(sim.time, q, qd)
        # walking; from then on the odometry is stamped 0.5 s before the joint state: stale, a stop each tick
        stale = 0.0 if sim.time < 1.0 + walk_s - 1e-9 else 0.5
        odom = Odom(sim.time - stale, b.position, b.quat_wxyz, b.lin_vel_body, b.ang_vel_body)
        if k == 50:
            assert core.set_goal(spawn[:2] + np.array([5.0, 0.0]), odom) == ""
        r = core.tick(joints, odom)
        if stale:
            assert r.mode == Mode.SAFE_STOP, r.status
        sim.set_joint_targets(r.q_target)
        sim.step_control()
        if stale:
            peak = max(peak, tilt(sim))
        if fallen(sim):
            return f"fell {sim.time - 1.0 - walk_s:+.2f} s after the stop", peak
    assert np.hypot(*(sim.base_state().position[:2] - spawn[:2])) > 0.5, "the prior did not walk"
    return "", peak


@pytest.fixture(scope="module")
def lowlevel() -> LowLevel:
    return LowLevel(SHIPPED)


def test_the_shipped_stop_damping_is_the_same_in_both_nodes():
    policy = load_ros_params(POLICY_YAML, "anymal_prior_policy")["stop_damping"]
    assert policy > 0 and policy == load_ros_params(BRIDGE_YAML, "anymal_prior_sim_bridge")["stop_damping"]


def test_a_safe_stop_mid_gait_on_flat_ground_does_not_fall(lowlevel):
    damping = float(load_ros_params(POLICY_YAML, "anymal_prior_policy")["stop_damping"])
    outcomes = {f"{s:.2f} s": stop_mid_gait(lowlevel, s, damping) for s in STOPS}
    falls = {k: why for k, (why, _) in outcomes.items() if why}
    median = float(np.median([peak for _, peak in outcomes.values()]))
    assert len(falls) <= 1, f"{len(falls)} of {len(STOPS)} stops fell: {falls}"
    assert median < MAX_MEDIAN_TILT, f"median peak tilt after the stop {median:.3f} rad (at most {MAX_MEDIAN_TILT})"
