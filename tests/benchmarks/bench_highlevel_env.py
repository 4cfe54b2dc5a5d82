"""Benchmark: the high-level teacher's environment step, how much of it is physics, and bare physics
on the same worlds, for tile worlds and for one world of the whole course, in one run.

Run: source scripts/env.sh && python tests/benchmarks/bench_highlevel_env.py [--num-envs 64] [--threads 1] [--steps 96] [--worlds both] [--set env.KEY=VALUE ...]
"""

from __future__ import annotations

import argparse
import sys
import time

import torch

from anymal_prior_training import config as cfgmod
from anymal_prior_training.envs.backend import raw_steps_per_s
from anymal_prior_training.highlevel import load_config, make_env


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--num-envs", type=int, default=64)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--steps", type=int, default=96)
    ap.add_argument("--terrain", default=None, help="default: the config's")
    ap.add_argument("--worlds", choices=("tiles", "course", "both"), default="both")
    ap.add_argument("--set", nargs="*", default=[], metavar="env.KEY=VALUE", help="config overrides, e.g. env.curriculum_levels=5")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    for worlds in (("tiles", "course") if args.worlds == "both" else (args.worlds,)):
        cfg = load_config(cfgmod.CONFIG_DIR / "highlevel_run.yaml", args.num_envs,
                          [f"env.nthread={args.threads}", f"env.worlds={worlds}", *args.set])
        if args.terrain:
            cfg["env"]["terrain"] = args.terrain
        measure(cfg, args)
    return 0


def measure(cfg: dict, args: argparse.Namespace) -> None:
    env = make_env(cfg)
    if cfg["env"]["worlds"] == "course":
        raw = raw_steps_per_s(env.worlds.models[0], args.num_envs, args.threads, qpos0=env.state["qpos"])
    else:  # bare physics with each robot in the world of its tile, as the environment steps them
        from anymal_prior_training.envs.backend import TileWorldBackend

        raw = raw_steps_per_s(env.worlds.models[0], args.num_envs, args.threads,
                              models=TileWorldBackend(env.worlds.models, env.backend.world_of, 1).models,
                              qpos0=env.state["qpos"])
    cost = {"physics": 0.0, "exteroception": 0.0}
    for name, obj, attr in (("physics", env.backend, "step"), ("exteroception", env, "exteroception")):
        fn = getattr(obj, attr)

        def timed(*a, _fn=fn, _name=name, **k):
            t = time.perf_counter()
            out = _fn(*a, **k)
            cost[_name] += time.perf_counter() - t
            return out
        setattr(obj, attr, timed)
    env.step(torch.zeros(args.num_envs, env.num_actions))
    cost = dict.fromkeys(cost, 0.0)
    t0 = time.perf_counter()
    for _ in range(args.steps):
        env.step(0.5 * torch.randn(args.num_envs, env.num_actions))
    wall = (time.perf_counter() - t0) / args.steps
    print(f"{args.num_envs} robots on '{cfg['env']['terrain']}' in {cfg['env']['worlds']} worlds, {args.threads} thread(s): "
          f"{wall * 1e3:.1f} ms a step ({args.num_envs / wall:.0f} robot steps/s); physics {cost['physics'] / args.steps / wall:.0%}, "
          f"foot scans + sparse cone {cost['exteroception'] / args.steps / wall:.0%}; bare physics on the same worlds "
          f"{raw / 4:.0f} robot control steps/s (4 substeps)")


if __name__ == "__main__":
    sys.exit(main())
