"""The shipped student in goal control stands still at its goal and walks on to the next one
(issue 26: "the robot stands still at the goal ... and walks on when a new goal comes").

ROS-free: the simulator on flat ground, the policy core in goal control with the shipped student
export (``training/artifacts/student_wip``) and the shipped prior, perception as the nodes give it on
flat ground (the foot scan of the terrain's heights, the sparse cone reduced from the simulated
VLP-16 cloud at the bridge's 10 Hz and held between clouds). A goal 3 m ahead; once the core reports
it reached (``reach_distance`` 0.3 m held ``reach_dwell_s`` 0.5 s) the core plays the prior's quiet
stance, and the robot must stay put for 5 s; then a goal 3 m away in another direction.

The bounds come from 13 runs of this protocol with the student of iteration 2100 (yaw and second
goal's direction drawn per seed, seeds 0-12; s22b's 4950 and the shipped 18250 of run s29s walk seeds
0-5 without a fall, s22a's 4950 fell in seed 1: tests/benchmarks/stand_still.py): goal 1 reached in 2.84-2.98 s, goal 2 in 2.96-6.62 s; while at the goal the base moved
0.034-0.055 m at most from where the goal was reported reached, at a mean planar speed of
0.011-0.043 m/s, and never fell (a one-off probe; this test runs seeds 0-2). With the core's reach
test off (the student kept steering toward the goal it stands on, seeds 0-5), the base kept moving
at 0.11-0.15 m/s and went 0.18-0.27 m from where it first came within 0.3 m of the goal: the 0.10 m
bound tells the core's stance from the student's own hover.
"""

from __future__ import annotations

import math
import pathlib
from dataclasses import dataclass, field

import numpy as np
import pytest

from anymal_prior_policy.foot_scan import RingPattern, foot_scan
from anymal_prior_policy.policy_core import CoreParams, Extero, Joints, Mode, Odom, PolicyCore
from anymal_prior_policy.runtime import LowLevel, Student
from anymal_prior_policy.sparse_lidar import SparseCone
from anymal_prior_sim import robot as R
from anymal_prior_sim.params import load_ros_params
from anymal_prior_sim.simulator import SimConfig, Simulator

ROOT = pathlib.Path(__file__).resolve().parents[1]
SHIPPED, STUDENT = ROOT / "training" / "artifacts" / "lowlevel", ROOT / "training" / "artifacts" / "student_wip"
POLICY_YAML = ROOT / "src" / "anymal_prior_policy" / "config" / "policy.yaml"
MIN_BASE_HEIGHT, MAX_TILT = 0.25, 0.7  # the training environment's fall rule (training/configs/highlevel.yaml)
GOAL_M, HOLD_S, LIMIT_S = 3.0, 5.0, 10.0
MAX_DRIFT_M, MAX_MEAN_SPEED = 0.10, 0.08  # at the goal; measured at most 0.055 m and 0.043 m/s (docstring)
LIDAR_EVERY = 5  # control periods per cloud: the bridge's lidar_rate_hz 10 at 50 Hz


@dataclass
class Run:
    """What one run measured; times in seconds from the goal's arrival, None if not reached."""

    goal1_s: float | None = None
    goal2_s: float | None = None
    drift_m: float = math.nan        # largest distance from where goal 1 was reported reached, while holding
    mean_speed: float = math.nan     # mean planar base speed while holding [m/s]
    fell: str = ""
    hold_modes: set = field(default_factory=set)
    walk_on_motion: str = ""         # what acted on the tick after goal 2 came


def fallen(sim: Simulator) -> bool:
    b = sim.base_state()
    ground = float(sim.terrain.height_at(b.position[None, :2])[0])
    return b.position[2] - ground < MIN_BASE_HEIGHT or R.quat_wxyz_to_matrix(b.quat_wxyz)[2, 2] < math.sqrt(1 - MAX_TILT ** 2)


