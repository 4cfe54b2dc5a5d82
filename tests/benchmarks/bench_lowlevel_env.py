"""Benchmark: low-level training environment steps/s for 1 and 2 threads, next to raw MuJoCo
stepping of the same worlds (same model, same number of envs, same substeps) in the same run.

Run: source scripts/env.sh && python tests/benchmarks/bench_lowlevel_env.py [--num-envs 256]
Aim: the environment at >= 60 % of the raw physics rate.
"""

from __future__ import annotations

import argparse
import time

import torch

from anymal_prior_sim import robot as R
from anymal_prior_sim.mjcf import build_model
from anymal_prior_sim.terrain import generate
from anymal_prior_training import config as cfgmod
from anymal_prior_training.envs.backend import raw_steps_per_s
from anymal_prior_training.envs.lowlevel_env import LowLevelEnv
from anymal_prior_training.envs.motion_library import MotionLibrary
from anymal_prior_training.fld.data import normalisation, resolve_channels
from anymal_prior_training.fld.model import FLD
from anymal_prior_training.lowlevel import load_config
from anymal_prior_training.motion import gaits


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--num-envs", type=int, default=256)
    ap.add_argument("--steps", type=int, default=100)
    args = ap.parse_args()
    clips = [gaits.generate(g, 1.0, seconds=2.0) for g in gaits.DOG_GAITS]
    ch = resolve_channels("paper")
    mean, std = normalisation(clips, ch)
    lib = MotionLibrary(clips, FLD(21, 31, 4, 64).eval(), {"channels": ch, "mean": mean, "std": std})
    model = build_model(generate("flat"), R.Timing(), R.Actuation())
    print(f"{args.num_envs} envs, 4 physics steps per env step")
    for nthread in (1, 2):
        raw = raw_steps_per_s(model, args.num_envs, nthread, steps=4 * args.steps)
        cfg = load_config(cfgmod.CONFIG_DIR / "lowlevel.yaml", num_envs=args.num_envs)
        cfg["env"]["nthread"] = nthread
        env = LowLevelEnv(cfg, lib)
        act = torch.zeros(args.num_envs, 12)
        env.step(act)
        physics = [0.0]
        step = env.backend.step

        def timed(ctrl, substeps):  # the same worlds' raw stepping, timed inside the loop
            t = time.perf_counter()
            step(ctrl, substeps)
            physics[0] += time.perf_counter() - t

        env.backend.step = timed
        t0 = time.perf_counter()
        for _ in range(args.steps):
            env.step(act)
        wall = time.perf_counter() - t0
        env_sps = args.num_envs * args.steps / wall
        in_env = 4 * args.num_envs * args.steps / physics[0]
        print(f"threads {nthread}: raw standing worlds {raw:8.0f} steps/s | the env's own worlds {in_env:8.0f} steps/s | "
              f"env {env_sps:7.0f} env steps/s = {4 * env_sps:8.0f} physics steps/s = {4 * env_sps / in_env:.0%} of "
              f"the same worlds' raw rate ({4 * env_sps / raw:.0%} of standing)")


if __name__ == "__main__":
    main()
