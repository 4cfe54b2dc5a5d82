"""Goal reaching of a high-level teacher or student checkpoint, per terrain type (the paper's protocol, scaled).

  python -m anymal_prior_training.eval_highlevel --checkpoint runs/highlevel/a/model_500.pt --out runs/highlevel/a/eval [--trials 32]
  python -m anymal_prior_training.eval_highlevel --student --checkpoint runs/student/a/model_300.pt --out runs/student/a/eval

A student (a distillation checkpoint, ``--student``) sees what it was distilled on: noisy
proprioception and exteroception (``configs/student.yaml``), as the paper evaluates its student.

The paper runs 100 trials per terrain type with the goal 5 m from the start in a random direction.
Here each trial starts at the centre of the terrain's 10 m tile (random heading) with the goal
``--distance`` (4.5 m: inside the tile) away in a random direction, one goal for ``--seconds``; the
policy acts deterministically (its mean), without pushes. A trial succeeds if the robot has not
fallen and ends within ``--radius`` of the goal (the paper gives no radius; 0.5 m is ours).
Writes ``metrics.json`` and prints a table.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

import numpy as np
import torch

from . import config as cfgmod
from .highlevel import load_config, make_env
from .lowlevel import runner_config

TERRAINS = ("stairs_up", "stairs_down", "slope_up", "slope_down", "boxes", "boxes_obstacles", "obstacles")


def evaluate(checkpoint: pathlib.Path, config: pathlib.Path, terrain: str, trials: int, distance: float,
             seconds: float, radius: float, seed: int = 0, student: bool = False) -> dict:
    protocol = dict(terrain=terrain, spawn_jitter=0.0, goal_distance=[distance, distance], goal_interval_s=seconds,
                    episode_length_s=seconds + 1.0, push_interval_s=0.0)
    if student:
        from . import student as S

        cfg = S.load_config(config, trials)
        cfg["teacher"]["env"].update(protocol)
        env = S.make_env(cfg, seed)
        model = S.load_student(checkpoint, cfg, env).eval()
        h = model.initial_state(trials)

        def act(obs):
            nonlocal h
            a, h = model(obs["student"], h)
            return a
    else:
        from rsl_rl.runners import OnPolicyRunner

        cfg = load_config(config, trials)
        cfg["env"].update(protocol)
        env = make_env(cfg, seed)
        runner = OnPolicyRunner(env, runner_config(cfg, "highlevel"), log_dir=None, device="cpu")
        runner.load(str(checkpoint), load_cfg={"actor": True, "critic": False, "optimizer": False, "iteration": False})
        act = runner.get_inference_policy()
    obs = env.get_observations()
    fallen = np.zeros(trials, dtype=bool)
    steps = int(round(seconds / env.dt))
    with torch.no_grad():
        for _ in range(steps - 1):
            obs, _, done, extras = env.step(act(obs))
            fallen |= done.numpy() & ~extras["time_outs"].numpy()
    # the distance at the end of the goal's interval, before the environment gives a new goal
    final = np.linalg.norm(env.goal - env.state["qpos"][:, :2], axis=1)
    reached = ~fallen & (final < radius)
    return {"terrain": terrain, "trials": trials, "success": int(reached.sum()), "falls": int(fallen.sum()),
            "final_distance_m": {"mean": float(final[~fallen].mean()) if (~fallen).any() else None,
                                 "min": float(final.min())}}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--config", default=None, help="default: configs/highlevel_run.yaml, or configs/student.yaml with --student")
    ap.add_argument("--student", action="store_true", help="the checkpoint is a distillation checkpoint")
    ap.add_argument("--out", required=True)
    ap.add_argument("--terrains", nargs="+", default=list(TERRAINS))
    ap.add_argument("--trials", type=int, default=32)
    ap.add_argument("--distance", type=float, default=4.5)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--radius", type=float, default=0.5)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.config is None:
        args.config = str(cfgmod.CONFIG_DIR / ("student.yaml" if args.student else "highlevel_run.yaml"))
    rows = [evaluate(pathlib.Path(args.checkpoint), pathlib.Path(args.config), t, args.trials, args.distance,
                     args.seconds, args.radius, student=args.student) for t in args.terrains]
    (out / "metrics.json").write_text(json.dumps({"checkpoint": args.checkpoint, "protocol": vars(args), "terrains": rows}, indent=1))
    print(f"{'terrain':16s} {'success':>9s} {'falls':>6s} {'final distance, mean [m]':>26s}")
    for r in rows:
        d = r["final_distance_m"]["mean"]
        print(f"{r['terrain']:16s} {r['success']:4d}/{r['trials']:<4d} {r['falls']:6d} {('-' if d is None else f'{d:.2f}'):>26s}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
