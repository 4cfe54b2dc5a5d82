"""Train, resume and export the low-level imitation policy (PPO from rsl-rl-lib).

  python -m anymal_prior_training.lowlevel train --out runs/lowlevel/a [--iterations 500] [--resume CKPT]
  python -m anymal_prior_training.lowlevel export --checkpoint runs/lowlevel/a/model_500.pt --out training/artifacts/lowlevel
  python -m anymal_prior_training.lowlevel train --out runs/lowlevel/b --resume training/artifacts/lowlevel/checkpoint.pt

Clips: the built-in SYNTHETIC gait library unless --data names a folder of clips; FLD: the shipped
model in training/artifacts/fld_steer_h101 unless --fld names another run. rsl-rl prints each
iteration with its ETA; TensorBoard logs, checkpoints every ``save_interval`` iterations.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import pathlib
import platform
import subprocess
import sys

import mujoco
import numpy as np
import torch

from anymal_prior_policy.manifest import LOWLEVEL_FORMAT, sha256
from anymal_prior_policy.runtime import lowlevel_expectations
from anymal_prior_sim.params import ConfigError, Spec, read_yaml_mapping, validate

from . import config as cfgmod
from .checkpoints import load_checkpoint, weights_only
from .envs.lowlevel_env import LowLevelEnv
from .envs.motion_library import MotionLibrary
from anymal_prior_policy.latent import COMMAND_FIELDS, PHASE_UNIT
from .fld.train import load_clips, load_model

ARTIFACTS = pathlib.Path(__file__).resolve().parents[1] / "artifacts"
DEFAULT_FLD = ARTIFACTS / "fld_steer_h101"
MANIFEST_FORMAT = LOWLEVEL_FORMAT
SLIM_RESUME_LR = 1e-5  # the learning rate a weights-only resume starts at (rsl-rl's adaptive floor)

ENV_SCHEMA = {
    "num_envs": Spec(int, 1, 65536), "nthread": Spec(int, 0, 256), "episode_length_s": Spec(float, 0.1, 3600.0),
    "clip_actions": Spec(float, 0.0, 1e6), "friction_range": Spec(list, 0.0, 10.0, item=float, min_len=2),
    "payload_range": Spec(list, -50.0, 50.0, item=float, min_len=2), "push_interval_s": Spec(float, 0.0, 3600.0),
    "push_max_vel": Spec(float, 0.0, 10.0), "min_base_height": Spec(float, 0.0, 2.0), "max_tilt": Spec(float, 0.0, 1.0),
    "reset_yaw_range": Spec(float, 0.0, 3.1416), "propagated_fraction": Spec(float, 0.0, 1.0),
    "latent_noise_phase": Spec(float, 0.0, 0.5), "latent_noise_fab": Spec(float, 0.0, 10.0),
    "switch_interval_s": Spec(list, 0.0, 3600.0, item=float, min_len=2), "sampling_floor": Spec(float, 0.0, 1.0),
    "focus_clips": Spec(list, item=str), "focus_fraction": Spec(float, 0.0, 1.0),
    "max_heading_error": Spec(float, 0.0, 10.0), "max_position_error": Spec(float, 0.0, 100.0),
    "backend": Spec(str, choices=("batch", "warp")), "warp_device": Spec(str),
}
PPO_SCHEMA = {
    "hidden_dims": Spec(list, 1, 4096, item=int, min_len=1), "num_steps_per_env": Spec(int, 1, 10000),
    "entropy_coef": Spec(float, 0.0, 1.0), "learning_rate": Spec(float, 1e-7, 1.0),
    "schedule": Spec(str, choices=("adaptive", "fixed")), "lam": Spec(float, 0.0, 1.0), "gamma": Spec(float, 0.0, 1.0),
    "desired_kl": Spec(float, 0.0, 1.0), "clip_param": Spec(float, 0.0, 1.0), "num_learning_epochs": Spec(int, 1, 100),
    "num_mini_batches": Spec(int, 1, 10000), "init_noise_std": Spec(float, 0.0, 10.0), "save_interval": Spec(int, 1, 100000),
}


def load_config(path: str | pathlib.Path, num_envs: int | None = None, overrides: list[str] = ()) -> dict:
    path = pathlib.Path(path)
    raw = read_yaml_mapping(path)
    if set(raw) != {"env", "rewards", "ppo"}:
        raise ConfigError(f"{path}: expected exactly the sections env, rewards, ppo")
    if num_envs is not None:
        raw["env"]["num_envs"] = num_envs
    for item in overrides:
        cfgmod.set_override(raw, item, rewards="rewards")
    return {"env": validate(raw["env"], ENV_SCHEMA, f"{path}: env"), "rewards": raw["rewards"],
            "ppo": validate(raw["ppo"], PPO_SCHEMA, f"{path}: ppo")}


def runner_config(cfg: dict, experiment: str = "lowlevel") -> dict:
    p = cfg["ppo"]
    model = {"class_name": "MLPModel", "hidden_dims": p["hidden_dims"], "activation": "elu", "obs_normalization": True}
    if p.get("encoders"):  # the high-level's ppo.encoders; {} (or a low-level config): the plain MLP
        from .models.encoded_mlp import model_config
        model = model_config(model, p["encoders"])
    return {
        "num_steps_per_env": p["num_steps_per_env"], "save_interval": p["save_interval"], "experiment_name": experiment,
        "logger": "tensorboard", "obs_groups": {"actor": ["policy"], "critic": ["critic"]},
        "algorithm": {"class_name": "PPO", "num_learning_epochs": p["num_learning_epochs"],
                      "num_mini_batches": p["num_mini_batches"], "clip_param": p["clip_param"], "gamma": p["gamma"],
                      "lam": p["lam"], "entropy_coef": p["entropy_coef"], "learning_rate": p["learning_rate"],
                      "schedule": p["schedule"], "desired_kl": p["desired_kl"], "max_grad_norm": 1.0},
        "actor": {**model, "distribution_cfg": distribution_config(p)},
        "critic": dict(model),
    }


def distribution_config(p: dict) -> dict:
    """The actor's output distribution: rsl-rl's Gaussian, or with the high-level's
    ``ppo.noise_correlation`` > 0 the same Gaussian sampled with time-correlated noise
    (``models/colored_noise.py``)."""
    if p.get("noise_correlation", 0.0) > 0.0:
        from .models.colored_noise import DISTRIBUTION_CLASS
        return {"class_name": DISTRIBUTION_CLASS, "init_std": p["init_noise_std"], "correlation": p["noise_correlation"],
                "correlated_from": p.get("noise_correlated_from", 0)}
    return {"class_name": "GaussianDistribution", "init_std": p["init_noise_std"]}


def make_library(fld_dir: pathlib.Path, data: str | None, seconds: float = 8.0) -> MotionLibrary:
    fld, ck = load_model(fld_dir / "fld.pt")
    return MotionLibrary(load_clips(data, seconds), fld, ck)


def make_env(cfg: dict, fld_dir: pathlib.Path, data: str | None, seed: int = 0, library: MotionLibrary | None = None) -> LowLevelEnv:
    return LowLevelEnv(cfg, library or make_library(fld_dir, data), seed=seed)


def git_commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True,
                              cwd=pathlib.Path(__file__).parent).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def clip_set_hash(clips) -> str:
    """sha256 over every clip's name and joint trajectory: which reference data a policy saw."""
    h = hashlib.sha256()
    for c in clips:
        h.update(c.name.encode())
        h.update(np.ascontiguousarray(c.joint_pos, dtype=np.float64).tobytes())
    return h.hexdigest()


