"""Re-key a trained low-level prior to another FLD: teach it the new latent by cloning itself.

  python -m anymal_prior_training.rekey --config training/configs/lowlevel_run.yaml \
      --checkpoint prior_11450.pt --old-fld training/artifacts/fld_steer_h51 \
      --fld training/artifacts/fld_steer_h101 --data data/motions/synthetic_steer --out runs/lowlevel/rekey

  (prior_11450.pt, the h51 prior shipped before: git show e091110:training/artifacts/lowlevel/checkpoint.pt > prior_11450.pt)

Why: a new FLD (another segment length) describes the same motions with other latents, and PPO
warm-started on them relearns the motions from the rewards. Tried from iteration 11450 on the
segment-101 FLD: in 450 iterations (25 min) the episodes grew back from 1.3 to 6.7 s, but the joint
term stayed at 0.6 per second against 1.6 before (joint RMSE 0.23 against 0.12): the prior kept
walking and turning on its own gait, out of phase with the reference. Here the old prior is the
teacher: for every state it sees the old FLD's latent of the reference frame, the student (the same
weights to begin with) the new FLD's latent of the same frame, and the student's action is regressed
on the teacher's (DAgger: the states come from running the student, after ``--teacher-iterations``
driven by the teacher). Per-frame latents only, since both FLDs' latents of a frame are defined; the
propagated ones follow from them at run time. The critic is cloned the same way (its old-latent
values as the target). The output is a weights-only rsl-rl checkpoint (actor and critic, the same
iteration) that ``lowlevel train --resume`` continues with PPO on the new FLD.

Measured (iteration 11450, segment 51 -> 101, 512 robots, 150 iterations of 48 steps, 7.5 min at 2
threads, actor only; with the critic, 100 iterations: 0.187 -> 0.00065): the action gap (mean squared difference) fell from 0.187 to 0.0006, and the evaluation of
the re-keyed prior on the new FLD equals the old one's on the old FLD per frame (mean joint RMSE
0.121 / 0.121, trot 0.083 / 0.083, walk 0.131 / 0.132, no falls); with propagated latents it was
0.134 against 0.126, which the PPO that follows trains.
"""

from __future__ import annotations

import argparse
import copy
import pathlib
import sys
import time

import torch
from tensordict import TensorDict

from . import config as cfgmod
from .checkpoints import weights_only
from .lowlevel import load_config, make_env, make_library, resume, runner_config


def teacher_observation(obs: TensorDict, env, old_lib) -> TensorDict:
    """``obs`` with the latent term of the actor's and the critic's observation replaced by the old
    FLD's latent of each env's reference frame."""
    old = torch.from_numpy(old_lib.latent_obs(env.clip, env.frame))
    groups = {}
    for group, layout in (("policy", env.policy_layout), ("critic", env.critic_layout)):
        x = obs[group].clone()
        x[:, layout.slices()["latent"]] = old.to(x.dtype)
        groups[group] = x
    return TensorDict(groups, batch_size=obs.batch_size)


