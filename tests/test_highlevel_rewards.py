"""The high-level teacher's reward terms against the paper's equations, and its tables as configured."""

import numpy as np
import pytest
import yaml

from anymal_prior_sim import robot as R
from anymal_prior_training import config as cfgmod
from anymal_prior_training.envs import rewards as RW


def _state(n=4, lin_vel=None, ang_vel=None, joint_pos=None, gravity=None, goal=None, time_left=None,
           v_cmd=0.8, residual=None, terminated=None) -> RW.StepData:
    z3, z12 = np.zeros((n, 3)), np.zeros((n, 12))
    task = RW.TaskData(goal=np.zeros((n, 2)) if goal is None else np.asarray(goal, float),
                       time_left=np.full(n, 5.0) if time_left is None else np.asarray(time_left, float),
                       velocity_command=np.full(n, v_cmd), residual=z12.copy() if residual is None else residual,
                       terminated=np.zeros(n, bool) if terminated is None else np.asarray(terminated))
    return RW.StepData(lin_vel=z3.copy() if lin_vel is None else np.asarray(lin_vel, float),
                       ang_vel=z3.copy() if ang_vel is None else np.asarray(ang_vel, float),
                       gravity=np.tile([0, 0, -1.0], (n, 1)) if gravity is None else np.asarray(gravity, float),
                       joint_pos=np.tile(R.DEFAULT_Q, (n, 1)) if joint_pos is None else joint_pos,
                       joint_acc=z12.copy(), torque=z12.copy(), action=z12.copy(), last_action=z12.copy(),
                       foot_vel=np.zeros((n, 4, 3)), last_foot_vel=np.zeros((n, 4, 3)), foot_force=np.zeros((n, 4)),
                       thigh_contact=np.zeros((n, 4), bool), shank_contact=np.zeros((n, 4), bool), ref={},
                       effort_limit=80.0, task=task)


def test_reach_pays_in_the_last_t_r_seconds_within_2_m():
    # goal at 0, 1, 1.9, 2.5 m; all in the reward window except the last env's time
    s = _state(goal=[[0, 0], [1.0, 0], [0, 1.9], [2.5, 0]], time_left=[0.5, 0.5, 0.99, 0.5])
    r = RW.position_tracking(s, reach_time=1.0, radius=2.0)
    np.testing.assert_allclose(r, [1.0, 0.5, 1.0 - 1.9 / 2, 0.0])
    early = _state(goal=[[0, 0]] * 4, time_left=[1.5, 1.0, 3.0, 0.2])
    np.testing.assert_allclose(RW.position_tracking(early, reach_time=1.0), [0, 0, 0, 1.0])
    # over the window's T_r seconds at the goal it sums to 1 (x dt): the 1 / T_r normalisation
    assert RW.position_tracking(_state(goal=[[0, 0]] * 4, time_left=[0.1] * 4), reach_time=2.0)[0] * 2.0 == pytest.approx(1.0)


def test_heading_velocity_is_speed_toward_the_goal_capped_by_v_cmd():
    v = [[1.0, 0, 0], [0.3, 0, 0], [0, 0.5, 0], [1.0, 0, 0]]
    s = _state(lin_vel=v, goal=[[3.0, 0], [3.0, 0], [3.0, 0], [0.1, 0]], v_cmd=0.8)
    # capped at v_cmd; below it the speed itself; sideways to the goal 0; within 0.15 m of it 0
    np.testing.assert_allclose(RW.heading_velocity(s), [0.8, 0.3, 0.0, 0.0])
    away = _state(lin_vel=[[-0.5, 0, 0]] * 4, goal=[[2.0, 0]] * 4)
    assert RW.heading_velocity(away)[0] == pytest.approx(-0.5)  # walking away costs
    far = _state(lin_vel=[[0.5, 0, 0]] * 4, goal=[[40.0, 0]] * 4)
    assert RW.heading_velocity(far)[0] == pytest.approx(0.5)  # a unit direction: no growth with distance


