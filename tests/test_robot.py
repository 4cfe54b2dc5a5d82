"""Joint names, order, mapping by name, and forward kinematics against the MuJoCo model."""

import mujoco
import numpy as np
import pytest

from anymal_prior_sim import robot as R
from anymal_prior_sim.mjcf import build_model
from anymal_prior_sim.terrain import generate


def test_canonical_order_is_urdf_order():
    assert R.JOINT_NAMES == ("LF_HAA", "LF_HFE", "LF_KFE", "RF_HAA", "RF_HFE", "RF_KFE",
                             "LH_HAA", "LH_HFE", "LH_KFE", "RH_HAA", "RH_HFE", "RH_KFE")


@pytest.mark.parametrize("other", [R.ISAAC_GYM_JOINT_NAMES, R.ISAAC_LAB_JOINT_NAMES])
def test_reorder_by_name_round_trips(other):
    values = np.arange(12.0)
    theirs = R.reorder(values, R.JOINT_NAMES, other)
    assert list(theirs) != list(values)  # the orders really differ
    for name, v in zip(other, theirs):
        assert values[R.JOINT_NAMES.index(name)] == v
    np.testing.assert_array_equal(R.reorder(theirs, other, R.JOINT_NAMES), values)


def test_isaac_lab_order_is_by_joint_type():
    assert R.ISAAC_LAB_JOINT_NAMES[:4] == ("LF_HAA", "LH_HAA", "RF_HAA", "RH_HAA")
    assert R.ISAAC_GYM_JOINT_NAMES[3:6] == ("LH_HAA", "LH_HFE", "LH_KFE")


@pytest.mark.parametrize("names, match", [
    (list(R.JOINT_NAMES[:-1]) + ["LF_HAA"], "duplicate"),
    (list(R.JOINT_NAMES[:-1]) + ["XX_KFE"], "unknown"),
    (list(R.JOINT_NAMES[:-1]), "missing|11 values"),
])
def test_reorder_refuses_bad_names(names, match):
    with pytest.raises(ValueError, match=match):
        R.reorder(np.zeros(len(names)), names)


def test_model_joints_limits_and_mass_follow_robot_module():
    m = build_model(generate("flat"))
    assert [m.joint(i).name for i in range(1, m.njnt)] == list(R.JOINT_NAMES)
    assert [m.actuator(i).name for i in range(m.nu)] == list(R.JOINT_NAMES)
    assert abs(m.body_mass.sum() - 51.6) < 1e-6
    for j in R.JOINT_NAMES:
        if j.endswith("HAA"):
            np.testing.assert_allclose(m.joint(j).range, [R.JOINT_LOWER[j], R.JOINT_UPPER[j]])
        assert tuple(m.actuator(j).ctrlrange) == (-R.EFFORT_LIMIT, R.EFFORT_LIMIT)
        assert m.actuator(j).gainprm[0] == 1.0 and not m.actuator(j).biasprm.any()  # a torque motor


def test_actuator_envelope_limits_torque_with_speed():
    act = R.Actuation()
    # at rest the PD is clipped at the effort limit both ways
    tau, demand = act.torque(np.array([1.0, -1.0]), np.zeros(2), np.zeros(2))
    np.testing.assert_allclose(demand, [80.0, -80.0])
    np.testing.assert_allclose(tau, [act.effort_limit, -act.effort_limit])
    # moving at qd, the torque that drives further falls linearly to 0 at the velocity limit ...
    qd = np.array([0.0, 2.5, 5.0, 7.5, 9.0])
    lo, hi = act.torque_bounds(qd)
    np.testing.assert_allclose(hi, [80.0, 80.0, 40.0, 0.0, 0.0])
    # ... while braking against the motion keeps the full effort limit
    np.testing.assert_allclose(lo, [-80.0] * 5)
    assert np.all(act.torque_bounds(-qd)[0] == -hi)


def test_motor_gives_no_drive_torque_past_its_velocity_limit():
    """A knee asked for a far target spins up; whenever it moves faster than the no-load speed the
    motor gives no torque that would speed it up further (base held, other joints on the PD).
    In discrete time a light shank can overshoot the limit within one 5 ms physics step."""
    m = build_model(generate("flat"))
    d = mujoco.MjData(m)
    m.opt.gravity[:] = 0.0
    act = R.Actuation()
    qadr = [m.joint(j).qposadr[0] for j in R.JOINT_NAMES]
    vadr = [m.joint(j).dofadr[0] for j in R.JOINT_NAMES]
    d.qpos[:7] = [0, 0, 3.0, 1, 0, 0, 0]
    d.qpos[qadr] = R.DEFAULT_Q
    target = R.DEFAULT_Q.copy()
    target[2] += 20.0  # LF_KFE
    fast = 0
    for _ in range(400):
        d.qpos[:7], d.qvel[:6] = [0, 0, 3.0, 1, 0, 0, 0], 0.0
        qd = d.qvel[vadr].copy()
        d.ctrl[:], _ = act.torque(target, d.qpos[qadr], qd)
        if qd[2] > R.VELOCITY_LIMIT:
            fast += 1
            assert d.ctrl[2] <= 0.0
        mujoco.mj_step(m, d)
    assert fast > 0  # the case was exercised


def test_spawn_base_height_stands_on_the_highest_ground_under_base_and_feet():
    step = lambda p: np.where(p[..., 0] > 0.2, 0.15, 0.0)  # a 15 cm step ahead of x = 0.2  # noqa: E731
    on_flat, facing_step, facing_away = R.spawn_base_height(step, np.array([[-1.0, 0.0], [0.0, 0.0], [0.0, 0.0]]),
                                                            np.array([0.0, 0.0, np.pi]))
    assert on_flat == pytest.approx(R.DEFAULT_BASE_HEIGHT + R.SPAWN_CLEARANCE)
    assert facing_step == pytest.approx(0.15 + R.DEFAULT_BASE_HEIGHT + R.SPAWN_CLEARANCE)  # front feet (x ~ 0.37) on it
    assert facing_away == pytest.approx(0.15 + R.DEFAULT_BASE_HEIGHT + R.SPAWN_CLEARANCE)  # hind feet, turned
    assert R.spawn_base_height(step, np.array([-0.5, 0.0]), 0.0).shape == (1,)  # one pose
