"""Checkpoint, resume, export with manifest, and the manifest check before running a policy."""

import json
import pathlib

import numpy as np
import pytest
import torch

from anymal_prior_policy.latent import STILL_AMPLITUDE
from anymal_prior_policy.manifest import ManifestError, check_manifest, load_manifest, sha256
from anymal_prior_policy.onnx_policy import OnnxPolicy
from anymal_prior_sim import robot as R
from anymal_prior_training import config as cfgmod
from anymal_prior_training.eval_lowlevel import load_policy, manifest_fld
from anymal_prior_training.fld.train import SCHEMA as FLD_SCHEMA
from anymal_prior_training.fld.train import train as train_fld
from anymal_prior_training.lowlevel import DEFAULT_FLD, MANIFEST_FORMAT, export, load_config, make_env, runner_config
from anymal_prior_training.motion import clip as C
from anymal_prior_training.motion import gaits
from tiny_exports import NO_FOCUS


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
    cfg = load_config(cfgmod.CONFIG_DIR / "lowlevel_run.yaml", num_envs=4, overrides=[NO_FOCUS])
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
    assert m["actuation"] == R.Actuation().manifest() and m["action"]["scale"] == R.Actuation().action_scale
    assert {"torch", "mujoco", "numpy", "python"} <= set(m["versions"]) and len(m["fld"]["fab_mean"]) == 3
    # no absolute path anywhere: the FLD by relative path and hash
    text = (root / "export" / "manifest.json").read_text()
    assert str(root) not in text and not pathlib.PurePath(m["files"]["fld"]["path"]).is_absolute()
    # and the evaluation finds the FLD the policy was trained with from it, not from a default
    assert manifest_fld(root / "export").resolve() == (root / "fld").resolve()
    assert len(m["motions"]) == 2 and len(m["motions"][0]["start_latent"]) == 4 * m["fld"]["latent_channels"]
    slim = torch.load(root / "export" / "checkpoint.pt", weights_only=False)
    assert "optimizer_state_dict" not in slim and slim["iter"] == 1
    resumed = OnPolicyRunner(make_env(cfg, root / "fld", str(root / "data")), runner_config(cfg), log_dir=None, device="cpu")
    resumed.load(str(root / "export" / "checkpoint.pt"),
                 load_cfg={"actor": True, "critic": True, "optimizer": False, "iteration": True})
    assert resumed.current_learning_iteration == 1
    # the ONNX export under onnxruntime equals the in-memory policy
    policy, _ = load_policy(root / "export", env)
    for _ in range(3):
        obs = env.get_observations()
        with torch.no_grad():
            want = runner.get_inference_policy()(obs).numpy()
        np.testing.assert_allclose(policy(obs["policy"].numpy()), want, atol=1e-5)
        env.step(torch.from_numpy(want))


def test_a_policy_whose_manifest_disagrees_is_refused(setup, tmp_path):
    root, cfg = setup
    env = make_env(cfg, root / "fld", str(root / "data"))
    good = json.loads((root / "export" / "manifest.json").read_text())
    import shutil

    def attempt(edit, match):
        folder = tmp_path / "e"
        shutil.rmtree(folder, ignore_errors=True)
        shutil.copytree(root / "export", folder)
        m = json.loads(json.dumps(good))
        edit(m)
        m["files"]["fld"]["path"] = str(pathlib.Path("..") / ".." / (root / "fld" / "fld.pt").relative_to(root.parent))
        (folder / "manifest.json").write_text(json.dumps(m))
        with pytest.raises(ManifestError, match=match):
            load_policy(folder, env)

    attempt(lambda m: m["observation"][0].update(scale=1.0), r"observation\[0\]\.scale")
    attempt(lambda m: m["actuation"].update(kp=40.0), r"actuation\.kp: the policy has 40\.0, this runtime 80\.0")
    attempt(lambda m: m["rates"].update(policy_hz=100.0), r"rates\.policy_hz")
    attempt(lambda m: m.update(joint_names=list(R.ISAAC_GYM_JOINT_NAMES)), r"joint_names")
    attempt(lambda m: m["fld"]["fab_std"][0].__setitem__(0, 9.0), r"fld\.fab_std")
    attempt(lambda m: m.update(format="something/9"), "manifest format")
    attempt(lambda m: m["files"]["policy"].update(sha256="0" * 64), r"files\.policy: policy\.onnx does not match its sha256")
    attempt(lambda m: m["latent"].update(still_amplitude=0.1), r"latent\.still_amplitude: the policy has 0\.1")
    assert good["latent"]["still_amplitude"] == STILL_AMPLITUDE


