"""Evaluate an exported low-level policy on flat ground: every library motion, with per-frame and
with propagated latents, and a motion-switch sequence.

  python -m anymal_prior_training.eval_lowlevel --policy training/artifacts/lowlevel --out runs/eval_lowlevel

Every clip is played for --seconds from its first frame with the robot started on the reference, no
pushes, friction 1, no payload, no latent noise: once with the encoder's per-frame latent, once with
the latent propagated from the encoded start (``anymal_prior_policy/latent.py``, what a runtime does).
Writes coverage.png (achieved body-frame vx, vy and yaw rate against each motion's reference),
joints_<motion>.png, transition.png and metrics.json: per motion and latent mode the reference and
achieved twist (mean over the last seconds - 1 s), joint RMSE, base drift and falls.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

from anymal_prior_policy.manifest import check_manifest, load_manifest  # noqa: E402
from anymal_prior_policy.onnx_policy import OnnxPolicy  # noqa: E402
from anymal_prior_sim import robot as R  # noqa: E402

from . import config as cfgmod  # noqa: E402
from .envs.backend import base_frame  # noqa: E402
from .lowlevel import load_config, make_env, make_library, runtime_expectations  # noqa: E402

TRANSITION = ("turn", "forward", "stand")  # motion kinds, commanded in turn without a reset


def load_policy(folder: pathlib.Path, env) -> tuple[OnnxPolicy, dict]:
    """The exported ONNX policy, after its manifest has been checked against this environment."""
    manifest = load_manifest(folder)
    check_manifest(manifest, runtime_expectations(env))
    return OnnxPolicy(pathlib.Path(folder) / manifest["files"]["policy"]["path"]), manifest


def start_motions(env, clips: np.ndarray, propagated: np.ndarray) -> None:
    """Every robot on the first frame of its clip, started on the reference, with the per-frame latent
    or (``propagated`` True) the one propagated from the encoded start."""
    ids = np.arange(env.num_envs)
    env.clip[:] = clips
    env.frame[:] = 0
    env.reset_envs_to(ids)
    for flag in (False, True):
        sel = ids[propagated == flag]
        if len(sel):
            env.set_reference(sel, env.clip[sel].copy(), env.frame[sel].copy(), propagated=flag)


def run(env, policy, steps: int, switch: dict[int, np.ndarray] | None = None) -> dict[str, np.ndarray]:
    rec = {k: [] for k in ("q", "q_ref", "q_dec", "v", "w", "pos", "contact", "saturated", "fell")}
    obs = env.get_observations()
    alive = np.ones(env.num_envs, bool)
    for t in range(steps):
        if switch and t in switch:
            env.set_reference(np.arange(env.num_envs), switch[t], np.zeros(env.num_envs, dtype=np.int64))
            obs = env.get_observations()
        act = torch.from_numpy(policy(obs["policy"].numpy()))
        obs, _, done, extras = env.step(act)
        fell = done.numpy() & ~extras["time_outs"].numpy()
        alive &= ~fell
        base = base_frame(env.state)
        rec["q"].append(env.state["joint_pos"])
        rec["q_ref"].append(env.lib.reference(env.clip, env.frame)["joint_pos"])
        dec = env.lib.decoded_joint_pos(env.latent_params())
        rec["q_dec"].append(dec if dec is not None else np.full((env.num_envs, 12), np.nan))
        rec["v"].append(base["lin_vel"])
        rec["w"].append(base["ang_vel"][:, 2])
        rec["pos"].append(env.state["qpos"][:, :2])
        rec["contact"].append(env.state["foot_force"] > 1.0)
        rec["saturated"].append(env.state["torque_saturated"])
        rec["fell"].append(~alive)
    return {k: np.array(v) for k, v in rec.items()}


def eval_config(seconds: float) -> dict:
    cfg = load_config(cfgmod.CONFIG_DIR / "lowlevel_run.yaml")
    cfg["env"].update(push_max_vel=0.0, friction_range=[1.0, 1.0], payload_range=[0.0, 0.0], reset_yaw_range=0.0,
                      episode_length_s=seconds + 1.0, switch_interval_s=[0.0, 0.0], latent_noise_phase=0.0,
                      latent_noise_fab=0.0, propagated_fraction=0.0,
                      max_heading_error=0.0, max_position_error=0.0)  # a deviation is measured, not ended
    return cfg


def evaluate(policy_dir: pathlib.Path, out: pathlib.Path, fld: pathlib.Path, data: str | None, seconds: float,
             switch_s: float) -> dict:
    cfg = eval_config(max(seconds, switch_s * len(TRANSITION)))
    lib = make_library(fld, data)
    n = len(lib)
    env = make_env(dict(cfg, env=dict(cfg["env"], num_envs=2 * n)), fld, data, library=lib)
    policy, manifest = load_policy(policy_dir, env)
    ids = np.arange(2 * n)
    start_motions(env, ids % n, ids >= n)
    steps = int(round(seconds / env.dt))
    rec = run(env, policy, steps)
    out.mkdir(parents=True, exist_ok=True)
    settle = int(round(1.0 / env.dt))
    metrics = {"policy": str(policy_dir), "iteration": manifest.get("training", {}).get("iteration"), "seconds": seconds,
               "synthetic_motion_data": manifest.get("synthetic_motion_data"), "motions": {}}
    for k in range(2 * n):
        c = lib.clips[k % n]
        mode = "per_frame" if k < n else "propagated"
        ok = ~rec["fell"][:, k]
        err = rec["q"][:, k] - rec["q_ref"][:, k]
        late = slice(settle, None)
        ref = [float(c.base_lin_vel[:, 0].mean()), float(c.base_lin_vel[:, 1].mean()), float(c.base_ang_vel[:, 2].mean())]
        got = [float(rec["v"][late, k, 0].mean()), float(rec["v"][late, k, 1].mean()), float(rec["w"][late, k].mean())]
        drift = float(np.linalg.norm(rec["pos"][-1, k] - rec["pos"][settle, k]) / max((steps - settle) * env.dt, 1e-9))
        entry = metrics["motions"].setdefault(c.name, {"kind": (c.extra or {}).get("kind", ""), "gait": c.gait,
                                                       "reference_twist": ref})
        entry[mode] = {"twist": got, "joint_rmse_rad": float(np.sqrt((err[ok] ** 2).mean())) if ok.any() else None,
                       "base_drift_mps": drift, "fell": bool(rec["fell"][-1, k]), **_error_split(rec, k, settle)}
    _coverage_plot(metrics, out / "coverage.png", manifest.get("synthetic_motion_data"))
    t = np.arange(steps) * env.dt
    for kind in ("forward", "turn", "stand"):
        ks = [k for k in range(n) if (lib.clips[k].extra or {}).get("kind") == kind]
        if ks:
            _joint_plot(t, rec, ks[0], n + ks[0], out / f"joints_{lib.clips[ks[0]].name}.png", lib.clips[ks[0]].name)
    metrics["transition"] = _transition(cfg, fld, data, lib, policy, switch_s, out)
    metrics["summary"] = summarise(metrics)
    (out / "metrics.json").write_text(json.dumps(metrics, indent=1))
    (out / "coverage.md").write_text(coverage_table(metrics))
    return metrics


SPLIT_KEYS = ("joint_bias_rad", "joint_rmse_unbiased_rad", "joint_amplitude_ratio", "latent_floor_rad",
              "joint_rmse_to_decoded_rad", "torque_saturated", "torque_saturated_worst_joint",
              "peak_joint_speed_ratio", "reference_peak_joint_speed_ratio")


def _error_split(rec: dict, k: int, settle: int) -> dict:
    """Where the joint error comes from, after the first second: a constant per-joint offset (the
    pose held differs) or the motion itself (``unbiased``), how large the motion is against the
    reference's (``amplitude_ratio``, std of q over std of q_ref, joints with a moving reference), and
    how well the latent the policy saw describes the reference at all (``latent_floor``: the FLD
    decoder's joint positions from that latent against the clip's; ``to_decoded``: the robot's
    against the decoder's), and whether the motor could have done more (``torque_saturated``: the share
    of physics steps, over joints, whose torque the speed-torque envelope clipped; the robot's and the
    reference's peak joint speed, over a control step, against ``robot.VELOCITY_LIMIT``)."""
    ok = ~rec["fell"][settle:, k]
    if not ok.any():
        return dict.fromkeys(SPLIT_KEYS)
    q, ref = rec["q"][settle:, k][ok], rec["q_ref"][settle:, k][ok]
    err = q - ref
    bias = err.mean(0)
    moving = ref.std(0) > 1e-3
    ratio = float((q.std(0)[moving] / ref.std(0)[moving]).mean()) if moving.any() else None
    dec = rec["q_dec"][settle:, k][ok]
    floor = float(np.sqrt(((dec - ref) ** 2).mean())) if np.isfinite(dec).all() else None
    to_dec = float(np.sqrt(((q - dec) ** 2).mean())) if floor is not None else None
    sat = rec["saturated"][settle:, k][ok]  # [T, 12]: share of physics steps the motor envelope clipped
    return {"joint_bias_rad": float(np.sqrt((bias ** 2).mean())),  # the keys are SPLIT_KEYS
            "joint_rmse_unbiased_rad": float(np.sqrt(((err - bias) ** 2).mean())), "joint_amplitude_ratio": ratio,
            "latent_floor_rad": floor, "joint_rmse_to_decoded_rad": to_dec,
            "torque_saturated": float(sat.mean()), "torque_saturated_worst_joint": float(sat.mean(0).max()),
            "peak_joint_speed_ratio": _peak_speed(q), "reference_peak_joint_speed_ratio": _peak_speed(ref)}


def _peak_speed(q: np.ndarray) -> float:
    """Largest joint speed over one control step [T, 12], as a share of the motor's velocity limit."""
    return float(np.abs(np.diff(q, axis=0)).max() / R.Timing().control_dt / R.VELOCITY_LIMIT) if len(q) > 1 else 0.0


def coverage_table(m: dict) -> str:
    """The command-coverage table (markdown): per motion, reference and achieved twist, RMSE, falls."""
    rows = ["| motion (SYNTHETIC) | reference vx, vy, wz | per-frame latent: vx, vy, wz / RMSE rad / fell | "
            "propagated latent: vx, vy, wz / RMSE rad / fell |", "| --- | --- | --- | --- |"]
    for name, r in sorted(m["motions"].items(), key=lambda kv: (kv[1]["kind"], kv[0])):
        cells = []
        for mode in ("per_frame", "propagated"):
            e = r[mode]
            rm = f"{e['joint_rmse_rad']:.3f}" if e["joint_rmse_rad"] is not None else "-"
            cells.append(f"{e['twist'][0]:+.2f}, {e['twist'][1]:+.2f}, {e['twist'][2]:+.2f} / {rm} / {'**fell**' if e['fell'] else 'no'}")
        t = r["reference_twist"]
        rows.append(f"| {name.replace('synthetic_', '')} | {t[0]:+.2f}, {t[1]:+.2f}, {t[2]:+.2f} | {cells[0]} | {cells[1]} |")
    return "\n".join(rows) + "\n"


def summarise(m: dict) -> dict:
    """The issue's targets, measured: turning both ways, standing drift, backward speed, walk/trot RMSE,
    propagated vs per-frame RMSE, falls."""
    rows = m["motions"].values()
    out = {}
    for mode in ("per_frame", "propagated"):
        ok = [r for r in rows if r.get(mode) and not r[mode]["fell"]]
        out[mode] = {
            "falls": sum(bool(r[mode]["fell"]) for r in rows if r.get(mode)),
            "max_yaw_rate_left": max([r[mode]["twist"][2] for r in ok], default=None),
            "max_yaw_rate_right": min([r[mode]["twist"][2] for r in ok], default=None),
            "max_backward_speed": -min([r[mode]["twist"][0] for r in ok], default=0.0),
            "stand_drift_mps": [r[mode]["base_drift_mps"] for r in rows if r["kind"] == "stand"],
            "forward_joint_rmse": _by_gait(ok, mode, "joint_rmse_rad"),
            "forward_joint_amplitude_ratio": _by_gait(ok, mode, "joint_amplitude_ratio"),
            "forward_joint_bias_rad": _by_gait(ok, mode, "joint_bias_rad"),
            "stand_joint_bias_rad": [r[mode].get("joint_bias_rad") for r in ok if r["kind"] == "stand"],
            "forward_latent_floor_rad": _by_gait(ok, mode, "latent_floor_rad"),
            "forward_torque_saturated": _by_gait(ok, mode, "torque_saturated"),
            "mean_latent_floor_rad": _mean([r[mode].get("latent_floor_rad") for r in ok]),
            "mean_joint_rmse": float(np.mean([r[mode]["joint_rmse_rad"] for r in ok])) if ok else None,
        }
    return out


def _by_gait(rows: list, mode: str, key: str) -> dict:
    """Per gait, the mean of ``key`` over its straight-ahead clips (a gait may have several speeds)."""
    gaits = sorted({r["gait"] for r in rows if r["kind"] == "forward"})
    return {g: _mean([r[mode].get(key) for r in rows if r["kind"] == "forward" and r["gait"] == g]) for g in gaits}


def _mean(xs: list) -> float | None:
    xs = [x for x in xs if x is not None]
    return float(np.mean(xs)) if xs else None


def _coverage_plot(m: dict, path: pathlib.Path, synthetic: bool) -> None:
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.4))
    for j, (ax, label) in enumerate(zip(axes, ("vx [m/s]", "vy [m/s]", "yaw rate [rad/s]"))):
        for mode, marker, color in (("per_frame", "o", "C0"), ("propagated", "x", "C1")):
            ref = [r["reference_twist"][j] for r in m["motions"].values() if r.get(mode)]
            got = [r[mode]["twist"][j] for r in m["motions"].values() if r.get(mode)]
            fell = [r[mode]["fell"] for r in m["motions"].values() if r.get(mode)]
            ax.scatter(ref, got, marker=marker, color=color, label=f"{mode.replace('_', '-')} latent")
            ax.scatter([a for a, f in zip(ref, fell) if f], [b for b, f in zip(got, fell) if f], s=120,
                       facecolors="none", edgecolors="red")
        lim = max(1e-3, max(abs(v) for r in m["motions"].values() for v in [r["reference_twist"][j]]) * 1.2)
        ax.plot([-lim, lim], [-lim, lim], "k--", lw=0.8)
        ax.set(xlabel=f"reference {label}", ylabel=f"achieved {label}")
    axes[0].legend(fontsize=8)
    fig.suptitle("command coverage: achieved body-frame twist vs each library motion's reference (red rings: fell)"
                 + (" (SYNTHETIC references)" if synthetic else ""))
    fig.tight_layout()
    fig.savefig(path, dpi=75)
    plt.close(fig)


