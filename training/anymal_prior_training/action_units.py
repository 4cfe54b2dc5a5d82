"""Change the units of a teacher's residual action without changing the policy it runs.

  python -m anymal_prior_training.action_units --checkpoint IN.pt --out OUT.pt --residual-scale 0.8

Why: PPO's trust region (the KL and the clip) is spent per action entry in units of that entry's
noise, and Adam moves every output by about the same amount per step. The latent entries' noise is
0.15-0.3 of their units, the residuals' 1.0 of theirs, so 95 % of an update's KL goes to the latent
means (``tests/benchmarks/ppo_update_kl.py``) and the residual means, in radians, barely move. With
``residual_scale`` k times larger and the residual rows of the actor's output layer, and their noise
std, divided by k, the same policy (the same mean and noise in radians) is expressed in units in
which its residual noise is 1/k as large and the output layer's own steps move the residual means k
times as many radians. Measured (``tests/benchmarks/ppo_update_kl.py`` on s29c's iteration 16125,
``tests/benchmarks/results/ppo_update_kl.txt``): k = 4 moved them 1.2x as far in one update (0.0016
against 0.0013 rad RMS), and the latents still took 92 % of the KL: most of the residuals' motion comes
through the hidden layers, which the new units leave as they were.

The checkpoint's recorded action settings (``highlevel.action_settings``) take the new scale, so
what evaluates, exports, distils or resumes it must run ``--set env.residual_scale=<new>``.
"""

from __future__ import annotations

import argparse
import pathlib
import sys

import torch

from .checkpoints import CheckpointError, load_checkpoint
from .envs.highlevel_env import LATENT_SIZE


def output_layer(actor: dict) -> str:
    """The name prefix of the plain MLP actor's last linear layer (``mlp.<i>``)."""
    layers = sorted({int(k.split(".")[1]) for k in actor if k.startswith("mlp.") and k.endswith(".weight")})
    if not layers:
        raise CheckpointError("the actor is not rsl-rl's plain MLP (no mlp.<i>.weight): its output layer is not known here")
    return f"mlp.{layers[-1]}"


def rescale_residual(ck: dict, residual_scale: float) -> dict:
    """A copy of checkpoint ``ck`` whose actor outputs residual actions in units of
    ``residual_scale`` instead of its recorded one, running the same policy."""
    if not residual_scale > 0:
        raise ValueError(f"--residual-scale: expected > 0, got {residual_scale!r}")
    infos = ck.get("infos") or {}
    old = (infos.get("action") or {}).get("residual_scale") if isinstance(infos, dict) else None
    if not isinstance(old, (int, float)) or old <= 0:
        raise CheckpointError("the checkpoint records no residual_scale (infos.action) to convert from")
    ratio = float(old) / residual_scale
    actor = dict(ck["actor_state_dict"])
    last = output_layer(actor)
    for key in (f"{last}.weight", f"{last}.bias"):
        t = actor[key].clone()
        t[LATENT_SIZE:] *= ratio
        actor[key] = t
    if "distribution.std_param" in actor:
        t = actor["distribution.std_param"].clone()
        t[LATENT_SIZE:] *= ratio
        actor["distribution.std_param"] = t
    elif "distribution.log_std_param" in actor:
        t = actor["distribution.log_std_param"].clone()
        t[LATENT_SIZE:] += float(torch.log(torch.tensor(ratio)))
        actor["distribution.log_std_param"] = t
    else:
        raise CheckpointError("the actor has no distribution std parameter to rescale")
    out = {k: v for k, v in ck.items() if "optimizer" not in k}  # Adam's moments belong to the old units
    out["actor_state_dict"] = actor
    out["infos"] = {**infos, "action": {**infos["action"], "residual_scale": residual_scale}}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--residual-scale", type=float, required=True, help="the new env.residual_scale")
    args = ap.parse_args(argv)
    out = pathlib.Path(args.out)
    if out.resolve() == pathlib.Path(args.checkpoint).resolve():
        raise SystemExit("--out must not be the input checkpoint")
    src = load_checkpoint(args.checkpoint, ("actor_state_dict", "critic_state_dict"))
    ck = rescale_residual(src, args.residual_scale)
    out.parent.mkdir(parents=True, exist_ok=True)
    torch.save(ck, out)
    old = src["infos"]["action"]["residual_scale"]
    print(f"{out}: residual_scale {old} -> {args.residual_scale} (resume, evaluate and export it with "
          f"--set env.residual_scale={args.residual_scale})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
