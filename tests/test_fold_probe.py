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


def test_no_collision_takes_only_the_named_links_out_of_every_world():
    import mujoco
    import pytest

    from anymal_prior_sim.mjcf import build_models_alike
    from anymal_prior_sim.terrain import generate
    from anymal_prior_training.envs.backend import TileWorldBackend
    from anymal_prior_training.fold_probe import collisions_off

    terrain = generate("mixed", 0.5, 3)
    worlds = build_models_alike([terrain.crop(i) for i in range(2)], R.Timing(), R.Actuation())
    backend = TileWorldBackend(worlds, np.array([0, 1, 1]), nthread=1)
    before = worlds[0].geom_contype.copy()
    assert collisions_off(backend, ("SHANK",)) == 4
    for m in [*backend.worlds, *backend.models]:
        for g in range(m.ngeom):
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
            if name.endswith("_SHANK_collision"):
                assert m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0
            else:
                assert m.geom_contype[g] == before[g]   # feet, thighs, base and terrain keep colliding
    backend.assign(np.array([0]), np.array([1]))   # a robot moved to another world finds it without shanks too
    assert all(backend.models[0].geom_contype[[g for g in range(worlds[1].ngeom)
               if (mujoco.mj_id2name(worlds[1], mujoco.mjtObj.mjOBJ_GEOM, g) or "").endswith("_SHANK_collision")]] == 0)
    with pytest.raises(ValueError, match="KNEE"):
        collisions_off(backend, ("KNEE",))
