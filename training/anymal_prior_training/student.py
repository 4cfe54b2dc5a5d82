"""The student: distillation from the high-level teacher, and its export (ONNX + manifest).

  python -m anymal_prior_training.student train --teacher runs/highlevel/a/model_3000.pt --out runs/student/a [--iterations 300]
  python -m anymal_prior_training.student export --checkpoint runs/student/a/model_300.pt --out training/artifacts/student
  python -m anymal_prior_training.student export-random --lowlevel training/artifacts/lowlevel --out runs/student_random

``train`` runs rsl-rl's Distillation (``distillation.py``) on the teacher's environment in the
student's form, with the noise of ``configs/student.yaml``. ``export-random`` writes a randomly
initialised student with a complete, checked manifest, labelled untrained: it exists so that the
policy node's goal control, its checks and its tests run without a trained one.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib
import sys

import torch

from anymal_prior_policy.extero_noise import ExteroNoiseConfig
from anymal_prior_policy.foot_scan import RingPattern
from anymal_prior_policy.manifest import load_manifest, sha256
from anymal_prior_policy.observations import PROPRIO, student_policy
from anymal_prior_policy.runtime import STUDENT_FORMAT, student_expectations
from anymal_prior_policy.sparse_lidar import SparseCone
from anymal_prior_sim.params import ConfigError, Spec, read_yaml_mapping, validate

from . import config as cfgmod
from .checkpoints import load_checkpoint
from .models.student import StudentPolicy, export_onnx

REPO = pathlib.Path(__file__).resolve().parents[2]

STUDENT_SCHEMA = {
    "gradient_length": Spec(int, 1, 10000), "learning_rate": Spec(float, 0.0, 1.0),
    "num_learning_epochs": Spec(int, 1, 100), "num_steps_per_env": Spec(int, 1, 10000),
    "max_grad_norm": Spec(float, 0.0, 1e6), "gru_hidden": Spec(int, 1, 4096), "gru_layers": Spec(int, 1, 8),
    "head_dims": Spec(list, 1, 8192, item=int, min_len=1), "save_interval": Spec(int, 1, 100000),
    "action_noise_std": Spec(float, 0.0, 10.0),
    "reconstruction_weight": Spec(float, 0.0, 1000.0), "reconstruction_dims": Spec(list, 1, 8192, item=int, min_len=1),
}
PROPRIO_SCHEMA = {t.name: Spec(float, 0.0, 10.0) for t in PROPRIO}
EXTERO_SCHEMA = {f.name: Spec(float, 0.0, 10.0) for f in dataclasses.fields(ExteroNoiseConfig)}


def load_config(path: str | pathlib.Path, num_envs: int | None = None, overrides: list[str] = ()) -> dict:
    """The student config with the teacher's config it names (its env, with env_overrides);
    ``overrides``: ``student.KEY=VALUE`` items, or ``env.KEY=VALUE`` on top of env_overrides (``train --set``:
    a teacher trained with ``--set env.swing_fold=0.3`` is distilled with the same item)."""
    from .highlevel import load_config as load_teacher_config

    path = pathlib.Path(path)
    raw = read_yaml_mapping(path)
    if set(raw) != {"teacher_config", "env_overrides", "student", "noise"}:
        raise ConfigError(f"{path}: expected exactly the keys teacher_config, env_overrides, student, noise")
    tpath = pathlib.Path(raw["teacher_config"])
    env_items = [item for item in overrides if item.startswith("env.")]
    teacher = load_teacher_config(tpath if tpath.is_absolute() else REPO / tpath, num_envs,
                                  [f"env.{k}={json.dumps(v)}" for k, v in (raw["env_overrides"] or {}).items()]
                                  + env_items)
    for item in (item for item in overrides if not item.startswith("env.")):
        cfgmod.set_override(raw, item, sections=("student",))
    noise = raw["noise"]
    if not isinstance(noise, dict) or set(noise) != {"proprio", "extero", "cone_period_steps"}:
        raise ConfigError(f"{path}: noise: expected the keys proprio, extero, cone_period_steps")
    return {"teacher": teacher, "student": validate(raw["student"], STUDENT_SCHEMA, f"{path}: student"),
            "noise": {"proprio": validate(noise["proprio"], PROPRIO_SCHEMA, f"{path}: noise.proprio"),
                      "extero": validate(noise["extero"], EXTERO_SCHEMA, f"{path}: noise.extero"),
                      "cone_period_steps": Spec(int, 1, 1000).check("noise.cone_period_steps", noise["cone_period_steps"])}}


def make_env(cfg: dict, seed: int = 0):
    from .envs.highlevel_env import StudentObservation
    from .highlevel import make_env as make_teacher_env

    obs = StudentObservation(dict(cfg["noise"]["proprio"]), ExteroNoiseConfig(**cfg["noise"]["extero"]),
                             cfg["noise"]["cone_period_steps"])
    return make_teacher_env(cfg["teacher"], seed, student=obs)


def make_runner(cfg: dict, env, log_dir: str | None):
    from rsl_rl.runners import DistillationRunner

    from .distillation import RECONSTRUCTED, distillation_config

    latent_start = env.student_layout.slices()["latent"].start
    teacher = env.layout.slices()
    index = [i for name in RECONSTRUCTED for i in range(teacher[name].start, teacher[name].stop)]
    return DistillationRunner(env, distillation_config(cfg, env.prior.fab_std.tolist(), latent_start, index),
                              log_dir=log_dir, device="cpu")


def export(model: StudentPolicy, lowlevel: pathlib.Path, out: pathlib.Path, trained: str,
           start_motion: str = "walk_forward") -> dict:
    out.mkdir(parents=True, exist_ok=True)
    export_onnx(model, str(out / "student.onnx"))
    ll = load_manifest(lowlevel)
    scan_points, cone = 4 * RingPattern().points_per_foot, SparseCone()
    channels = int(ll["fld"]["latent_channels"])
    manifest = {
        "format": STUDENT_FORMAT,
        "files": {"policy": {"path": "student.onnx", "sha256": sha256(out / "student.onnx")}},
        **student_expectations(scan_points, cone.size, channels),
        "start_motion": start_motion_name(ll, start_motion),
        "gru": {"hidden": model.hidden, "layers": model.layers, "inputs": ["obs", "h_in"], "outputs": ["action", "h_out"]},
        "lowlevel": {"policy_sha256": ll["files"]["policy"]["sha256"], "fld_sha256": ll["files"]["fld"]["sha256"]},
        "perception": {"ring_radii": list(RingPattern().radii), "ring_counts": list(RingPattern().counts),
                       "sparse": {"num_azimuth": cone.num_azimuth, "num_elevation": cone.num_elevation,
                                  "elevation_deg": [cone.elevation_min_deg, cone.elevation_max_deg],
                                  "max_range": cone.max_range}},
        "trained": trained,
    }
    (out / "manifest.json").write_text(json.dumps(manifest, indent=1))
    return manifest


def start_motion_name(lowlevel_manifest: dict, pattern: str) -> str:
    """The first of the prior's motions whose name holds ``pattern``, as the environment picks its
    nominal (``env.nominal_motion``): the motion whose start latent a reset student runs from."""
    names = [m["name"] for m in lowlevel_manifest["motions"] if pattern in m["name"]]
    if not names:
        raise ValueError(f"start motion {pattern!r} names none of the prior's motions")
    return names[0]


def load_student(checkpoint: str | pathlib.Path, cfg: dict, env) -> StudentPolicy:
    """A distillation checkpoint's student as the exported module (rsl-rl's RNNModel, rebuilt and
    loaded, then copied weight for weight)."""
    from .distillation import load_student_state

    runner = make_runner(cfg, env, None)
    ck = load_checkpoint(checkpoint, ("student_state_dict",))
    load_student_state(runner.alg.student, ck["student_state_dict"])  # the decoder, if any, is not exported
    return StudentPolicy.from_rsl_rl(runner.alg.student)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("train", help="distil a teacher checkpoint into the student")
    t.add_argument("--config", default=str(cfgmod.CONFIG_DIR / "student.yaml"))
    t.add_argument("--teacher", required=True, help="the teacher's PPO checkpoint (actor weights)")
    t.add_argument("--out", required=True)
    t.add_argument("--iterations", type=int, default=300)
    t.add_argument("--num-envs", type=int, default=None)
    t.add_argument("--threads", type=int, default=1)
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--set", nargs="*", default=[], metavar="SECTION.KEY=VALUE",
                   help="override student. values, or the teacher's env. values (its run's own --set, e.g. env.swing_fold)")
    t.add_argument("--resume", default=None, help="a distillation checkpoint whose student (and optimizer) to continue; the teacher is --teacher")
    x = sub.add_parser("export", help="a distillation checkpoint's student -> ONNX + manifest, and the checkpoint weights only")
    x.add_argument("--config", default=str(cfgmod.CONFIG_DIR / "student.yaml"))
    x.add_argument("--checkpoint", required=True)
    x.add_argument("--out", required=True)
    r = sub.add_parser("export-random", help="a randomly initialised student (for tests and the node's plumbing)")
    r.add_argument("--lowlevel", required=True, help="the low-level export it is paired with")
    r.add_argument("--out", required=True)
    r.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    if args.cmd == "export-random":
        torch.manual_seed(args.seed)
        ll = load_manifest(pathlib.Path(args.lowlevel))
        model = StudentPolicy(student_policy(latent_channels=int(ll["fld"]["latent_channels"])).size)
        m = export(model, pathlib.Path(args.lowlevel), pathlib.Path(args.out), trained="no: random initialisation")
        print(f"wrote an UNTRAINED student ({m['observation_size']} inputs) to {args.out}")
        return 0
    if args.cmd == "export":
        cfg = load_config(args.config, num_envs=1)
        env = make_env(cfg)
        model = load_student(args.checkpoint, cfg, env)
        prior = pathlib.Path(cfg["teacher"]["env"]["prior"])
        m = export(model, prior if prior.is_absolute() else REPO / prior, pathlib.Path(args.out),
                   trained=f"distilled: {args.checkpoint}", start_motion=cfg["teacher"]["env"]["nominal_motion"])
        # beside the export, the checkpoint without its optimizer: what ships, to resume or evaluate from
        from .checkpoints import weights_only

        ck = load_checkpoint(args.checkpoint, ("student_state_dict", "teacher_state_dict"))
        torch.save(weights_only(ck), pathlib.Path(args.out) / "checkpoint.pt")
        print(f"wrote the student ({m['observation_size']} inputs) and its weights-only checkpoint.pt from "
              f"{args.checkpoint} to {args.out}")
        return 0
    torch.manual_seed(args.seed)
    torch.set_num_threads(args.threads)
    cfg = load_config(args.config, args.num_envs, args.set)
    cfg["teacher"]["env"]["nthread"] = args.threads
    env = make_env(cfg, args.seed)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "config.json").write_text(json.dumps({**cfg, "teacher_checkpoint": args.teacher}, indent=1))
    runner = make_runner(cfg, env, str(out))
    # rsl-rl's load unpickles: each file is first checked to load as weights only
    load_checkpoint(args.teacher, ("actor_state_dict",))
    from .highlevel import check_action_settings, keep_run_state, restore_curriculum

    check_action_settings(args.teacher, cfg["teacher"])  # the teacher's labels mean what it trained them to
    keep_run_state(runner, env)  # its checkpoints carry the student's curriculum levels, as the teacher's do
    if args.resume:  # the student (and its optimizer) goes on; the teacher is --teacher's, a newer one or the same
        from .distillation import DECODER_PREFIX, load_student_state

        ck = load_checkpoint(args.resume, ("student_state_dict", "teacher_state_dict"))
        slim = "optimizer_state_dict" not in ck  # a shipped weights-only checkpoint: a fresh optimizer
        load_student_state(runner.alg.student, ck["student_state_dict"])
        had_decoder = any(k.startswith(DECODER_PREFIX) for k in ck["student_state_dict"])
        if not slim and had_decoder == (runner.alg.student.decoder is not None):  # the same parameters: it goes on
            runner.alg.optimizer.load_state_dict(ck["optimizer_state_dict"])
        runner.current_learning_iteration = int(ck["iter"])
        types = restore_curriculum(env, args.resume)  # none from checkpoints written before they carried them
        print(f"resumed the student from {args.resume} at iteration {runner.current_learning_iteration}"
              + (f"; curriculum levels of {', '.join(types)} restored" if types else "; curriculum from its first levels"))
    runner.load(args.teacher)  # a PPO checkpoint: rsl-rl loads its actor as the teacher, nothing else
    runner.learn(args.iterations, init_at_random_ep_len=not args.resume)
    return 0


if __name__ == "__main__":
    sys.exit(main())
