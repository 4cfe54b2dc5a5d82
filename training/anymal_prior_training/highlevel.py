"""Train the high-level teacher on the frozen prior (PPO from rsl-rl-lib): the paper's task training.

  python -m anymal_prior_training.highlevel train --out runs/highlevel/a [--iterations 500] [--resume CKPT]
  python -m anymal_prior_training.highlevel train --out runs/highlevel/m --minimal-rewards
  python -m anymal_prior_training.highlevel export --checkpoint runs/highlevel/a/model_500.pt --out training/artifacts/teacher

The prior is the export ``env.prior`` names (its manifest is checked and its torch weights are
compared with its ONNX graph before anything runs). TensorBoard logs and checkpoints go to --out,
every ``ppo.save_interval`` iterations.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import platform
import sys

import mujoco
import numpy as np
import torch

from anymal_prior_policy.manifest import sha256
from anymal_prior_policy.observations import HIGHLEVEL_ACTION
from anymal_prior_sim import robot as R

from anymal_prior_sim.params import ConfigError, Spec, read_yaml_mapping, validate

from . import config as cfgmod
from .envs.frozen_prior import FrozenPrior
from .envs.highlevel_env import LATENT_SIZE, HighLevelEnv, StudentObservation
from .checkpoints import CheckpointError, load_checkpoint, weights_only
from .lowlevel import PPO_SCHEMA, git_commit, resume, runner_config
from .models.encoded_mlp import ENCODERS_SPEC
from .residual_head import scale_residual_head_lr

TEACHER_FORMAT = "anymal_prior.teacher_policy/1"

REPO = pathlib.Path(__file__).resolve().parents[2]

ENV_SCHEMA = {
    "num_envs": Spec(int, 1, 65536), "nthread": Spec(int, 0, 256), "terrain": Spec(str),
    "difficulty": Spec(float, 0.0, 1.0), "seed": Spec(int, 0, 2**31 - 1), "prior": Spec(str),
    "nominal_motion": Spec(str), "latent_phase_scale": Spec(float, 0.0, 1.0), "residual_scale": Spec(float, 0.0, 10.0),
    "spawn_jitter": Spec(float, 0.0, 0.5),
    "clip_actions": Spec(float, 0.0, 1e6), "episode_length_s": Spec(float, 0.1, 3600.0),
    "goal_interval_s": Spec(float, 0.1, 3600.0), "goal_distance": Spec(list, 0.0, 100.0, item=float, min_len=2),
    "velocity_command": Spec(list, 0.0, 5.0, item=float, min_len=2),
    "friction_range": Spec(list, 0.0, 10.0, item=float, min_len=2), "payload_range": Spec(list, -50.0, 50.0, item=float, min_len=2),
    "push_interval_s": Spec(float, 0.0, 3600.0), "push_max_vel": Spec(float, 0.0, 10.0),
    "min_base_height": Spec(float, 0.0, 2.0), "max_tilt": Spec(float, 0.0, 1.0),
    "nominal": Spec(str, choices=("goal_steered", "walk_forward")), "curriculum": Spec(bool),
    "start_level": Spec(int, 0, 100), "curriculum_random_share": Spec(float, 0.0, 0.99), "reach_radius": Spec(float, 0.0, 10.0), "goal_margin": Spec(float, 0.0, 5.0),
    "tile_size": Spec(float, 2.0, 100.0), "worlds": Spec(str, choices=("tiles", "course")),
    "curriculum_levels": Spec(int, 1, 50), "step_height": Spec(list, 0.0, 1.0, item=float, min_len=2),
    "terrain_shares": Spec(dict), "swing_fold": Spec(float, 0.0, 1.0),
}
# The high-level's PPO settings: the low-level's, the latent and residual entries' action noise, the
# residual output rows' learning rate (residual_head.py), and the actor's and critic's input encoders
# (models/encoded_mlp.py; {}: the plain MLP).
HIGHLEVEL_PPO_SCHEMA = {**PPO_SCHEMA, "residual_noise_std": Spec(float, 0.0, 10.0), "latent_noise_std": Spec(float, 0.0, 10.0),
                        "residual_head_lr_scale": Spec(float, 0.01, 100.0),
                        "noise_correlation": Spec(float, 0.0, 0.999),
                        "noise_correlated_from": Spec(int, 0, 27), "encoders": ENCODERS_SPEC}


def load_config(path: str | pathlib.Path, num_envs: int | None = None, overrides: list[str] = (),
                minimal_rewards: bool = False) -> dict:
    path = pathlib.Path(path)
    raw = read_yaml_mapping(path)
    if set(raw) != {"env", "rewards", "rewards_minimal", "ppo"}:
        raise ConfigError(f"{path}: expected exactly the sections env, rewards, rewards_minimal, ppo")
    if num_envs is not None:
        raw["env"]["num_envs"] = num_envs
    table = "rewards_minimal" if minimal_rewards else "rewards"
    for item in overrides:
        cfgmod.set_override(raw, item, rewards=table)
    return {"env": validate(raw["env"], ENV_SCHEMA, f"{path}: env"), "rewards": raw[table],
            "ppo": validate(raw["ppo"], HIGHLEVEL_PPO_SCHEMA, f"{path}: ppo")}


def make_env(cfg: dict, seed: int = 0, threads: int = 1, student: StudentObservation | None = None) -> HighLevelEnv:
    prior = pathlib.Path(cfg["env"]["prior"])
    return HighLevelEnv(cfg, FrozenPrior(prior if prior.is_absolute() else REPO / prior, threads), seed=seed,
                        student=student)


def export(checkpoint: pathlib.Path, out: pathlib.Path, cfg: dict) -> dict:
    """The teacher's actor as ONNX, its manifest (what it observes and outputs, in which units, on
    which prior) and its weights without the optimizer state (to resume or distil from)."""
    from rsl_rl.runners import OnPolicyRunner

    load_checkpoint(checkpoint, ("actor_state_dict", "critic_state_dict"))  # refused here, not unpickled below
    check_action_settings(checkpoint, cfg)
    env = make_env(dict(cfg, env=dict(cfg["env"], num_envs=2, terrain="flat", curriculum=False)))
    runner = OnPolicyRunner(env, runner_config(cfg, "highlevel"), log_dir=None, device="cpu")
    infos = runner.load(str(checkpoint))
    out.mkdir(parents=True, exist_ok=True)
    runner.export_policy_to_onnx(str(out), "policy.onnx")
    ll = env.prior.runtime.manifest
    e, timing = cfg["env"], R.Timing()
    manifest = {
        "format": TEACHER_FORMAT,
        "files": {"policy": {"path": "policy.onnx", "sha256": sha256(out / "policy.onnx")}},
        "observation": env.layout.manifest(), "observation_size": env.layout.size, "joint_names": list(R.JOINT_NAMES),
        "action": {"terms": [{"name": n, "size": k} for n, k in HIGHLEVEL_ACTION],
                   "latent": f"per channel (phase shift in {e['latent_phase_scale']} cycles, f, a, b in fab_std) added to "
                             f"the {e['nominal']} nominal latent (envs/highlevel_env.py)",
                   "nominal": e["nominal"], "latent_phase_scale": e["latent_phase_scale"],
                   "fab_std": env.prior.fab_std.tolist(), "residual_scale": e["residual_scale"], "clip": e["clip_actions"],
                   "residual": f"residual_scale x the residual action, plus {e['swing_fold']} rad of swing fold on unloaded "
                               "legs (envs/swing_fold.py), in the prior's action units",
                   "swing_fold": e["swing_fold"]},
        "rates": {"policy_hz": 1.0 / timing.control_dt}, "actuation": R.Actuation().manifest(),
        "lowlevel": {"policy_sha256": ll["files"]["policy"]["sha256"], "fld_sha256": ll["files"]["fld"]["sha256"]},
        "training": {"config": cfg, "iteration": runner.current_learning_iteration, "checkpoint": checkpoint.name,
                     "commit": git_commit(), "infos": infos},
        "versions": {"python": platform.python_version(), "torch": torch.__version__, "mujoco": mujoco.__version__,
                     "numpy": np.__version__},
    }
    (out / "manifest.json").write_text(json.dumps(manifest, indent=1))
    torch.save(weights_only(load_checkpoint(checkpoint, ("actor_state_dict", "critic_state_dict"))), out / "checkpoint.pt")
    return manifest


def set_action_noise(runner, std: float, entries: slice, key: str) -> None:
    """Set the action noise std of the action ``entries`` at a run's start, fresh or resumed (0: keep
    the init or resumed one); ``key`` names the setting in errors."""
    if std <= 0.0:
        return
    dist = runner.alg.actor.distribution
    with torch.no_grad():
        if hasattr(dist, "std_param"):
            dist.std_param[entries] = std
        elif hasattr(dist, "log_std_param"):
            dist.log_std_param[entries] = float(np.log(std))
        else:
            raise ConfigError(f"{key}: the actor's distribution has no std parameter to set")


def set_residual_noise(runner, std: float) -> None:
    """The residual entries' noise (``ppo.residual_noise_std``). Per-step noise of init_noise_std 0.3
    moves a joint target by 0.03 rad (residual_scale 0.2 x action_scale 0.5), which barely changes a
    swing foot's path: too little to find the higher steps that stairs need."""
    set_action_noise(runner, std, slice(LATENT_SIZE, None), "ppo.residual_noise_std")


