"""Benchmark: the high-level teacher's PPO update and its actor's inference, the plain MLP against
actors and critics with input encoders (``ppo.encoders``, models/encoded_mlp.py).

The update is configs/highlevel_run.yaml's: 128 robots x 24 steps (3,072 samples), 5 epochs x 4
mini-batches, on synthetic rollouts of the teacher's shapes (580 inputs, 28 actions; no physics).
Variants are timed in turn, repeat after repeat, so that the machine's swings fall on all alike.

Run: source scripts/env.sh && python tests/benchmarks/bench_highlevel_update.py [--threads 1] [--repeats 7] [--out FILE]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import pathlib
import statistics
import sys
import time

import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from anymal_prior_training import config as cfgmod
from anymal_prior_training.highlevel import load_config
from anymal_prior_training.lowlevel import runner_config
from anymal_prior_training.models.encoded_mlp import teacher_layout

VARIANTS = {  # label -> ppo.encoders
    "plain": {},
    "A": {"foot_scan": {"hidden_dims": [64, 32], "parts": 4}, "sparse_lidar": [128, 64], "privileged": [32, 16]},
    "B": {"foot_scan": {"hidden_dims": [32, 16], "parts": 4}, "sparse_lidar": [64, 32], "privileged": [16, 8]},
    "C": {"foot_scan": [64, 32], "sparse_lidar": [64, 32], "privileged": [16, 8]},
    "D": {"foot_scan": {"hidden_dims": [16], "parts": 4}, "sparse_lidar": [32], "privileged": [8]},
}


class SyntheticEnv(VecEnv):
    """Random observations of the teacher's layout, random rewards, a few resets: the shapes PPO sees."""

    def __init__(self, num_envs: int, seed: int = 0) -> None:
        self.num_envs, self.num_actions, self.device, self.cfg = num_envs, 28, "cpu", {}
        self.max_episode_length = 1000
        self.episode_length_buf = torch.zeros(num_envs, dtype=torch.long)
        self.gen = torch.Generator().manual_seed(seed)
        self.size = teacher_layout().size
        self._obs = self._draw()

    def _draw(self) -> TensorDict:
        t = torch.randn(self.num_envs, self.size, generator=self.gen)
        return TensorDict({"policy": t, "critic": t}, batch_size=[self.num_envs])

    def get_observations(self) -> TensorDict:
        return self._obs

    def step(self, actions):
        self._obs = self._draw()
        dones = torch.rand(self.num_envs, generator=self.gen) < 0.01
        return self._obs, torch.randn(self.num_envs, generator=self.gen), dones, {"time_outs": dones.float()}


def build(encoders: dict, seed: int = 0):
    from rsl_rl.runners import OnPolicyRunner

    cfg = load_config(cfgmod.CONFIG_DIR / "highlevel_run.yaml", overrides=[f"ppo.encoders={json.dumps(encoders)}"])
    torch.manual_seed(seed)
    env = SyntheticEnv(cfg["env"]["num_envs"], seed)
    with contextlib.redirect_stdout(io.StringIO()):  # rsl-rl prints the models
        runner = OnPolicyRunner(env, runner_config(cfg, "highlevel"), log_dir=None, device="cpu")
    return cfg, env, runner


def rollout(env: SyntheticEnv, runner, steps: int) -> None:
    alg, obs = runner.alg, env.get_observations()
    with torch.inference_mode():
        for _ in range(steps):
            obs, rew, dones, extras = env.step(alg.act(obs))
            alg.process_env_step(obs, rew, dones, extras)
        alg.compute_returns(obs)


def time_update(env, runner, steps: int) -> tuple[float, float]:
    """(wall, CPU) seconds of one PPO update on a fresh synthetic rollout. The process's CPU time
    leaves out the time it waits for the cores (training jobs beside it), wall time does not."""
    runner.alg.train_mode()
    rollout(env, runner, steps)
    t, c = time.perf_counter(), time.process_time()
    runner.alg.update()
    return time.perf_counter() - t, time.process_time() - c


def time_inference(runner, batch: int, calls: int) -> float:
    """CPU seconds of one deterministic actor call (the mean action) on ``batch`` observations."""
    actor = runner.alg.get_policy()
    actor.eval()
    obs = TensorDict({"policy": torch.randn(batch, teacher_layout().size)}, batch_size=[batch])
    with torch.inference_mode():
        for _ in range(20):
            actor(obs)
        c = time.process_time()
        for _ in range(calls):
            actor(obs)
    return (time.process_time() - c) / calls


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=7, help="updates timed per variant (after one warm-up)")
    ap.add_argument("--out", default=None, help="also write the report to this file")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    built = {name: build(enc) for name, enc in VARIANTS.items()}
    cfg = next(iter(built.values()))[0]
    p, steps, n = cfg["ppo"], cfg["ppo"]["num_steps_per_env"], cfg["env"]["num_envs"]
    wall, cpu = {name: [] for name in VARIANTS}, {name: [] for name in VARIANTS}
    for name, (_, env, runner) in built.items():  # warm-up
        time_update(env, runner, steps)
    for _ in range(args.repeats):
        for name, (_, env, runner) in built.items():
            w, c = time_update(env, runner, steps)
            wall[name].append(w)
            cpu[name].append(c)
    infer = {name: {b: [] for b in (n, 1)} for name in VARIANTS}
    for _ in range(3):
        for name, (_, _, runner) in built.items():
            infer[name][n].append(time_inference(runner, n, 200))
            infer[name][1].append(time_inference(runner, 1, 2000))
    lines = [f"# python tests/benchmarks/bench_highlevel_update.py --threads {args.threads} --repeats {args.repeats}",
             f"# PPO update: {n} robots x {steps} steps = {n * steps} samples, {p['num_learning_epochs']} epochs x "
             f"{p['num_mini_batches']} mini-batches, head {p['hidden_dims']}, {args.threads} thread(s), synthetic rollouts; "
             f"update: CPU time median (min-max) of {args.repeats}, and wall-time median; actor inference: CPU time "
             f"of the mean action, median of 3 runs"]
    med = {name: statistics.median(cpu[name]) for name in VARIANTS}
    base = med[next(iter(VARIANTS))]
    for name, (_, _, runner) in built.items():
        actor, critic = runner.alg.actor, runner.alg.critic
        params = sum(q.numel() for q in actor.parameters()) + sum(q.numel() for q in critic.parameters())
        lines.append(f"{name}: update {1e3 * med[name]:.0f} ms CPU ({1e3 * min(cpu[name]):.0f}-{1e3 * max(cpu[name]):.0f}), "
                     f"{med[name] / base:.2f}x plain, wall {1e3 * statistics.median(wall[name]):.0f} ms; "
                     f"actor inference {1e3 * statistics.median(infer[name][n]):.3f} ms at {n} robots, "
                     f"{1e3 * statistics.median(infer[name][1]):.3f} ms at 1; head input {actor.mlp[0].in_features}, "
                     f"actor + critic {params / 1e3:.0f}k parameters; encoders {json.dumps(VARIANTS[name])}")
    report = "\n".join(lines)
    print(report)
    if args.out:
        out = pathlib.Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(report + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
