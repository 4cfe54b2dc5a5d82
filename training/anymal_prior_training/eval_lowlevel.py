"""Evaluate an exported low-level policy on flat ground: each gait, and a transition sequence.

  python -m anymal_prior_training.eval_lowlevel --policy training/artifacts/lowlevel --out runs/eval_lowlevel

Each gait's middle-speed clip is played for --seconds with the robot started on the reference, no
pushes, friction 1, no payload; then one robot is commanded canter -> walk -> pace -> walk, switching
the reference (not the robot) every --switch seconds. Writes joints_<gait>.png (actual vs reference),
footfalls.png, transition.png and metrics.json (joint RMSE, base velocity error, falls per gait).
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

from anymal_prior_sim import robot as R  # noqa: E402

from . import config as cfgmod  # noqa: E402
from .lowlevel import MANIFEST_FORMAT, load_config, make_env, make_library  # noqa: E402

TRANSITION = ("canter", "walk", "pace", "walk")


def load_policy(folder: pathlib.Path, env) -> tuple[torch.jit.ScriptModule, dict]:
    manifest = json.loads((folder / "manifest.json").read_text())
    if manifest.get("format") != MANIFEST_FORMAT:
        raise ValueError(f"{folder}: manifest format {manifest.get('format')}, expected {MANIFEST_FORMAT}")
    if manifest["observation"] != env.policy_layout.manifest() or manifest["joint_names"] != list(R.JOINT_NAMES):
        raise ValueError(f"{folder}: the policy's observation layout or joint order differs from this environment's")
    return torch.jit.load(str(folder / manifest["policy_file"])), manifest


def run(env, policy, steps: int, switch: dict[int, np.ndarray] | None = None) -> dict[str, np.ndarray]:
    rec = {k: [] for k in ("q", "q_ref", "v", "v_ref", "contact", "fell", "clip")}
    obs = env.get_observations()
    alive = np.ones(env.num_envs, bool)
    for t in range(steps):
        if switch and t in switch:
            env.set_reference(np.arange(env.num_envs), switch[t], np.zeros(env.num_envs, dtype=np.int64))
            obs = env.get_observations()
        with torch.no_grad():
            act = policy(obs["policy"])
        obs, _, done, extras = env.step(act)
        fell = done.numpy() & ~extras["time_outs"].numpy()
        alive &= ~fell
        ref = env.lib.reference(env.clip, env.frame)
        base = env._base(env.state)
        rec["q"].append(env.state["joint_pos"])
        rec["q_ref"].append(ref["joint_pos"])
        rec["v"].append(base["lin_vel"])
        rec["v_ref"].append(ref["lin_vel"])
        rec["contact"].append(env.state["foot_force"] > 1.0)
        rec["fell"].append(~alive)
        rec["clip"].append(env.clip.copy())
    return {k: np.array(v) for k, v in rec.items()}


def evaluate(policy_dir: pathlib.Path, out: pathlib.Path, fld: pathlib.Path, data: str | None, seconds: float,
             switch_s: float) -> dict:
    cfg = load_config(cfgmod.CONFIG_DIR / "lowlevel.yaml")
    cfg["env"].update(push_max_vel=0.0, friction_range=[1.0, 1.0], payload_range=[0.0, 0.0], reset_yaw_range=0.0,
                      episode_length_s=max(seconds, switch_s * len(TRANSITION)) + 1.0)
    gaits = []
    lib = make_library(fld, data)
    for g in dict.fromkeys(lib.gaits):
        idx = [i for i, gg in enumerate(lib.gaits) if gg == g]
        gaits.append((g, idx[len(idx) // 2]))
    env = make_env(dict(cfg, env=dict(cfg["env"], num_envs=len(gaits))), fld, data, library=lib)
    policy, manifest = load_policy(policy_dir, env)
    env.clip[:] = [c for _, c in gaits]
    env.frame[:] = 0
    env.reset_envs_to(np.arange(len(gaits)))
    env.set_reference(np.arange(len(gaits)), env.clip.copy(), env.frame.copy())
    steps = int(round(seconds / env.dt))
    rec = run(env, policy, steps)
    out.mkdir(parents=True, exist_ok=True)
    metrics = {"policy": str(policy_dir), "iteration": manifest.get("iteration"), "seconds": seconds,
               "synthetic_motion_data": manifest.get("synthetic_motion_data"), "gaits": {}}
    t = np.arange(steps) * env.dt
    for k, (g, c) in enumerate(gaits):
        ok = ~rec["fell"][:, k]
        err = rec["q"][:, k] - rec["q_ref"][:, k]
        verr = np.linalg.norm(rec["v"][:, k, :2] - rec["v_ref"][:, k, :2], axis=1)
        metrics["gaits"][g] = {"clip": env.lib.names[c], "joint_rmse_rad": float(np.sqrt((err[ok] ** 2).mean())) if ok.any() else None,
                               "velocity_error_mps": float(verr[ok].mean()) if ok.any() else None,
                               "fell": bool(rec["fell"][-1, k]), "time_to_fall_s": float(t[np.argmax(~ok)]) if not ok.all() else None}
        fig, axes = plt.subplots(4, 3, figsize=(14, 9), sharex=True)
        for j, ax in enumerate(axes.ravel()):
            ax.plot(t, rec["q_ref"][:, k, j], "k--", lw=1, label="reference")
            ax.plot(t, rec["q"][:, k, j], "C0", lw=1, label="actual")
            ax.set_title(R.JOINT_NAMES[j], fontsize=8)
        axes[0, 0].legend(fontsize=7)
        fig.suptitle(f"{g}: actual vs reference joint positions" + (" (SYNTHETIC reference)" if manifest.get("synthetic_motion_data") else ""))
        fig.tight_layout()
        fig.savefig(out / f"joints_{g}.png", dpi=70)
        plt.close(fig)
    fig, axes = plt.subplots(len(gaits), 1, figsize=(12, 1.6 * len(gaits)), sharex=True, squeeze=False)
    for k, (g, _) in enumerate(gaits):
        for f in range(4):
            on = rec["contact"][:, k, f]
            axes[k, 0].fill_between(t, f - 0.4, f + 0.4, where=on, step="mid", color=f"C{f}")
        axes[k, 0].set_yticks(range(4), R.FOOT_NAMES, fontsize=7)
        axes[k, 0].set_title(f"{g} footfalls (bars: stance)", fontsize=9)
    axes[-1, 0].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(out / "footfalls.png", dpi=70)
    plt.close(fig)
    # transition sequence on one robot
    env1 = make_env(dict(cfg, env=dict(cfg["env"], num_envs=1)), fld, data, library=lib)
    clip_of = dict(gaits)
    env1.clip[:] = clip_of[TRANSITION[0]]
    env1.frame[:] = 0
    env1.reset_envs_to(np.arange(1))
    env1.set_reference(np.arange(1), env1.clip.copy(), env1.frame.copy())
    every = int(round(switch_s / env1.dt))
    sw = {i * every: np.array([clip_of[g]]) for i, g in enumerate(TRANSITION)}
    tr = run(env1, policy, every * len(TRANSITION), sw)
    tt = np.arange(len(tr["q"])) * env1.dt
    fig, axes = plt.subplots(4, 3, figsize=(14, 9), sharex=True)
    for j, ax in enumerate(axes.ravel()):
        ax.plot(tt, tr["q_ref"][:, 0, j], "k--", lw=1)
        ax.plot(tt, tr["q"][:, 0, j], "C0", lw=1)
        ax.set_title(R.JOINT_NAMES[j], fontsize=8)
        for i in range(1, len(TRANSITION)):
            ax.axvline(i * switch_s, color="grey", lw=0.5)
    fig.suptitle("transition " + " -> ".join(TRANSITION) + ": actual (blue) vs reference (dashed)")
    fig.tight_layout()
    fig.savefig(out / "transition.png", dpi=70)
    plt.close(fig)
    terr = tr["q"][:, 0] - tr["q_ref"][:, 0]
    ok = ~tr["fell"][:, 0]
    metrics["transition"] = {"sequence": list(TRANSITION), "fell": bool(tr["fell"][-1, 0]),
                             "joint_rmse_rad": float(np.sqrt((terr[ok] ** 2).mean())) if ok.any() else None}
    (out / "metrics.json").write_text(json.dumps(metrics, indent=1))
    return metrics


def main(argv: list[str] | None = None) -> int:
    from .lowlevel import DEFAULT_FLD

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--fld", default=str(DEFAULT_FLD))
    ap.add_argument("--data", default=None)
    ap.add_argument("--seconds", type=float, default=6.0)
    ap.add_argument("--switch", type=float, default=3.0)
    args = ap.parse_args(argv)
    m = evaluate(pathlib.Path(args.policy), pathlib.Path(args.out), pathlib.Path(args.fld), args.data, args.seconds, args.switch)
    for g, v in m["gaits"].items():
        print(f"{g:8s} joint RMSE {v['joint_rmse_rad']} rad, velocity error {v['velocity_error_mps']} m/s, fell {v['fell']}")
    print(f"transition {' -> '.join(m['transition']['sequence'])}: fell {m['transition']['fell']}, "
          f"joint RMSE {m['transition']['joint_rmse_rad']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