def goal_then_hold_then_goal(ll: LowLevel, seed: int) -> Run:
    """Goal 1 ahead, hold HOLD_S once reached, goal 2 in a seeded direction (see the docstring)."""
    rng = np.random.default_rng(seed)
    yaw0, goal2_dir = rng.uniform(-np.pi, np.pi, size=2)
    pattern, cone = RingPattern(), SparseCone()
    student = Student(STUDENT, ll, 4 * pattern.points_per_foot, cone.size)
    p = load_ros_params(POLICY_YAML, "anymal_prior_policy")
    core = PolicyCore(ll, CoreParams(control="goal", reach_distance=p["reach_distance"], reach_dwell_s=p["reach_dwell_s"],
                                     velocity_command=p["velocity_command"], stop_damping=p["stop_damping"]), student)
    sim = Simulator(SimConfig(terrain="flat", seed=seed))
    sim.reset(xy=(0.0, 0.0), yaw=float(yaw0))
    out, phase, since = Run(), "settle", 0.0
    sparse, held_at, speeds, goal = None, None, [], None
    for k in range(int(round((1.0 + 2 * LIMIT_S + HOLD_S) / R.Timing().control_dt))):
        q, qd, _ = sim.joint_state()
        b, t = sim.base_state(), sim.time
        joints, odom = Joints(t, q, qd), Odom(t, b.position, b.quat_wxyz, b.lin_vel_body, b.ang_vel_body)
        if k % LIDAR_EVERY == 0:  # the cloud's ranges, stamped with it, held until the next cloud
            sparse = Extero(t, cone.reduce(sim.lidar_scan()[0]))
        feet = R.foot_positions_world(b.position, b.quat_wxyz, q)
        scan = Extero(t, foot_scan(sim.terrain.height_at, pattern, feet, R.yaw_from_quat_wxyz(b.quat_wxyz))[0].ravel())
        if phase == "settle" and t >= 1.0:
            goal = b.position[:2] + GOAL_M * np.array([np.cos(yaw0), np.sin(yaw0)])
            assert core.set_goal(goal, odom) == ""
            phase, since = "goal1", t
        elif phase == "hold" and t - since >= HOLD_S:
            out.mean_speed = float(np.mean(speeds))
            goal = b.position[:2] + GOAL_M * np.array([np.cos(goal2_dir), np.sin(goal2_dir)])
            assert core.set_goal(goal, odom) == ""
            phase, since = "goal2", t
        r = core.tick(joints, odom, scan, sparse)
        if phase == "goal1" and r.mode == Mode.GOAL_REACHED:
            out.goal1_s, phase, since, held_at, out.drift_m = t - since, "hold", t, b.position[:2].copy(), 0.0
        elif phase == "hold":
            out.hold_modes.add(r.mode)
            out.drift_m = max(out.drift_m, float(np.hypot(*(b.position[:2] - held_at))))
            speeds.append(float(np.hypot(*b.lin_vel_body[:2])))
        elif phase == "goal2":
            out.walk_on_motion = out.walk_on_motion or r.motion
            if r.mode == Mode.GOAL_REACHED:
                out.goal2_s = t - since
                return out
        if phase.startswith("goal") and t - since > LIMIT_S:
            return out
        sim.set_joint_targets(r.q_target)
        sim.step_control()
        if fallen(sim):
            out.fell = f"{phase} +{sim.time - since:.2f} s"
            return out
    return out


@pytest.fixture(scope="module")
def lowlevel() -> LowLevel:
    return LowLevel(SHIPPED)


@pytest.mark.parametrize("seed", [0, 1, 2])  # seed 1: the largest mean speed at the goal of the 13, goal 2 behind
def test_the_student_stands_still_at_its_goal_and_walks_on_to_the_next(lowlevel, seed):
    run = goal_then_hold_then_goal(lowlevel, seed)
    assert not run.fell, f"fell in {run.fell}"
    assert run.goal1_s is not None, "goal 1 not reached"
    assert run.hold_modes == {Mode.GOAL_REACHED}, run.hold_modes
    assert run.drift_m < MAX_DRIFT_M, f"drifted {run.drift_m:.3f} m while at the goal"
    assert run.mean_speed < MAX_MEAN_SPEED, f"{run.mean_speed:.3f} m/s while at the goal"
    assert run.walk_on_motion == "student"  # the new goal goes back to the student at once
    assert run.goal2_s is not None, "goal 2 not reached"
