"""The policy node's ROS-free core: loading with checks, latents formed the documented way, the
state machine, goals and commands."""

import json
import shutil

import numpy as np
import pytest

from anymal_prior_policy.latent import LatentParams
from anymal_prior_policy.manifest import ManifestError
from anymal_prior_policy.policy_core import CoreParams, Extero, Joints, Mode, Odom, PolicyCore, goal_in_base
from anymal_prior_policy.runtime import LowLevel, MotionCommander, Student
from anymal_prior_sim import robot as R
from anymal_prior_sim.commands import stop_target

SCAN, CONE = 208, 288


def _inputs(t, q=None, pos=(0.0, 0.0, 0.55), yaw=0.0):
    q = R.DEFAULT_Q.copy() if q is None else q
    quat = np.array([np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)])
    return Joints(t, q, np.zeros(12)), Odom(t, np.array(pos, float), quat, np.zeros(3), np.zeros(3))


def _extero(t):
    return Extero(t, np.zeros(SCAN)), Extero(t, np.full(CONE, 10.0))


@pytest.fixture()
def lowlevel(tiny_exports):
    return LowLevel(tiny_exports["lowlevel"])


def test_named_motion_latent_starts_encoded_and_advances_by_f_dt(lowlevel):
    mc = MotionCommander(lowlevel)
    k = lowlevel.motion_index(lowlevel.motions[1]["name"])
    mc.select(k)
    start = LatentParams.from_command(np.array(lowlevel.motions[k]["start_latent"]), lowlevel.channels)
    first, second = mc.step(), mc.step()
    np.testing.assert_allclose(first.phase, start.phase)
    np.testing.assert_allclose(second.phase, (start.phase + start.frequency * lowlevel.dt) % 1.0)
    np.testing.assert_allclose(second.frequency, start.frequency)
    mc.select(k)  # the same motion again does not restart it
    np.testing.assert_allclose(mc.latent.phase, (start.phase + 2 * start.frequency * lowlevel.dt) % 1.0)
    with pytest.raises(KeyError, match="unknown motion 'moonwalk'"):
        lowlevel.motion_index("moonwalk")


def test_cmd_vel_picks_the_nearest_library_motion(lowlevel):
    mc = MotionCommander(lowlevel)
    names = [m["name"] for m in lowlevel.motions]
    assert "wz+0.60" in names[mc.nearest(np.array([0.0, 0.0, 0.8]))]
    assert "wz-0.60" in names[mc.nearest(np.array([0.0, 0.0, -0.5]))]
    assert "forward" in names[mc.nearest(np.array([0.5, 0.0, 0.0]))]
    assert mc.nearest(np.zeros(3)) == mc.stand_index and "stand" in names[mc.stand_index]


def test_states_waiting_standing_walking_and_safe_stop_with_recovery(lowlevel):
    core = PolicyCore(lowlevel, CoreParams(control="motion", max_age_s=0.1))
    r = core.tick(None, None)
    assert r.mode == Mode.WAITING_FOR_INPUTS and np.allclose(r.q_target, R.DEFAULT_Q)
    j, o = _inputs(1.0)
    r = core.tick(j, o)
    assert r.mode == Mode.STANDING and np.isfinite(r.q_target).all() and len(r.latent_command) == 4 * lowlevel.channels
    assert core.set_cmd_vel(1.0, np.array([0.0, 0.0, 0.7])) == ""
    j, o = _inputs(1.02)
    r = core.tick(j, o)
    assert r.mode == Mode.WALKING and "wz+0.60" in r.motion
    # NaN in a joint: safe stop at once, default stance, then back when inputs are valid again
    bad = R.DEFAULT_Q.copy()
    bad[4] = np.nan
    j, o = _inputs(1.04, q=bad)
    r = core.tick(j, o)
    assert r.mode == Mode.SAFE_STOP and "not finite" in r.status and np.allclose(r.q_target, R.DEFAULT_Q)
    j, o = _inputs(1.06)
    assert core.tick(j, o).mode == Mode.WALKING
    # stale odometry
    j, _ = _inputs(1.5)
    _, o = _inputs(1.2)
    r = core.tick(j, o)
    assert r.mode == Mode.SAFE_STOP and "max_age_s" in r.status
    # cmd_vel timed out: standing
    j, o = _inputs(1.6)
    assert core.tick(j, o).mode == Mode.STANDING
    assert core.set_cmd_vel(1.6, np.array([np.inf, 0, 0])).startswith("cmd_vel refused")