def rekey(cfg: dict, checkpoint: pathlib.Path, old_fld: pathlib.Path, new_fld: pathlib.Path, data: str | None,
          out: pathlib.Path, iterations: int, steps: int, teacher_iterations: int, epochs: int, lr: float,
          seed: int = 0) -> list[dict]:
    from rsl_rl.runners import OnPolicyRunner

    torch.manual_seed(seed)
    cfg = dict(cfg, env=dict(cfg["env"], propagated_fraction=0.0))
    env = make_env(cfg, new_fld, data, seed)
    old_lib = make_library(old_fld, data)
    if old_lib.names != env.lib.names:
        raise ValueError("rekey: the two FLDs were given different motion sets")
    runner = OnPolicyRunner(env, runner_config(cfg), log_dir=None, device="cpu")
    resume(runner, checkpoint)  # PPO's optimizer is not used here
    student, critic = runner.alg.actor, runner.alg.critic
    teacher, teacher_critic = copy.deepcopy(student).eval(), copy.deepcopy(critic).eval()
    # the normalisers and the noise stay the teacher's; the critic is cloned too, since PPO on a
    # critic that misreads the new latent undid the cloned actor (mean joint RMSE 0.121 -> 0.174 in
    # 250 iterations, run K)
    params = list(student.mlp.parameters()) + list(critic.mlp.parameters())
    opt = torch.optim.Adam(params, lr=lr)
    out.mkdir(parents=True, exist_ok=True)
    obs, log = env.get_observations(), []
    for it in range(iterations):
        t0 = time.time()
        xs, ys, cs, vs, falls, gap = [], [], [], [], 0, 0.0
        with torch.no_grad():
            for _ in range(steps):
                old_obs = teacher_observation(obs, env, old_lib)
                target = teacher(old_obs)
                own = student(obs)
                gap += float(((own - target) ** 2).mean())
                xs.append(obs["policy"].clone())
                ys.append(target)
                cs.append(obs["critic"].clone())
                vs.append(teacher_critic(old_obs))
                obs, _, done, extras = env.step(target if it < teacher_iterations else own)
                falls += int(extras["log"].get("Episode/fall_rate", 0.0) * int(done.sum()))
        x, y, c, v = torch.cat(xs), torch.cat(ys), torch.cat(cs), torch.cat(vs)
        for _ in range(epochs):
            for idx in torch.randperm(len(x)).split(4096):
                loss = ((student(TensorDict({"policy": x[idx]}, batch_size=[len(idx)])) - y[idx]) ** 2).mean()
                value_loss = ((critic(TensorDict({"critic": c[idx]}, batch_size=[len(idx)])) - v[idx]) ** 2).mean()
                opt.zero_grad()
                (loss + value_loss).backward()
                torch.nn.utils.clip_grad_norm_(params, 1.0)
                opt.step()
        row = {"iteration": it, "action_gap": gap / steps, "loss": loss.item(), "value_loss": value_loss.item(), "falls": falls,
               "driver": "teacher" if it < teacher_iterations else "student", "seconds": time.time() - t0}
        log.append(row)
        print(" ".join(f"{k} {v:.5f}" if isinstance(v, float) else f"{k} {v}" for k, v in row.items()), flush=True)
        if (it + 1) % 10 == 0 or it + 1 == iterations:
            # weights only: PPO's optimizer state does not describe these weights
            info = {"from": str(checkpoint), "old_fld": str(old_fld), "fld": str(new_fld), "iterations": it + 1}
            torch.save(dict(weights_only(runner.alg.save()), iter=runner.current_learning_iteration,
                            infos={"rekey": info}), out / "rekeyed.pt")
    return log


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(cfgmod.CONFIG_DIR / "lowlevel_run.yaml"))
    ap.add_argument("--checkpoint", required=True, help="the trained prior (rsl-rl checkpoint) on --old-fld")
    ap.add_argument("--old-fld", required=True)
    ap.add_argument("--fld", required=True, help="the FLD to re-key the prior to")
    ap.add_argument("--data", default=None)
    ap.add_argument("--out", required=True)
    ap.add_argument("--num-envs", type=int, default=256)
    ap.add_argument("--iterations", type=int, default=100)
    ap.add_argument("--steps", type=int, default=48, help="environment steps per iteration")
    ap.add_argument("--teacher-iterations", type=int, default=5, help="first iterations driven by the teacher")
    ap.add_argument("--epochs", type=int, default=4)
    ap.add_argument("--lr", type=float, default=3e-4)
    ap.add_argument("--threads", type=int, default=None)
    args = ap.parse_args(argv)
    cfg = load_config(args.config, args.num_envs)
    if args.threads:
        torch.set_num_threads(args.threads)
        cfg["env"]["nthread"] = args.threads
    rekey(cfg, pathlib.Path(args.checkpoint), pathlib.Path(args.old_fld), pathlib.Path(args.fld), args.data,
          pathlib.Path(args.out), args.iterations, args.steps, args.teacher_iterations, args.epochs, args.lr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
