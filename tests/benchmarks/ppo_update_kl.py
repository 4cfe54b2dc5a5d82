"""Benchmark: where one PPO update of the teacher spends its KL budget, and how well its critic
explains the returns. rsl-rl's adaptive schedule sits at its 1e-5 floor in our runs; this says why.

For each mini-batch of one real update (a rollout of the training environment from a checkpoint)
it prints the KL of the policy so far against the rollout's: mean, median, 99th percentile, the
share of the top 1 % of samples, how much of it is the latent entries' mean shift, and how much
of that shift is one shift shared by every sample (the batch's mean shift), and how far the residual
means have moved in radians (RMS over samples and joints: what the KL budget buys the residuals;
``anymal_prior_training.action_units`` changes their units). Then the critic's explained variance
of the rollout's returns.

Run: source scripts/env.sh && python tests/benchmarks/ppo_update_kl.py --checkpoint runs/highlevel/RUN/model_N.pt
     [--config training/configs/highlevel_run.yaml] [--set ppo.num_mini_batches=1 ...]
"""

from __future__ import annotations

import argparse
import sys

import torch

from anymal_prior_sim import robot as R
from anymal_prior_training import highlevel as H
from anymal_prior_training.envs.highlevel_env import LATENT_SIZE
from anymal_prior_training.lowlevel import resume, runner_config


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--config", default="training/configs/highlevel_run.yaml")
    ap.add_argument("--set", nargs="*", default=[], metavar="SECTION.KEY=VALUE")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    from rsl_rl.runners import OnPolicyRunner

    torch.set_num_threads(args.threads)
    cfg = H.load_config(args.config, None, args.set)
    H.check_action_settings(args.checkpoint, cfg)  # a converted checkpoint (action_units) needs its --set env.residual_scale
    cfg["env"]["nthread"] = args.threads
    env = H.make_env(cfg, 0)
    runner = OnPolicyRunner(env, runner_config(cfg, "highlevel"), log_dir=None, device="cpu")
    resume(runner, args.checkpoint)
    H.restore_curriculum(env, args.checkpoint)
    H.prepare_updates(runner, cfg["ppo"])
    alg = runner.alg
    kls: list[tuple[torch.Tensor, ...]] = []  # (KL, latent mean shift, its shared part, residual shift [rad]) per sample
    rad = cfg["env"]["residual_scale"] * torch.as_tensor(R.Actuation().action_scale, dtype=torch.float32)
    kl_of = alg.actor.get_kl_divergence

    def recording_kl(old, new):
        kl = kl_of(old, new)
        d = (new[0] - old[0])[:, :LATENT_SIZE]
        var2 = 2 * new[1][:, :LATENT_SIZE] ** 2
        mean_shift = (d ** 2 / var2).sum(-1)                      # each sample's own latent mean shift
        shared = (d.mean(0, keepdim=True) ** 2 / var2).sum(-1)    # the part every sample shares (the batch's mean shift)
        res = (new[0] - old[0])[:, LATENT_SIZE:] * rad
        kls.append((kl.detach().flatten().clone(), mean_shift.detach().clone(), shared.detach().clone(),
                    res.detach().pow(2).mean(-1).clone()))
        return kl

    alg.actor.get_kl_divergence = recording_kl
    explained: list[float] = []
    update = alg.update

    def recording_update(*a, **k):
        ret, val = alg.storage.returns.flatten(), alg.storage.values.flatten()
        explained.append(float(1 - torch.var(ret - val) / torch.var(ret)))
        kls.clear()
        return update(*a, **k)

    alg.update = recording_update
    runner.learn(1, init_at_random_ep_len=False)
    p = cfg["ppo"]
    print(f"{args.checkpoint}: {p['num_learning_epochs']} epochs x {p['num_mini_batches']} mini-batches of "
          f"{env.num_envs * p['num_steps_per_env'] // p['num_mini_batches']} samples, learning rate {alg.learning_rate:g} "
          f"(desired KL {p['desired_kl']}: the schedule lowers it above {2 * p['desired_kl']:g})")
    for i, (kl, shift, shared, res) in enumerate(kls):
        top = torch.sort(kl, descending=True).values[: max(1, kl.numel() // 100)]
        print(f"mini-batch {i:2d}: KL mean {float(kl.mean()):.4f}  median {float(kl.median()):.4f}  "
              f"p99 {float(torch.quantile(kl, 0.99)):.4f}  top 1 % share {float(top.sum() / kl.sum().clamp_min(1e-12)):.2f}  "
              f"latent mean shift {float(shift.mean()):.4f} (shared by all samples {float(shared.mean()):.4f})  "
              f"residual shift {float(res.mean().sqrt()):.5f} rad")
    print(f"critic: explained variance of the rollout's returns {explained[0]:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
