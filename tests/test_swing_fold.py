"""The swing fold (the residual's nominal): it lifts unloaded feet about straight up, leaves loaded
legs alone, a zero action in an environment with it runs it, and checkpoints say whether they were
trained with it, so that nothing evaluates them with the other meaning."""

import numpy as np
import pytest
import torch

from anymal_prior_sim import robot as R
from anymal_prior_sim.params import ConfigError
from anymal_prior_training import config as cfgmod
from anymal_prior_training import highlevel as H
from anymal_prior_training.envs.swing_fold import UNLOADED_N, fold_direction, swing_fold


def test_the_fold_raises_each_foot_about_straight_up():
    fold = 0.3
    before = R.foot_positions_base(R.DEFAULT_Q)
    after = R.foot_positions_base(R.DEFAULT_Q + fold * fold_direction())
    lift = after[:, 2] - before[:, 2]
    drift = np.abs(after[:, :2] - before[:, :2]).max(1)
    assert np.all(lift > 0.05), lift          # every foot rises by centimetres, not millimetres
    assert np.all(drift < 0.5 * lift), drift  # and mostly upward


def test_only_unloaded_legs_fold():
    force = np.array([[0.0, 50.0, 200.0, UNLOADED_N - 0.1]])  # per leg, LEG_NAMES order
    res = swing_fold(force, 0.3, 0.5)
    for k, leg in enumerate(R.LEG_NAMES):
        joints = [i for i, n in enumerate(R.JOINT_NAMES) if n.startswith(f"{leg}_")]
        if force[0, k] < UNLOADED_N:
            np.testing.assert_allclose(res[0, joints], fold_direction()[joints] * 0.3 / 0.5)
        else:
            assert not res[0, joints].any()
    legs = np.array([1.0, 0.0, 0.0, 0.0])
    only = swing_fold(force, 0.3, 0.5, legs)
    assert np.count_nonzero(only) == 2  # the first leg's knee and hip


def _env(fold: float):
    from anymal_prior_training.envs.frozen_prior import FrozenPrior
    from anymal_prior_training.envs.highlevel_env import HighLevelEnv

    cfg = H.load_config(cfgmod.CONFIG_DIR / "highlevel_run.yaml", 4)
    cfg["env"].update({"terrain": "flat", "curriculum": False, "swing_fold": fold, "push_interval_s": 0.0})
    return HighLevelEnv(cfg, FrozenPrior(H.REPO / "training" / "artifacts" / "lowlevel"), seed=3)


def test_a_zero_action_runs_the_fold_on_the_feet_in_the_air():
    env = _env(0.3)
    seen = 0
    for _ in range(30):
        want = swing_fold(env.state["foot_force"], 0.3, env.actuation.action_scale)
        env.step(torch.zeros(4, 28))
        np.testing.assert_allclose(env.residual, want)
        seen += int(np.any(want))
    assert seen > 0  # the walk lifted feet, and the fold ran on them
    off = _env(0.0)
    off.step(torch.zeros(4, 28))
    assert not off.residual.any()


def test_checkpoints_record_their_action_settings_and_a_mismatch_is_refused(tmp_path):
    cfg = H.load_config(cfgmod.CONFIG_DIR / "highlevel_run.yaml", 4, ["env.swing_fold=0.3"])
    path = tmp_path / "model.pt"
    torch.save({"actor_state_dict": {}, "infos": {"action": H.action_settings(cfg)}}, path)
    H.check_action_settings(path, cfg)  # the same settings: accepted
    plain = H.load_config(cfgmod.CONFIG_DIR / "highlevel_run.yaml", 4, ["env.swing_fold=0.0"])
    with pytest.raises(ConfigError, match=r"env\.swing_fold=0\.3"):
        H.check_action_settings(path, plain)
    old = tmp_path / "old.pt"  # from before the record: trained without a fold
    torch.save({"actor_state_dict": {}, "infos": {"curriculum": {}}}, old)
    H.check_action_settings(old, plain)
    with pytest.raises(ConfigError, match=r"swing_fold=0\.0"):
        H.check_action_settings(old, cfg)