def test_safe_stop_target_is_damped_by_on_time_joint_velocities_only(lowlevel):
    core = PolicyCore(lowlevel, CoreParams(control="motion", max_age_s=0.1, max_latency_s=0.06, stop_damping=5.0))
    qd = np.linspace(-1.0, 1.0, 12)
    j, _ = _inputs(2.0)
    j.velocity = qd
    _, o = _inputs(1.5)  # stale odometry, the joint state on time: damped by its velocities
    r = core.tick(j, o, now=2.0)
    assert r.mode == Mode.SAFE_STOP and np.allclose(r.q_target, stop_target(qd, 5.0))
    assert not np.allclose(r.q_target, R.DEFAULT_Q)
    j, o = _inputs(2.02)
    j.velocity = qd
    r = core.tick(j, o, now=2.2)  # the joint state itself late: its velocities are old, undamped
    assert r.mode == Mode.SAFE_STOP and "max_latency_s" in r.status and np.allclose(r.q_target, R.DEFAULT_Q)
    assert np.allclose(core.force_stop("watchdog").q_target, R.DEFAULT_Q)  # no joint state: undamped


def test_goals_refused_or_replaced_and_reached_after_the_dwell(lowlevel):
    core = PolicyCore(lowlevel, CoreParams(control="motion", reach_distance=0.3, reach_dwell_s=0.1, max_goal_distance=10.0))
    _, o = _inputs(0.0)
    assert "not finite" in core.set_goal(np.array([np.nan, 1.0]), o)
    assert "beyond max_goal_distance" in core.set_goal(np.array([50.0, 0.0]), o)
    assert core.goal is None
    assert core.set_goal(np.array([3.0, 0.0]), o) == ""
    assert "beyond" in core.set_goal(np.array([30.0, 0.0]), o) and np.allclose(core.goal, [3.0, 0.0])  # kept
    j, o = _inputs(0.02)
    r = core.tick(j, o)
    assert r.mode == Mode.WALKING and r.goal_distance == pytest.approx(3.0) and "forward" in r.motion
    assert core.set_goal(np.array([0.0, 3.0]), o) == ""  # a new goal replaces the old: turn left toward it
    r = core.tick(*_inputs(0.04))
    assert "wz+0.60" in r.motion and r.goal_distance == pytest.approx(3.0)
    core.set_goal(np.array([0.1, 0.0]), o)
    for k in range(10):
        r = core.tick(*_inputs(0.06 + 0.02 * k))
    assert r.mode == Mode.GOAL_REACHED and core.goal is None
    np.testing.assert_allclose(goal_in_base(np.array([1.0, 1.0]), _inputs(0, yaw=np.pi / 2)[1]), [1.0, -1.0], atol=1e-12)


def test_goal_reached_stays_reached_when_the_last_step_would_still_walk(lowlevel):
    # reached 0.45 m short: the twist toward it (0.27 m/s forward) picks a walking motion; the mode
    # must still read goal reached, on that tick and after (the demo waits for it)
    core = PolicyCore(lowlevel, CoreParams(control="motion", reach_distance=0.5, reach_dwell_s=0.0))
    _, o = _inputs(0.0)
    assert core.set_goal(np.array([0.45, 0.0]), o) == ""
    modes = [core.tick(*_inputs(0.02 * (k + 1))).mode for k in range(5)]
    assert modes == [Mode.GOAL_REACHED] * 5, modes