def test_manifest_check_names_the_field_on_its_own(tmp_path):
    """The loader's checks, without any training: a hand-written manifest."""
    (tmp_path / "w.bin").write_bytes(b"weights")
    m = {"format": MANIFEST_FORMAT, "files": {"policy": {"path": "w.bin", "sha256": sha256(tmp_path / "w.bin")}},
         "actuation": R.Actuation().manifest(), "joint_names": list(R.JOINT_NAMES), "rates": {"policy_hz": 50.0}}
    (tmp_path / "manifest.json").write_text(json.dumps(m))
    loaded = load_manifest(tmp_path)
    check_manifest(loaded, {"actuation": R.Actuation().manifest(), "joint_names": list(R.JOINT_NAMES)})
    with pytest.raises(ManifestError, match=r"actuation\.action_scale: the policy has 0\.5, this runtime 0\.25"):
        check_manifest(loaded, {"actuation": dict(R.Actuation().manifest(), action_scale=0.25)})
    with pytest.raises(ManifestError, match=r"field 'default_joint_pos' is missing"):
        check_manifest(loaded, {"default_joint_pos": R.DEFAULT_Q.tolist()})
    with pytest.raises(ManifestError, match=r"rates\.policy_hz: the policy has 50\.0, this runtime 25\.0"):
        check_manifest(loaded, {"rates": {"policy_hz": 25.0}})
    (tmp_path / "w.bin").write_bytes(b"other")
    with pytest.raises(ManifestError, match="does not match its sha256"):
        load_manifest(tmp_path)
    (tmp_path / "w.bin").unlink()
    with pytest.raises(ManifestError, match=r"files\.policy: w\.bin is missing"):
        load_manifest(tmp_path)
    (tmp_path / "manifest.json").write_text("{not json")
    with pytest.raises(ManifestError, match="not a readable JSON manifest"):
        load_manifest(tmp_path)


def test_a_corrupt_onnx_file_is_refused_with_its_name(tmp_path):
    bad = tmp_path / "policy.onnx"
    bad.write_bytes(b"\x08\x01garbage")
    with pytest.raises(ManifestError, match="policy.onnx: not a loadable ONNX model"):
        OnnxPolicy(bad)


def test_the_shipped_prior_was_trained_with_lowlevel_run_yaml():
    """The trained config is pinned: the shipped manifest's config is configs/lowlevel_run.yaml
    (up to the CPU scale given on the command line)."""
    shipped = json.loads((cfgmod.CONFIG_DIR.parent / "artifacts" / "lowlevel" / "manifest.json").read_text())
    trained = shipped["training"]["config"]
    cfg = load_config(cfgmod.CONFIG_DIR / "lowlevel_run.yaml", num_envs=trained["env"]["num_envs"])
    cfg["env"]["nthread"] = trained["env"]["nthread"]
    assert json.loads(json.dumps(cfg)) == trained
    assert shipped["actuation"] == R.Actuation().manifest() and shipped["format"] == MANIFEST_FORMAT
    shipped_fld = (cfgmod.CONFIG_DIR.parent / "artifacts" / "lowlevel" / shipped["files"]["fld"]["path"]).resolve()
    assert shipped_fld == (DEFAULT_FLD / "fld.pt").resolve()  # training's default FLD is the shipped prior's