def runtime_expectations(env: LowLevelEnv) -> dict:
    """What a runtime built from this code must agree with, field by field (``check_manifest``):
    the policy node's expectations plus this environment's FLD statistics."""
    lib = env.lib
    return {**lowlevel_expectations(lib.channels),
            "fld": {"latent_channels": lib.channels, "fab_mean": lib.fab_mean.tolist(), "fab_std": lib.fab_std.tolist()}}


def motion_table(lib: MotionLibrary) -> list[dict]:
    """Per library motion: name, kind, reference twist and the start latent of its first frame, so
    that a runtime forms latents (``anymal_prior_policy/latent.py``) from the manifest alone, without the FLD."""
    out = []
    for k, c in enumerate(lib.clips):
        lat = lib.start_latent(np.array([k]), np.array([0]))
        extra = c.extra or {}
        out.append({"name": c.name, "gait": c.gait, "kind": extra.get("kind", ""),
                    "twist": [float(c.base_lin_vel[:, 0].mean()), float(c.base_lin_vel[:, 1].mean()),
                              float(c.base_ang_vel[:, 2].mean())],
                    "start_latent": lat.command()[0].tolist(), "period_frames": int(lib.period[k])})
    return out


def export(checkpoint: pathlib.Path, out: pathlib.Path, cfg: dict, fld_dir: pathlib.Path, data: str | None) -> dict:
    """ONNX policy + manifest (what the policy node checks before it runs anything) + weights."""
    from rsl_rl.runners import OnPolicyRunner

    load_checkpoint(checkpoint, ("actor_state_dict", "critic_state_dict"))  # refused here, not unpickled below
    env = make_env(dict(cfg, env=dict(cfg["env"], num_envs=2)), fld_dir, data)
    runner = OnPolicyRunner(env, runner_config(cfg), log_dir=None, device="cpu")
    infos = runner.load(str(checkpoint))
    out.mkdir(parents=True, exist_ok=True)
    runner.export_policy_to_onnx(str(out), "policy.onnx")
    lib = env.lib
    rel = lambda f: os.path.relpath(pathlib.Path(f).resolve(), out.resolve())  # noqa: E731
    files = {"policy": {"path": "policy.onnx", "sha256": sha256(out / "policy.onnx")},
             "fld": {"path": rel(fld_dir / "fld.pt"), "sha256": sha256(fld_dir / "fld.pt")}}
    expected = runtime_expectations(env)
    manifest = {
        "format": LOWLEVEL_FORMAT,
        "files": files,
        **expected,
        "action": {"size": 12, "meaning": "joint position offset around the default stance",
                   "scale": env.actuation.action_scale, "clip": cfg["env"]["clip_actions"]},
        "latent": {**expected["latent"], "phase_unit": PHASE_UNIT, "fields_per_channel": list(COMMAND_FIELDS),
                   "channel_order": "FLD latent channels 0..C-1", "propagation": "phase += frequency * dt each policy "
                   "step, frequency/amplitude/offset held; a new motion restarts from its start_latent (anymal_prior_policy/latent.py)",
                   "observation": "per channel: sin(2 pi phase), cos(2 pi phase), (f, a, b - fab_mean) / fab_std, "
                   "f read as 0 where |a| < still_amplitude"},
        "motions": motion_table(lib),
        "clip_set_sha256": clip_set_hash(lib.clips),
        "synthetic_motion_data": any(c.synthetic for c in lib.clips),
        "training": {"config": cfg, "reward_table": cfg["rewards"], "iteration": runner.current_learning_iteration,
                     "checkpoint": checkpoint.name, "commit": git_commit(), "infos": infos},
        "versions": {"python": platform.python_version(), "torch": torch.__version__, "mujoco": mujoco.__version__,
                     "numpy": np.__version__},
    }
    (out / "manifest.json").write_text(json.dumps(manifest, indent=1))
    # weights to resume training from, without the optimizer state (a third of the size)
    ck = load_checkpoint(checkpoint, ("actor_state_dict", "critic_state_dict"))
    torch.save(weights_only(ck), out / "checkpoint.pt")
    return manifest


