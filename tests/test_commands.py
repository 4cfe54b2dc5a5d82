"""Joint command validation and the timeout rule (ROS-free)."""

import numpy as np
import pytest

from anymal_prior_sim import robot as R
from anymal_prior_sim.commands import CommandError, CommandGate, level_stance, stop_target, validate

NAMES = list(R.JOINT_NAMES)


def test_accepts_any_order_and_maps_by_name():
    names = list(R.ISAAC_LAB_JOINT_NAMES)
    values = np.array([R.DEFAULT_JOINT_POS[n] + 0.01 * k for k, n in enumerate(names)])
    acc = validate(names, values)
    for k, n in enumerate(names):
        assert acc.target[R.JOINT_NAMES.index(n)] == pytest.approx(values[k])


@pytest.mark.parametrize("names, pos, vel, match", [
    (NAMES, list(R.DEFAULT_Q[:-1]), [], "12 names but 11 positions"),
    (NAMES[:-1], list(R.DEFAULT_Q[:-1]), [], "missing"),
    (NAMES[:-1] + ["LF_XXX"], list(R.DEFAULT_Q), [], "unknown"),
    (NAMES[:-1] + ["LF_HAA"], list(R.DEFAULT_Q), [], "duplicate"),
    (NAMES, [np.nan] + list(R.DEFAULT_Q[1:]), [], "non-finite"),
    (NAMES, list(R.DEFAULT_Q[:-1]) + [np.inf], [], "non-finite"),
    (NAMES, list(R.DEFAULT_Q), [0.0] * 12, "only position"),
])
def test_refuses_malformed(names, pos, vel, match):
    with pytest.raises(CommandError, match=match):
        validate(names, pos, vel)


def test_clamps_to_limits_and_says_so():
    pos = R.DEFAULT_Q.copy()
    pos[0] = 2.0
    acc = validate(NAMES, pos)
    assert acc.target[0] == R.JOINT_UPPER["LF_HAA"] and acc.clamped == ["LF_HAA"]


def test_gate_keeps_last_valid_then_times_out():
    gate = CommandGate(timeout=0.5)
    np.testing.assert_array_equal(gate.target(0.0), R.DEFAULT_Q)  # nothing yet: default stance
    good = R.DEFAULT_Q + 0.1
    gate.submit(1.0, NAMES, good)
    with pytest.raises(CommandError):
        gate.submit(1.1, NAMES, [np.nan] * 12)
    np.testing.assert_allclose(gate.target(1.2), good)
    np.testing.assert_array_equal(gate.target(1.6), R.DEFAULT_Q)
    assert (gate.accepted, gate.rejected) == (1, 1)


def test_stop_target_is_the_default_stance_damped_by_the_measured_velocity():
    qd = np.linspace(-2.0, 2.0, 12)
    np.testing.assert_array_equal(stop_target(), R.DEFAULT_Q)
    np.testing.assert_array_equal(stop_target(qd, 0.0), R.DEFAULT_Q)
    np.testing.assert_allclose(stop_target(qd, 5.0), R.DEFAULT_Q - 5.0 / R.Actuation().kp * qd)
    bad = qd.copy()
    bad[3] = np.nan
    np.testing.assert_array_equal(stop_target(bad, 5.0), R.DEFAULT_Q)  # no usable velocity: undamped
    assert (R.LOWER_Q <= stop_target(np.full(12, 1e3), 5.0)).all()     # within the joint limits


def test_gate_stops_with_the_damped_target():
    gate = CommandGate(timeout=0.1, stop_damping=4.0)
    qd = np.full(12, 0.5)
    gate.submit(1.0, NAMES, R.DEFAULT_Q + 0.1)
    np.testing.assert_allclose(gate.target(1.05, qd), R.DEFAULT_Q + 0.1)  # a controller: its target
    np.testing.assert_allclose(gate.target(1.2, qd), stop_target(qd, 4.0))


def _pitched(theta: float) -> np.ndarray:
    """Projected gravity in the base frame of a base pitched nose-down by ``theta``."""
    return np.array([np.sin(theta), 0.0, -np.cos(theta)])