def set_latent_noise(runner, std: float) -> None:
    """The latent entries' noise (``ppo.latent_noise_std``). rsl-rl's adaptive schedule keeps the KL
    of an update near ``desired_kl``, and the KL of a mean shift d is d^2 / (2 std^2) an entry: with
    the latents' std at 0.14-0.3 (trained down from 0.3) nearly all of the budget goes to the latents'
    mean (tests/benchmarks/ppo_update_kl.py), and the residual means move about 0.001 rad an update.
    A larger latent std lets the schedule raise the learning rate for every output."""
    set_action_noise(runner, std, slice(0, LATENT_SIZE), "ppo.latent_noise_std")


def set_start_noise(runner, ppo: dict) -> None:
    """The action noise a run starts with, fresh or resumed: ``ppo.residual_noise_std`` and
    ``ppo.latent_noise_std`` (each 0: keep)."""
    set_residual_noise(runner, ppo["residual_noise_std"])
    set_latent_noise(runner, ppo["latent_noise_std"])


def prepare_updates(runner, ppo: dict) -> None:
    """What a run sets on rsl-rl's runner before it learns, fresh or resumed: the start noise
    (``set_start_noise``) and the residual output rows' learning rate (``ppo.residual_head_lr_scale``,
    ``residual_head.py``)."""
    set_start_noise(runner, ppo)
    scale_residual_head_lr(runner, ppo["residual_head_lr_scale"])