def test_heading_velocity_as_the_paper_writes_it_grows_with_the_distance():
    s = _state(lin_vel=[[0.2, 0, 0], [0.2, 0, 0], [1.0, 0, 0], [1.0, 0, 0]], goal=[[5.0, 0], [0.5, 0], [0.5, 0], [0.1, 0]],
               v_cmd=0.8)
    # <v, d>: 5 m away 0.2 m/s already reaches the cap; 0.5 m away it pays 0.1, and 1 m/s 0.5; at the goal 0
    np.testing.assert_allclose(RW.heading_velocity(s, unit_direction=0.0), [0.8, 0.1, 0.5, 0.0])
    np.testing.assert_allclose(RW.heading_velocity(s), [0.2, 0.2, 0.8, 0.0])  # the unit direction: the default


def test_overspeed_charges_the_planar_speed_above_v_cmd_only():
    s = _state(lin_vel=[[1.8, 0, 0.3], [0.5, 0, 0], [0, -1.0, 0], [0.6, 0.8, 0]], goal=[[3.0, 0]] * 4, v_cmd=0.5)
    np.testing.assert_allclose(RW.overspeed(s), [1.3**2, 0.0, 0.5**2, 0.5**2])  # vertical speed does not count


def test_residual_stand_and_termination_terms():
    res = np.zeros((4, 12))
    res[0] = 0.1
    assert RW.joint_residual(_state(residual=res))[0] == pytest.approx(12 * 0.01)
    moving = _state(lin_vel=[[1.0, 0, 0]] * 4, ang_vel=[[0, 0, 2.0]] * 4, goal=[[0.05, 0], [1.0, 0], [0, 0], [0.2, 0]])
    np.testing.assert_allclose(RW.stand_still(moving), [2.5 + 4.0, 0.0, 2.5 + 4.0, 0.0])  # only at the goal
    q = np.tile(R.DEFAULT_Q, (4, 1))
    q[:, 0] += 0.5
    g = np.tile([0.2, 0.0, -np.sqrt(1 - 0.04)], (4, 1))
    posed = _state(joint_pos=q, gravity=g, goal=[[0, 0], [1.0, 0], [0, 0], [0, 0]])
    np.testing.assert_allclose(RW.stand_pose(posed), [0.2 * 0.25 + 5 * 0.04, 0.0, 0.2 * 0.25 + 5 * 0.04, 0.2 * 0.25 + 5 * 0.04])
    np.testing.assert_array_equal(RW.termination(_state(terminated=[True, False, False, True])), [1, 0, 0, 1])


def test_task_terms_refuse_an_environment_without_a_task():
    s = _state()
    s.task = None
    with pytest.raises(ValueError, match="rewards.heading_velocity: a task term"):
        RW.heading_velocity(s)


def test_the_configured_tables_are_the_papers():
    cfg = yaml.safe_load((cfgmod.CONFIG_DIR / "highlevel.yaml").read_text())
    main = {k: v["weight"] for k, v in cfg["rewards"].items()}
    assert main == {"position_tracking": 15.0, "heading_velocity": 5.0, "joint_residual": -0.1, "action_rate": -0.005,
                    "collision": -1.0, "stand_still": -1.0, "stand_pose": -1.0, "torque_limits": -0.2,
                    "termination": -200.0, "torques": -2.0e-5, "joint_acc": -7.0e-5, "feet_acc": -1.0e-4,
                    "contact_forces": -0.005}
    assert (cfg["rewards"]["stand_still"]["lin"], cfg["rewards"]["stand_pose"]["tilt"]) == (2.5, 5.0)
    minimal = {k: v["weight"] for k, v in cfg["rewards_minimal"].items()}
    assert minimal == {"position_tracking": 15.0, "heading_velocity": 5.0, "joint_residual": -0.5, "collision": -1.0,
                       "termination": -200.0}
    for table in (cfg["rewards"], cfg["rewards_minimal"]):  # every term and parameter is known to the table
        t = RW.RewardTable(table, dt=0.02, num_envs=4)
        r = t.compute(_state(goal=[[1.0, 0]] * 4, lin_vel=[[0.5, 0, 0]] * 4, terminated=[True, False, False, False]))
        assert r[0] < r[1] and np.isfinite(r).all()  # the termination's -200 x dt
