"""The residual head's own learning rate: the actor's output rows of the joint residuals take a
step ``ppo.residual_head_lr_scale`` times the one rsl-rl's schedule gives every other weight.

Why: rsl-rl's adaptive schedule sets one learning rate from the KL of the whole action, and with
the latents' std at 0.14-0.3 against the residuals' 1.0 nearly all of that KL is the latents' mean
shift (``tests/benchmarks/ppo_update_kl.py``): the schedule holds the rate at 1e-5 to 5e-5 and the
residual means move about 0.001 rad an update. Raising the latents' noise (``ppo.latent_noise_std``)
lets the rate rise but pays for it in every rollout. Scaling the residual rows' step instead moves
the residuals faster while the latents keep theirs; the KL the residuals add is cheap at std 1.0,
and the schedule still sees it (the rows' extra KL lowers the shared rate if it grows).

Adam's step does not depend on the gradient's scale, so a gradient hook cannot do this: the
optimizer's step hooks keep the rows before the step and stretch their change after it, which is a
learning rate of ``scale`` x the schedule's for those rows (Adam's moments are untouched). The
actor's state dict is unchanged: checkpoints, exports and distillation do not know it was used.
"""

from __future__ import annotations

import torch

from anymal_prior_sim.params import ConfigError

from .action_units import output_layer
from .checkpoints import CheckpointError
from .envs.highlevel_env import LATENT_SIZE


def scale_residual_head_lr(runner, scale: float) -> None:
    """Make the residual output rows of ``runner``'s actor learn at ``scale`` x the shared rate
    (1.0: leave the optimizer alone)."""
    if scale == 1.0:
        return
    actor = runner.alg.actor
    try:
        layer = actor.get_submodule(output_layer(actor.state_dict()))
    except CheckpointError as e:
        raise ConfigError(f"ppo.residual_head_lr_scale: {e}") from None
    if layer.out_features <= LATENT_SIZE:
        raise ConfigError(f"ppo.residual_head_lr_scale: the actor's output has {layer.out_features} entries, "
                          f"no residual rows after the {LATENT_SIZE} latent ones")
    rows = slice(LATENT_SIZE, None)
    params = [p for p in (layer.weight, layer.bias) if p is not None]
    before: list[torch.Tensor] = []

    def keep(optimizer, args, kwargs) -> None:
        before[:] = [p.detach()[rows].clone() for p in params]

    def stretch(optimizer, args, kwargs) -> None:
        with torch.no_grad():
            for p, old in zip(params, before):
                p[rows] = old + scale * (p[rows] - old)

    runner.alg.optimizer.register_step_pre_hook(keep)
    runner.alg.optimizer.register_step_post_hook(stretch)