# The env settings that give a teacher's action its meaning (what a zero action runs, and the units):
# every checkpoint records them, and what evaluates, exports or distils it must run the same ones.
ACTION_SETTINGS = ("nominal", "swing_fold", "residual_scale", "latent_phase_scale")
# what checkpoints from before the record ran with, where it matters (none of them had a fold)
UNRECORDED = {"swing_fold": 0.0}


def action_settings(cfg: dict) -> dict:
    return {k: cfg["env"][k] for k in ACTION_SETTINGS}


# the units of the action: a resumed run may not change them (action_units converts a checkpoint)
UNIT_SETTINGS = ("residual_scale", "latent_phase_scale")


def changed_action_settings(checkpoint: str | pathlib.Path, cfg: dict) -> dict:
    """``{key: (recorded, config's)}`` for each action setting the config runs otherwise."""
    infos = load_checkpoint(checkpoint).get("infos") or {}
    recorded = infos.get("action", UNRECORDED) if isinstance(infos, dict) else UNRECORDED
    return {k: (v, cfg["env"][k]) for k, v in recorded.items() if k in ACTION_SETTINGS and cfg["env"][k] != v}


def check_action_settings(checkpoint: str | pathlib.Path, cfg: dict, keys: tuple[str, ...] = ACTION_SETTINGS) -> dict:
    """Refuses a config whose action settings (of ``keys``) differ from those the checkpoint trained
    with: its actions would silently mean something else (another nominal, another fold, other units).
    Returns the other changed settings (``changed_action_settings``), which it lets through."""
    changed = changed_action_settings(checkpoint, cfg)
    for key, (value, now) in changed.items():
        if key in keys:
            raise ConfigError(f"{checkpoint} was trained with env.{key}={value!r}; the config has "
                              f"{now!r} (pass --set env.{key}={value}"
                              + ("; python -m anymal_prior_training.action_units converts a checkpoint's residual units)"
                                 if key == "residual_scale" else ")"))
    return changed


