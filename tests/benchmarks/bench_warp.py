"""MuJoCo Warp vs mujoco.batch: environment steps per second of the low-level environment, and a few
PPO iterations on the Warp backend. For a GPU machine; runs on the CPU too (Warp on the CPU is slow).

  bash scripts/bootstrap.sh && source scripts/env.sh
  python tests/benchmarks/bench_warp.py --device cuda:0 --envs 1024 4096 --ppo-iterations 5
  python tests/benchmarks/bench_warp.py --device cpu --envs 64            # the CPU comparison
  python tests/benchmarks/bench_warp.py --equivalence                     # agreement with mujoco.batch (CPU)

Nothing beyond the project's set-up is installed (mujoco-warp and warp-lang are in
requirements.txt). The first Warp step compiles its kernels (cached in ~/.cache/warp); it is timed
apart. Environment math (rewards, observations) is numpy on the CPU for both backends.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import time

import torch

from anymal_prior_training import config as cfgmod
from anymal_prior_training.lowlevel import DEFAULT_FLD, load_config, make_env, runner_config

ROOT = pathlib.Path(__file__).resolve().parents[2]


def env_rate(backend: str, n: int, device: str, data: str | None, steps: int) -> tuple[float, float]:
    cfg = load_config(cfgmod.CONFIG_DIR / "lowlevel_run.yaml", num_envs=n,
                      overrides=[f"env.backend={backend}", f"env.warp_device={device}", f"env.nthread={os.cpu_count()}"])
    t0 = time.perf_counter()
    env = make_env(cfg, DEFAULT_FLD, data)
    actions = torch.zeros(n, 12)
    env.step(actions)  # compiles Warp's kernels on first use
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(0.3 * torch.randn(n, 12))
    return n * steps / (time.perf_counter() - t0), first


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--envs", type=int, nargs="+", default=[1024, 4096])
    ap.add_argument("--steps", type=int, default=50)
    ap.add_argument("--ppo-iterations", type=int, default=3)
    d = ROOT / "data" / "motions" / "synthetic_steer"
    ap.add_argument("--data", default=str(d) if d.exists() else None)
    ap.add_argument("--equivalence", action="store_true",
                    help="only print how far Warp (CPU) and mujoco.batch part: flat over 1 s, stairs over 0.5 s")
    args = ap.parse_args()
    if args.equivalence:
        from anymal_prior_training.envs.warp_backend import compare_with_batch
        for terrain, steps in (("flat", 50), ("stairs_up", 25)):
            t0 = time.perf_counter()
            err = compare_with_batch(terrain, steps)
            for k in (0, steps - 1):
                print(f"{terrain:9s} after {0.02 * (k + 1):.2f} s: " + ", ".join(f"{f} {v:.1e}" for f, v in err[k].items()))
            print(f"{terrain:9s} worst: " + ", ".join(f"{f} {max(e[f] for e in err):.1e}" for f in err[0])
                  + f"  ({time.perf_counter() - t0:.1f} s incl. kernel compilation)")
        return 0
    print(f"device {args.device}; torch {torch.__version__}, cuda available {torch.cuda.is_available()}; "
          f"{os.cpu_count()} CPU threads for mujoco.batch")
    for n in args.envs:
        for backend in ("batch", "warp"):
            rate, first = env_rate(backend, n, args.device, args.data, args.steps)
            print(f"{n:6d} robots  {backend:5s}: {rate:10.0f} env steps/s  (set-up + first step {first:.1f} s)", flush=True)
    if args.ppo_iterations:
        from anymal_prior_training.distributed import Runner
        n = max(args.envs)
        cfg = load_config(cfgmod.CONFIG_DIR / "lowlevel_run.yaml", num_envs=n,
                          overrides=["env.backend=warp", f"env.warp_device={args.device}"])
        env = make_env(cfg, DEFAULT_FLD, args.data)
        update_device = args.device if args.device.startswith("cuda") else "cpu"
        runner = Runner(env, runner_config(cfg), log_dir=None, device=update_device)
        runner.learn(1)  # warm-up
        t0 = time.perf_counter()
        runner.learn(args.ppo_iterations)
        it = (time.perf_counter() - t0) / args.ppo_iterations
        print(f"PPO on warp, {n} robots x {cfg['ppo']['num_steps_per_env']} steps, update on {update_device}: "
              f"{it:.2f} s per iteration")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
