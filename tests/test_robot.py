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
        assert tuple(m.actuator(j).forcerange) == (-R.EFFORT_LIMIT, R.EFFORT_LIMIT)


def test_forward_kinematics_matches_mujoco():
    m = build_model(generate("flat"))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = R.DEFAULT_Q + rng.normal(0, 0.4, 12)
        d.qpos[:3] = rng.normal(0, 1, 3)
        quat = rng.normal(size=4)
        d.qpos[3:7] = quat / np.linalg.norm(quat)
        for k, j in enumerate(R.JOINT_NAMES):
            d.qpos[m.joint(j).qposadr[0]] = q[k]
        mujoco.mj_kinematics(m, d)
        sim = np.array([d.site(f).xpos for f in R.FOOT_NAMES])
        np.testing.assert_allclose(R.foot_positions_world(d.qpos[:3], d.qpos[3:7], q), sim, atol=1e-12)


def test_legs_mirror():
    feet = R.foot_positions_base(R.DEFAULT_Q)
    lf, rf, lh, rh = feet
    np.testing.assert_allclose(rf, lf * [1, -1, 1], atol=1e-12)
    np.testing.assert_allclose(lh, lf * [-1, 1, 1], atol=1e-12)
    np.testing.assert_allclose(rh, lf * [-1, -1, 1], atol=1e-12)