def test_goal_steering_turns_in_place_or_on_an_arc(lowlevel):
    left = np.array([0.0, 3.0])  # a goal 90 deg to the left, in the base frame
    in_place = PolicyCore(lowlevel, CoreParams(control="motion"))._motion_twist(0.0, left)[0]
    arc = PolicyCore(lowlevel, CoreParams(control="motion", goal_turn_speed=0.4))._motion_twist(0.0, left)[0]
    assert in_place[0] == 0.0 and in_place[2] == pytest.approx(1.0)
    assert arc[0] == pytest.approx(0.4) and arc[2] == pytest.approx(1.0)


def test_goal_control_runs_the_student_and_needs_perception(tiny_exports, lowlevel):
    student = Student(tiny_exports["student"], lowlevel, SCAN, CONE)
    core = PolicyCore(lowlevel, CoreParams(control="goal", max_age_s=0.1), student)
    _, o = _inputs(0.0)
    core.set_goal(np.array([5.0, 0.0]), o)
    j, o = _inputs(0.02)
    r = core.tick(j, o)
    assert r.mode == Mode.SAFE_STOP and "waiting for the foot scan" in r.status
    scan, sparse = _extero(0.02)
    r = core.tick(j, o, scan, sparse)
    assert r.mode == Mode.WALKING and r.motion == "student" and np.isfinite(r.q_target).all()
    assert r.residual.shape == (12,) and len(r.latent_command) == 16
    assert np.abs(student.h).sum() > 0  # the belief state advanced ...
    core.set_goal(np.array([0.0, 5.0]), o)
    assert np.abs(student.h).sum() == 0  # ... and a new goal resets it
    scan.valid, scan.status = False, "60% of samples on unknown map cells"
    r = core.tick(*_inputs(0.04), scan, sparse)
    assert r.mode == Mode.SAFE_STOP and "foot scan invalid" in r.status
    with pytest.raises(ValueError, match="needs a student"):
        PolicyCore(lowlevel, CoreParams(control="goal"))


def test_a_student_of_another_prior_is_refused(tiny_exports, lowlevel, tmp_path):
    folder = tmp_path / "student"
    shutil.copytree(tiny_exports["student"], folder)
    m = json.loads((folder / "manifest.json").read_text())
    m["lowlevel"]["fld_sha256"] = "f" * 64
    (folder / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(ManifestError, match=r"lowlevel\.fld_sha256"):
        Student(folder, lowlevel, SCAN, CONE)
    m["lowlevel"]["fld_sha256"] = lowlevel.manifest["files"]["fld"]["sha256"]
    m["observation_size"] = 99
    (folder / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(ManifestError, match="observation_size"):
        Student(folder, lowlevel, SCAN, CONE)


def test_goal_control_stands_on_the_prior_once_reached_and_a_new_goal_goes_to_the_student(tiny_exports, lowlevel):
    # the stand-still at the goal is the core's, not the student's: once reached, the prior's quiet
    # stance plays (the student, left steering, hovers about its goal: tests/test_goal_stand_still.py)
    student = Student(tiny_exports["student"], lowlevel, SCAN, CONE)
    core = PolicyCore(lowlevel, CoreParams(control="goal", reach_distance=0.3, reach_dwell_s=0.03), student)
    _, o = _inputs(0.0)
    assert core.set_goal(np.array([0.1, 0.0]), o) == ""
    results = [core.tick(*_inputs(0.02 * (k + 1)), *_extero(0.02 * (k + 1))) for k in range(6)]
    assert [r.motion for r in results[:2]] == ["student"] * 2 and results[2].mode == Mode.GOAL_REACHED
    stand = lowlevel.motions[MotionCommander(lowlevel).stand_index]["name"]
    for r in results[2:]:
        assert r.mode == Mode.GOAL_REACHED and r.motion == stand and not r.residual.any(), (r.mode, r.motion)
    assert core.goal is None and np.abs(student.h).sum() == 0  # the belief reset at the goal
    assert core.set_goal(np.array([3.0, 0.0]), o) == ""
    r = core.tick(*_inputs(0.14), *_extero(0.14))
    assert r.mode == Mode.WALKING and r.motion == "student"