def keep_run_state(runner, env: HighLevelEnv) -> None:
    """Every checkpoint the runner writes carries the curriculum's levels (rsl-rl's ``infos``; the
    export's weights-only checkpoint keeps them), so that a resumed run goes on where it stood, and
    the action settings it trained with (``check_action_settings``)."""
    save = runner.save

    def save_with_levels(path: str, infos: dict | None = None) -> None:
        extra = {"action": action_settings(env.cfg)}
        if env.curriculum is not None:
            extra["curriculum"] = env.curriculum.state()
        save(path, {**(infos or {}), **extra})

    runner.save = save_with_levels


def restore_curriculum(env: HighLevelEnv, checkpoint: str | pathlib.Path) -> list[str]:
    """The curriculum levels a checkpoint carries, if any (checkpoints from before they did: none,
    the levels start at 0..start_level). Returns the terrain types restored."""
    infos = load_checkpoint(checkpoint).get("infos") or {}
    if not isinstance(infos, dict) or "curriculum" not in infos:
        return []
    try:
        return env.restore_curriculum(infos["curriculum"])
    except ValueError as e:
        raise CheckpointError(f"{checkpoint}: {e}") from None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("train")
    t.add_argument("--config", default=str(cfgmod.CONFIG_DIR / "highlevel.yaml"))
    t.add_argument("--out", required=True)
    t.add_argument("--iterations", type=int, default=500)
    t.add_argument("--num-envs", type=int, default=None)
    t.add_argument("--resume", default=None, help="checkpoint to continue from")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--threads", type=int, default=None, help="torch and physics threads (default: the config's nthread)")
    t.add_argument("--minimal-rewards", action="store_true", help="the paper's minimal table (its extended experiment)")
    t.add_argument("--set", nargs="*", default=[], metavar="SECTION.KEY=VALUE", help="override env. or ppo. values, or rewards.TERM.PARAM of the reward table in use")
    x = sub.add_parser("export", help="a training checkpoint -> ONNX + manifest + weights-only checkpoint")
    x.add_argument("--checkpoint", required=True)
    x.add_argument("--config", default=str(cfgmod.CONFIG_DIR / "highlevel_run.yaml"))
    x.add_argument("--out", required=True)
    x.add_argument("--set", nargs="*", default=[], metavar="SECTION.KEY=VALUE",
                   help="override env. or ppo. values (the run's own --set, e.g. env.swing_fold)")
    args = ap.parse_args(argv)
    if args.cmd == "export":
        m = export(pathlib.Path(args.checkpoint), pathlib.Path(args.out), load_config(args.config, overrides=args.set))
        print(f"exported iteration {m['training']['iteration']} to {args.out}")
        return 0
    cfg = load_config(args.config, args.num_envs, args.set, args.minimal_rewards)
    torch.manual_seed(args.seed)
    if args.threads:
        torch.set_num_threads(args.threads)
        cfg["env"]["nthread"] = args.threads
    env = make_env(cfg, args.seed)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "config.json").write_text(json.dumps(cfg, indent=1))
    from rsl_rl.runners import OnPolicyRunner

    runner = OnPolicyRunner(env, runner_config(cfg, "highlevel"), log_dir=str(out), device="cpu")
    keep_run_state(runner, env)
    if args.resume:
        for key, (was, now) in check_action_settings(args.resume, cfg, UNIT_SETTINGS).items():  # a run's deliberate change (a fold)
            print(f"note: {args.resume} was trained with env.{key}={was!r}; this run trains with {now!r}")
        resume(runner, args.resume)
        types = restore_curriculum(env, args.resume)
        print(f"resumed from {args.resume} at iteration {runner.current_learning_iteration}"
              + (f"; curriculum levels of {', '.join(types)} restored" if types else ""))
    prepare_updates(runner, cfg["ppo"])
    runner.learn(args.iterations, init_at_random_ep_len=not args.resume)
    return 0


if __name__ == "__main__":
    sys.exit(main())
