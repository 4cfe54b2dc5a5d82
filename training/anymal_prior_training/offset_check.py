"""Does the reward prefer the reference pose to the one the prior holds? A check of a shipped prior.

  python -m anymal_prior_training.offset_check --policy training/artifacts/lowlevel --data data/motions/synthetic_steer --motion stand_stand

The evaluation shows a held joint offset on every motion (``joint_bias_rad`` in metrics.json). If
the reward itself preferred the offset pose, more training could not remove it. This plays one
motion (evaluation settings, per-frame latent) three times side by side: the policy as it is, and
the policy plus a slow integral correction toward the reference joint positions (two gains), then
prints each reward term per second over the last ``--seconds`` minus 2 s and the joint RMSE. A
corrected run that tracks better and scores more on the same reward table says the offset is a
shortfall of the training, not an optimum of the reward.
"""

from __future__ import annotations

import argparse
import pathlib
import sys

import numpy as np
import torch

from . import eval_lowlevel as E
from .lowlevel import DEFAULT_FLD, make_env, make_library

GAINS = (0.0, 0.02, 0.05)  # integral gain per control step, in action units per rad of error


def check(policy_dir: pathlib.Path, motion: str, data: str | None, seconds: float) -> dict:
    cfg = E.eval_config(seconds)
    lib = make_library(DEFAULT_FLD, data)
    matches = [i for i, c in enumerate(lib.clips) if motion in c.name]
    if not matches:
        raise SystemExit(f"no library motion contains {motion!r}; known: {[c.name for c in lib.clips]}")
    n = len(GAINS)
    env = make_env(dict(cfg, env=dict(cfg["env"], num_envs=n)), DEFAULT_FLD, data, library=lib)
    policy, _ = E.load_policy(policy_dir, env)
    E.start_motions(env, np.full(n, matches[0]), np.zeros(n, bool))
    scale = env.actuation.action_scale
    gains = np.array(GAINS)[:, None]
    correction = np.zeros((n, 12))
    obs = env.get_observations()
    steps, settle = int(round(seconds / env.dt)), int(round(2.0 / env.dt))
    errors, start = [], None
    for t in range(steps):
        act = policy(obs["policy"].numpy()) + correction
        obs, _, _, _ = env.step(torch.from_numpy(act.astype(np.float32)))
        err = env.lib.reference(env.clip, env.frame)["joint_pos"] - env.state["joint_pos"]
        correction += gains * err / scale
        if t == settle:
            start = {k: v.copy() for k, v in env.rewards.episode_sums.items()}
        if t >= settle:
            errors.append(err)
    span = (steps - 1 - settle) * env.dt
    terms = {k: ((v - start[k]) / span).tolist() for k, v in env.rewards.episode_sums.items()}
    e = np.array(errors)
    return {"motion": lib.clips[matches[0]].name, "gains": list(GAINS), "terms_per_s": terms,
            "total_per_s": np.sum(list(terms.values()), 0).tolist(),
            "joint_rmse_rad": np.sqrt((e ** 2).mean((0, 2))).tolist()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", required=True, type=pathlib.Path)
    ap.add_argument("--motion", default="stand_stand", help="part of a library motion's name")
    ap.add_argument("--data", default=None, help="motion clips folder, as eval_lowlevel takes it")
    ap.add_argument("--seconds", type=float, default=8.0)
    args = ap.parse_args(argv)
    r = check(args.policy, args.motion, args.data, args.seconds)
    print(f"{r['motion']}: reward per second by term, policy alone and with integral gain "
          + " / ".join(f"{g:g}" for g in r["gains"][1:]))
    for name, v in r["terms_per_s"].items():
        print(f"  {name:20s} " + "  ".join(f"{x:+.4f}" for x in v))
    print(f"  {'total':20s} " + "  ".join(f"{x:+.4f}" for x in r["total_per_s"]))
    print(f"  {'joint RMSE [rad]':20s} " + "  ".join(f"{x:7.3f}" for x in r["joint_rmse_rad"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
