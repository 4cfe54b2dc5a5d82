"""fold_probe's hand-written residuals: where they put the feet, and only on the legs they name."""

import numpy as np

from anymal_prior_sim import robot as R
from anymal_prior_training.fold_probe import reach_direction, residual_action


def test_reach_swings_each_foot_forward_and_only_unloaded_legs_get_it():
    base = R.foot_positions_base(R.DEFAULT_Q)
    moved = R.foot_positions_base(R.DEFAULT_Q + 0.2 * reach_direction().sum(0)) - base
    assert (moved[:, 0] > 0.08).all()                      # every foot 8+ cm forward
    force = np.array([[0.0, 50.0, 50.0, 0.0]])             # LF and RH in the air
    res = residual_action("swing", 0.0, force, 0.5, 0.2, reach=0.2)[0] * 0.2 * 0.5  # back to radians
    for k, leg in enumerate(R.LEG_NAMES):
        on_leg = [i for i, n in enumerate(R.JOINT_NAMES) if n.startswith(f"{leg}_")]
        if force[0, k] < 1.0:
            np.testing.assert_allclose(res[on_leg], 0.2 * reach_direction()[k, on_leg])
        else:
            assert not res[on_leg].any()
    front = residual_action("front_swing", 0.0, np.zeros((1, 4)), 0.5, 0.2, reach=0.2)[0]
    hind = [i for i, n in enumerate(R.JOINT_NAMES) if n[1] == "H"]
    assert not front[hind].any() and front.any()
    assert not residual_action("swing", 0.0, np.zeros((1, 4)), 0.5, 0.2).any()  # no fold, no reach: zero