def resume(runner, checkpoint: str | pathlib.Path) -> bool:
    """Load a checkpoint into ``runner``; True when it was weights only (an exported ``checkpoint.pt``
    or ``rekey``'s output), which gets a fresh optimizer starting at ``SLIM_RESUME_LR``: a fresh Adam
    moves every weight by about the learning rate on its first steps, whatever the gradient, and at
    the config's 1e-3 the first update of a weights-only resume had a surrogate loss of 0.29-0.33
    (0.000-0.002 on resumes with the optimizer state) and undid a converged prior within 100-250
    iterations (runs J-L, README). The KL rule of the adaptive schedule raises it from there."""
    ck = load_checkpoint(checkpoint, ("actor_state_dict", "critic_state_dict"))  # no pickle past this check
    slim = "optimizer_state_dict" not in ck
    runner.load(str(checkpoint), load_cfg={"actor": True, "critic": True, "optimizer": False, "iteration": True}
                if slim else None)
    if slim:
        runner.alg.learning_rate = SLIM_RESUME_LR
        for group in runner.alg.optimizer.param_groups:
            group["lr"] = SLIM_RESUME_LR
    return slim


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    for name in ("train", "export"):
        p = sub.add_parser(name)
        p.add_argument("--config", default=str(cfgmod.CONFIG_DIR / "lowlevel.yaml"))
        p.add_argument("--fld", default=str(DEFAULT_FLD))
        p.add_argument("--data", default=None)
        p.add_argument("--out", required=True)
    t = sub.choices["train"]
    t.add_argument("--iterations", type=int, default=500)
    t.add_argument("--num-envs", type=int, default=None)
    t.add_argument("--resume", default=None, help="checkpoint to continue from")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--reset-std", type=float, default=None, metavar="STD",
                   help="after --resume, set the action noise std to STD: a converged policy's noise "
                        "(~0.1) is too small to discover motions it never learned")
    t.add_argument("--device", default="cpu", help="torch device of the policy update; 'cuda' under torchrun is "
                   "this rank's GPU (the environment itself runs on the CPU)")
    t.add_argument("--threads", type=int, default=None, help="torch and physics threads (default: the config's nthread)")
    t.add_argument("--set", nargs="*", default=[], metavar="SECTION.KEY=VALUE",
                   help="override config values, e.g. ppo.num_learning_epochs=2 (checked like the file)")
    sub.choices["export"].add_argument("--checkpoint", required=True)
    args = ap.parse_args(argv)
    cfg = load_config(args.config, getattr(args, "num_envs", None), getattr(args, "set", []))
    if args.cmd == "export":
        m = export(pathlib.Path(args.checkpoint), pathlib.Path(args.out), cfg, pathlib.Path(args.fld), args.data)
        print(f"exported iteration {m['training']['iteration']} to {args.out}")
        return 0
    from .distributed import Runner, device_for, parameter_digest, rank_and_world

    rank, _, world = rank_and_world()  # torchrun --nproc_per_node N: N ranks, each its own envs and seed
    seed = args.seed + rank
    torch.manual_seed(seed)
    if args.threads:
        torch.set_num_threads(args.threads)
        cfg["env"]["nthread"] = args.threads
    env = make_env(cfg, pathlib.Path(args.fld), args.data, seed)
    out = pathlib.Path(args.out)
    if rank == 0:
        out.mkdir(parents=True, exist_ok=True)
        (out / "config.json").write_text(json.dumps(dict(cfg, distributed={"world_size": world}), indent=1))
    runner = Runner(env, runner_config(cfg), log_dir=str(out), device=device_for(args.device))
    if args.resume:
        slim = resume(runner, args.resume)
        print(f"resumed from {args.resume} at iteration {runner.current_learning_iteration}"
              + (f" (weights only: new optimizer state, learning rate {SLIM_RESUME_LR})" if slim else ""))
    if args.reset_std is not None:
        if not args.resume:
            ap.error("--reset-std only applies with --resume")
        dist = runner.alg.actor.distribution
        with torch.no_grad():
            dist.std_param.fill_(args.reset_std)
        print(f"action noise std reset to {args.reset_std}")
    runner.learn(args.iterations, init_at_random_ep_len=not args.resume)
    if world > 1:
        print(f"rank {rank}/{world}: seed {seed}, actor parameters {parameter_digest(runner.alg.actor)}", flush=True)
        torch.distributed.destroy_process_group()
    return 0


if __name__ == "__main__":
    sys.exit(main())
