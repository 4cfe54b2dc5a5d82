"""The actor's Gaussian with exploration noise correlated in time (AR(1)), for the high-level teacher.

rsl-rl's ``GaussianDistribution`` draws fresh noise every control step. At 50 Hz the legs low-pass
that white noise: a residual std of 0.1 rad moves a swing foot by a few millimetres, so PPO rarely
samples the coherent lift a stair edge needs (the teacher trips on 0.10 m risers at its first step).
Correlated noise explores whole-swing offsets at the same per-step marginal N(mean, std), as
colored-noise exploration does (Eberhard et al., "Pink Noise Is All You Need", ICLR 2023; an
Ornstein-Uhlenbeck process is its AR(1) case). The paper is silent on exploration noise.

``ColoredGaussianDistribution`` keeps one unit-variance AR(1) state per robot and action entry,
``e_t = c e_{t-1} + sqrt(1 - c^2) w_t`` with white ``w_t``, and samples ``mean + std * e_t``. The
marginal of every sample is the Gaussian's, so ``log_prob``, entropy and KL are the parent's and
PPO's ratio is the one rsl-rl computes. The state advances only on the rollout's samples (taken
with autograd off, in ``torch.inference_mode``); the update's own samples (autograd on; rsl-rl
discards them) are white and leave the state alone. A new batch size starts a fresh state. The
state dict is the parent's (``std_param`` / ``log_std_param``), so checkpoints load either way.
``correlated_from``: the first action entry the correlation applies to; those before it stay white
(16: the high-level's residuals correlated, its latent entries white).
"""

from __future__ import annotations

import math

import torch
from rsl_rl.modules.distribution import GaussianDistribution

DISTRIBUTION_CLASS = f"{__name__}:ColoredGaussianDistribution"


def correlation_time(correlation: float, dt: float) -> float:
    """The AR(1) coefficient's e-folding time [s] at control period ``dt`` (0 for white noise)."""
    return 0.0 if correlation <= 0.0 else -dt / math.log(correlation)


class ColoredGaussianDistribution(GaussianDistribution):
    def __init__(self, output_dim: int, init_std: float = 1.0, correlation: float = 0.0, correlated_from: int = 0,
                 **kwargs) -> None:
        if not 0.0 <= correlation < 1.0:
            raise ValueError(f"correlation: expected a float in [0, 1), got {correlation!r}")
        if not 0 <= correlated_from < output_dim:
            raise ValueError(f"correlated_from: expected an action entry in 0..{output_dim - 1}, got {correlated_from!r}")
        super().__init__(output_dim, init_std, **kwargs)
        self.correlation = float(correlation)
        # [A] entries whose noise is AR(1); a buffer, so it moves with the module to the actor's device
        self.register_buffer("correlated", torch.arange(output_dim) >= correlated_from, persistent=False)
        self._noise: torch.Tensor | None = None

    def sample(self) -> torch.Tensor:
        dist = self._distribution
        if torch.is_grad_enabled() and not torch.is_inference_mode_enabled():
            return dist.sample()  # an update's forward pass: not a rollout step
        white = torch.randn_like(dist.mean)
        if self._noise is None or self._noise.shape != white.shape:
            self._noise = white
        else:
            c = self.correlation
            self._noise = torch.where(self.correlated, c * self._noise + math.sqrt(1.0 - c * c) * white, white)
        return dist.mean + dist.stddev * self._noise
