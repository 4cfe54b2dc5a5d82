"""Joint command validation and the timeout rule (ROS-free)."""

import numpy as np
import pytest

from anymal_prior_sim import robot as R
from anymal_prior_sim.commands import CommandError, CommandGate, stop_target, validate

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
