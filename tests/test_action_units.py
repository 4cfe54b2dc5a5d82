"""A teacher checkpoint converted to other residual units runs the same policy in radians."""

import pytest
import torch

from anymal_prior_sim.params import ConfigError
from anymal_prior_training import config as cfgmod
from anymal_prior_training import highlevel as H
from anymal_prior_training.action_units import main, rescale_residual
from anymal_prior_training.checkpoints import CheckpointError
from anymal_prior_training.envs.highlevel_env import LATENT_SIZE


def _checkpoint(residual_scale: float = 0.2) -> dict:
    torch.manual_seed(0)
    layers = [torch.nn.Linear(10, 8), torch.nn.Linear(8, LATENT_SIZE + 12)]
    actor = {"obs_normalizer._mean": torch.randn(1, 10), "obs_normalizer._std": torch.rand(1, 10) + 0.5,
             "distribution.std_param": torch.cat([torch.full((LATENT_SIZE,), 0.2), torch.ones(12)])}
    for i, layer in zip((0, 2), layers):
        actor[f"mlp.{i}.weight"], actor[f"mlp.{i}.bias"] = layer.weight.detach(), layer.bias.detach()
    return {"actor_state_dict": actor, "critic_state_dict": {}, "optimizer_state_dict": {}, "iter": 7,
            "infos": {"action": {"nominal": "goal_steered", "swing_fold": 0.3, "residual_scale": residual_scale,
                                 "latent_phase_scale": 0.05}, "curriculum": {"num_levels": 10, "levels": {}}}}


def _mean(actor: dict, obs: torch.Tensor) -> torch.Tensor:
    x = (obs - actor["obs_normalizer._mean"]) / actor["obs_normalizer._std"]
    x = torch.nn.functional.elu(x @ actor["mlp.0.weight"].T + actor["mlp.0.bias"])
    return x @ actor["mlp.2.weight"].T + actor["mlp.2.bias"]


def test_the_same_policy_in_radians_with_its_noise_in_the_new_units():
    ck = _checkpoint(0.2)
    new = rescale_residual(ck, 0.8)
    obs = torch.randn(64, 10)
    old_a, new_a = _mean(ck["actor_state_dict"], obs), _mean(new["actor_state_dict"], obs)
    torch.testing.assert_close(new_a[:, :LATENT_SIZE], old_a[:, :LATENT_SIZE])       # latents untouched
    torch.testing.assert_close(0.8 * new_a[:, LATENT_SIZE:], 0.2 * old_a[:, LATENT_SIZE:])  # the same residual in prior units
    std = new["actor_state_dict"]["distribution.std_param"]
    torch.testing.assert_close(std[LATENT_SIZE:], torch.full((12,), 0.25))          # the same 0.2 x 1.0 noise: 0.8 x 0.25
    torch.testing.assert_close(std[:LATENT_SIZE], torch.full((LATENT_SIZE,), 0.2))
    assert new["infos"]["action"]["residual_scale"] == 0.8 and new["infos"]["curriculum"] == ck["infos"]["curriculum"]
    assert "optimizer_state_dict" not in new and new["iter"] == 7
    assert ck["actor_state_dict"]["distribution.std_param"][-1] == 1.0  # the input is not changed in place


def test_a_checkpoint_without_a_recorded_scale_or_a_plain_actor_is_refused():
    ck = _checkpoint()
    with pytest.raises(CheckpointError, match="records no residual_scale"):
        rescale_residual({**ck, "infos": {}}, 0.8)
    with pytest.raises(CheckpointError, match="plain MLP"):
        rescale_residual({**ck, "actor_state_dict": {"enc.0.weight": torch.zeros(1)}}, 0.8)
    with pytest.raises(ValueError, match="residual-scale"):
        rescale_residual(ck, 0.0)


def test_the_cli_writes_a_checkpoint_that_resumes_only_with_its_new_units(tmp_path):
    src, dst = tmp_path / "in.pt", tmp_path / "out.pt"
    torch.save(_checkpoint(0.2), src)
    assert main(["--checkpoint", str(src), "--out", str(dst), "--residual-scale", "0.8"]) == 0
    cfg = H.load_config(cfgmod.CONFIG_DIR / "highlevel_run.yaml", 4)
    with pytest.raises(ConfigError, match=r"env\.residual_scale=0\.8"):  # a resume in the old units: refused
        H.check_action_settings(dst, cfg, H.UNIT_SETTINGS)
    H.check_action_settings(dst, H.load_config(cfgmod.CONFIG_DIR / "highlevel_run.yaml", 4, ["env.residual_scale=0.8"]))
    folded = H.load_config(cfgmod.CONFIG_DIR / "highlevel_run.yaml", 4, ["env.residual_scale=0.8", "env.swing_fold=0.0"])
    H.check_action_settings(dst, folded, H.UNIT_SETTINGS)  # a fold changed on resume: not a unit, let through
    assert H.changed_action_settings(dst, folded) == {"swing_fold": (0.3, 0.0)}
    with pytest.raises(SystemExit):
        main(["--checkpoint", str(src), "--out", str(src), "--residual-scale", "0.8"])