def test_level_stance_turns_the_legs_by_the_bases_pitch_and_roll():
    np.testing.assert_allclose(level_stance(np.array([0.0, 0.0, -1.0])), R.DEFAULT_Q)
    hfe = np.array([n.endswith("_HFE") for n in R.JOINT_NAMES])
    haa = np.array([n.endswith("_HAA") for n in R.JOINT_NAMES])
    np.testing.assert_allclose(level_stance(_pitched(0.2)) - R.DEFAULT_Q, np.where(hfe, -0.2, 0.0), atol=1e-12)
    rolled = np.array([0.0, -np.sin(0.1), -np.cos(0.1)])  # rolled by +0.1 about x
    np.testing.assert_allclose(level_stance(rolled) - R.DEFAULT_Q, np.where(haa, -0.1, 0.0), atol=1e-12)
    for bad in (None, np.array([0.0, 0.0, 1.0]), np.array([np.nan, 0.0, -1.0]), np.zeros(2)):
        np.testing.assert_array_equal(level_stance(bad), R.DEFAULT_Q)  # upside down, non-finite, malformed
    np.testing.assert_allclose(stop_target(None, 0.0, _pitched(0.2)), level_stance(_pitched(0.2)))


def test_a_level_stance_on_a_pitched_base_hangs_the_feet_as_on_a_level_one():
    """The sign check on the robot model: the feet hang from the hip joints in the world as the
    default stance's do on a level base."""
    import mujoco

    from anymal_prior_sim.simulator import SimConfig, Simulator

    sim = Simulator(SimConfig(terrain="flat", seed=0, lidar_caster="mujoco"))
    m, d = sim.model, sim.data
    adr = [m.jnt_qposadr[m.joint(n).id] for n in R.JOINT_NAMES]
    feet = [m.site(i).name for i in range(m.nsite) if m.site(i).name.endswith("_FOOT")]
    assert len(feet) == 4

    def hang(theta: float, q: np.ndarray) -> np.ndarray:
        d.qpos[:] = 0.0
        d.qpos[2], d.qpos[3:7] = 1.0, [np.cos(theta / 2), 0.0, np.sin(theta / 2), 0.0]
        d.qpos[adr] = q
        mujoco.mj_kinematics(m, d)
        return np.array([d.site_xpos[m.site(f).id] - d.xpos[m.body(f[:2] + "_THIGH").id] for f in feet])

    level = hang(0.0, R.DEFAULT_Q)
    np.testing.assert_allclose(hang(0.25, level_stance(_pitched(0.25))), level, atol=1e-9)
    assert np.abs(hang(0.25, R.DEFAULT_Q) - level).max() > 0.05  # the plain stance does not


def test_the_gate_levels_its_stop_by_the_mean_gravity_of_the_walk_frozen_while_it_stops():
    dt, tau = 0.02, 1.0
    gate = CommandGate(timeout=0.1, level_time_s=tau)
    t = 0.0
    for _ in range(200):  # 4 s on a 0.2 rad slope
        gate.submit(t, NAMES, R.DEFAULT_Q)
        gate.target(t, None, _pitched(0.2))
        t += dt
    for _ in range(50):  # the last second on level ground: the mean moves 1 - 1/e of the way
        gate.submit(t, NAMES, R.DEFAULT_Q)
        gate.target(t, None, _pitched(0.0))
        t += dt
    expected = 0.2 * np.exp(-1.0)
    pitch = np.arctan2(gate.level_gravity()[0], -gate.level_gravity()[2])
    assert pitch == pytest.approx(expected, rel=0.05)
    stop = gate.target(t + 0.2, None, _pitched(0.5))  # timed out: levelled by the mean, not by this period
    np.testing.assert_allclose(stop, level_stance(gate.level_gravity()))
    np.testing.assert_allclose(gate.target(t + 0.4, None, _pitched(-0.5)), stop)  # frozen while stopped
    plain = CommandGate(timeout=0.1)  # level_time_s 0: off
    plain.submit(0.0, NAMES, R.DEFAULT_Q)
    plain.target(0.0, None, _pitched(0.3))
    assert plain.level_gravity() is None
    np.testing.assert_array_equal(plain.target(1.0, None, _pitched(0.3)), R.DEFAULT_Q)
    gate.reset()
    assert gate.level_gravity() is None
