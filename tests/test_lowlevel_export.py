"""Checkpoint, resume, export with manifest, and the manifest check before running a policy."""

import json

import numpy as np
import pytest
import torch

from anymal_prior_sim import robot as R
from anymal_prior_training import config as cfgmod
from anymal_prior_training.eval_lowlevel import load_policy
from anymal_prior_training.fld.train import SCHEMA as FLD_SCHEMA
from anymal_prior_training.fld.train import train as train_fld
from anymal_prior_training.lowlevel import MANIFEST_FORMAT, export, load_config, make_env, runner_config
from anymal_prior_training.motion import clip as C
from anymal_prior_training.motion import gaits


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    root = tmp_path_factory.mktemp("ll")
    clips = [gaits.generate(g, 1.0, seconds=2.0) for g in ("walk", "pace")]
    for c in clips:
        C.save(c, root / "data" / f"{c.name}.npz")
    fcfg = cfgmod.load(cfgmod.CONFIG_DIR / "fld.yaml", FLD_SCHEMA,
                       {"epochs": 1, "propagation_horizon": 2, "hidden_channels": 8, "window_stride": 16, "num_mini_batches": 1,
                        "holdout_fraction": 0.0})
    train_fld(fcfg, clips, root / "fld", progress=False)
    cfg = load_config(cfgmod.CONFIG_DIR / "lowlevel_run.yaml", num_envs=4)
    cfg["ppo"]["num_steps_per_env"] = 4
    cfg["ppo"]["save_interval"] = 1
    return root, cfg


def test_checkpoint_resume_and_export(setup):
    from rsl_rl.runners import OnPolicyRunner

    root, cfg = setup
    env = make_env(cfg, root / "fld", str(root / "data"))
    runner = OnPolicyRunner(env, runner_config(cfg), log_dir=str(root / "run"), device="cpu")
    runner.learn(2)
    ckpt = root / "run" / "model_1.pt"
    assert ckpt.exists()
    again = OnPolicyRunner(make_env(cfg, root / "fld", str(root / "data")), runner_config(cfg), log_dir=None, device="cpu")
    again.load(str(ckpt))
    assert again.current_learning_iteration == 1

    m = export(ckpt, root / "export", cfg, root / "fld", str(root / "data"))
    assert m["format"] == MANIFEST_FORMAT and m["joint_names"] == list(R.JOINT_NAMES)
    assert m["observation"] == env.policy_layout.manifest() and m["observation_size"] == env.policy_layout.size
    assert m["rates"] == {"physics_hz": 200.0, "policy_hz": 50.0} and m["synthetic_motion_data"] is True
    assert {"torch", "mujoco", "numpy", "python"} <= set(m["versions"]) and len(m["fld"]["fab_mean"]) == 3
    slim = torch.load(root / "export" / "checkpoint.pt", weights_only=False)
    assert "optimizer_state_dict" not in slim and slim["iter"] == 1
    resumed = OnPolicyRunner(make_env(cfg, root / "fld", str(root / "data")), runner_config(cfg), log_dir=None, device="cpu")
    resumed.load(str(root / "export" / "checkpoint.pt"),
                 load_cfg={"actor": True, "critic": True, "optimizer": False, "iteration": True})
    assert resumed.current_learning_iteration == 1
    policy, _ = load_policy(root / "export", env)
    obs = env.get_observations()["policy"]
    with torch.no_grad():
        np.testing.assert_allclose(policy(obs).numpy(), runner.get_inference_policy()(env.get_observations()).numpy(),
                                   atol=1e-5)


def test_a_policy_whose_manifest_disagrees_is_refused(setup):
    root, cfg = setup
    env = make_env(cfg, root / "fld", str(root / "data"))
    manifest = json.loads((root / "export" / "manifest.json").read_text())
    manifest["observation"][0]["scale"] = 1.0  # e.g. a policy trained with other scales
    (root / "export" / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(ValueError, match="observation layout or joint order differs"):
        load_policy(root / "export", env)
    manifest["format"] = "something/9"
    (root / "export" / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(ValueError, match="manifest format"):
        load_policy(root / "export", env)