def _joint_plot(t, rec, k_frame: int, k_prop: int, path: pathlib.Path, name: str) -> None:
    fig, axes = plt.subplots(4, 3, figsize=(14, 9), sharex=True)
    for j, ax in enumerate(axes.ravel()):
        ax.plot(t, rec["q_ref"][:, k_frame, j], "k--", lw=1, label="reference")
        ax.plot(t, rec["q"][:, k_frame, j], "C0", lw=1, label="per-frame latent")
        ax.plot(t, rec["q"][:, k_prop, j], "C1", lw=1, label="propagated latent")
        ax.set_title(R.JOINT_NAMES[j], fontsize=8)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"{name}: actual vs reference joint positions")
    fig.tight_layout()
    fig.savefig(path, dpi=65)
    plt.close(fig)


def _transition(cfg, fld, data, lib, policy, switch_s: float, out: pathlib.Path) -> dict:
    """turn -> walk forward -> stand on one robot with propagated latents, switching the command only."""
    kinds = [(lib.clips[k].extra or {}).get("kind") for k in range(len(lib))]
    walk_first = sorted(range(len(lib)), key=lambda k: lib.clips[k].gait != "walk")  # a walk where there is one
    seq = [next((k for k in walk_first if kinds[k] == kind), None) for kind in TRANSITION]
    if None in seq:
        return {"skipped": f"the library lacks one of the kinds {TRANSITION}"}
    env1 = make_env(dict(cfg, env=dict(cfg["env"], num_envs=1)), fld, data, library=lib)
    start_motions(env1, np.array([seq[0]]), np.array([True]))
    every = int(round(switch_s / env1.dt))
    sw = {i * every: np.array([c]) for i, c in enumerate(seq)}
    orig = env1.set_reference
    env1.set_reference = lambda ids, clip, frame, propagated=True: orig(ids, clip, frame, propagated)  # noqa: E731
    tr = run(env1, policy, every * len(seq), sw)
    tt = np.arange(len(tr["q"])) * env1.dt
    fig, axes = plt.subplots(2, 1, figsize=(11, 5), sharex=True)
    axes[0].plot(tt, tr["v"][:, 0, 0], label="vx")
    axes[0].plot(tt, tr["v"][:, 0, 1], label="vy")
    axes[0].plot(tt, tr["w"][:, 0], label="yaw rate")
    axes[0].legend(fontsize=8)
    axes[1].plot(tt, tr["q"][:, 0] - tr["q_ref"][:, 0], lw=0.6)
    axes[1].set(xlabel="time [s]", ylabel="joint error [rad]")
    for i in range(1, len(seq)):
        for ax in axes:
            ax.axvline(i * switch_s, color="grey", lw=0.5)
    fig.suptitle(" -> ".join(lib.clips[c].name for c in seq) + " (propagated latents)", fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "transition.png", dpi=70)
    plt.close(fig)
    err = tr["q"][:, 0] - tr["q_ref"][:, 0]
    ok = ~tr["fell"][:, 0]
    return {"sequence": [lib.clips[c].name for c in seq], "fell": bool(tr["fell"][-1, 0]),
            "joint_rmse_rad": float(np.sqrt((err[ok] ** 2).mean())) if ok.any() else None}


def manifest_fld(policy_dir: pathlib.Path) -> pathlib.Path:
    """The FLD folder the export names (its ``files.fld.path``, relative to the export): the one the
    policy was trained with, so an evaluation does not fall back on whichever FLD is the default now."""
    return (policy_dir / load_manifest(policy_dir)["files"]["fld"]["path"]).parent


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--fld", default=None, help="FLD run folder; default: the one the export's manifest names")
    ap.add_argument("--data", default=None)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--switch", type=float, default=4.0)
    args = ap.parse_args(argv)
    policy = pathlib.Path(args.policy)
    fld = pathlib.Path(args.fld) if args.fld else manifest_fld(policy)
    m = evaluate(policy, pathlib.Path(args.out), fld, args.data, args.seconds, args.switch)
    print(coverage_table(m))
    print(json.dumps(m["summary"], indent=1))
    print(f"transition: {m['transition']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
