"""The distilled student: a GRU belief encoder and a high-level head (Miki et al. 2022's design).

Input: the ``observations.student_policy`` vector; output: the 28-number high-level action
(``observations.HIGHLEVEL_ACTION``: absolute latent command for the frozen low-level prior, joint
residuals in the prior's action units). The hidden state is an explicit input and output so that
the exported ONNX graph is stateless and the runtime (policy node) owns the state: kept across
ticks, reset on a new goal, a reset or a stop.

The layers are rsl-rl's ``RNNModel`` with a GRU (observation normaliser, GRU, MLP on the GRU's
output), the model distillation trains, so ``from_rsl_rl`` copies a trained one weight for weight.
"""

from __future__ import annotations

import torch
from rsl_rl.modules import MLP
from torch import nn


def with_last_phase(out: torch.Tensor, obs: torch.Tensor, latent_start: int, channels: int) -> torch.Tensor:
    """Actions [B, A] whose phase entries are shifts, made absolute by adding the phase of the latent
    last run, the angle of its (sin, cos) in the raw observation (``LatentParams.observation``'s
    layout: sin, cos, f, a, b per channel); cycles."""
    x = obs[:, latent_start:latent_start + 5 * channels].reshape(-1, channels, 5)
    phase = torch.atan2(x[..., 0], x[..., 1]) / (2 * torch.pi)  # [B, C]
    lat = out[:, :4 * channels].reshape(-1, channels, 4)
    lat = torch.cat([lat[..., :1] + phase[..., None], lat[..., 1:]], -1).reshape(-1, 4 * channels)
    return torch.cat([lat, out[:, 4 * channels:]], -1)


class StudentPolicy(nn.Module):
    def __init__(self, obs_dim: int, action_dim: int = 28, hidden: int = 64, layers: int = 1,
                 head: tuple[int, ...] = (256, 128), eps: float = 1e-2, latent_start: int | None = None,
                 channels: int = 4):
        super().__init__()
        # phase outputs are shifts from the phase last run, read from the observation's latent
        # (distillation.StudentRNN); None: absolute (an untrained student, exported for plumbing)
        self.latent_start, self.channels = latent_start, channels
        self.obs_dim, self.action_dim, self.hidden, self.layers = obs_dim, action_dim, hidden, layers
        self.register_buffer("obs_mean", torch.zeros(obs_dim))
        self.register_buffer("obs_std", torch.ones(obs_dim))
        self.eps = eps  # rsl-rl's EmpiricalNormalization: (x - mean) / (std + eps)
        self.gru = nn.GRU(obs_dim, hidden, num_layers=layers)
        self.head = MLP(hidden, action_dim, list(head), "elu")

    @classmethod
    def from_rsl_rl(cls, model: nn.Module) -> "StudentPolicy":
        """The same function as a trained ``rsl_rl.models.RNNModel`` (GRU) acting deterministically
        (a Gaussian output's mean is the MLP's output: its exploration noise is not exported)."""
        gru = model.rnn.rnn
        if not isinstance(gru, nn.GRU):
            raise ValueError("expected an RNNModel with a GRU")
        if model.distribution is not None and model.distribution.input_dim != model.mlp[-1].out_features:
            raise ValueError("expected the MLP's output to be the action (no output distribution or a Gaussian)")
        head = tuple(m.out_features for m in model.mlp if isinstance(m, nn.Linear))[:-1]
        out = cls(gru.input_size, model.mlp[-1].out_features, gru.hidden_size, gru.num_layers, head,
                  latent_start=getattr(model, "latent_start", None), channels=getattr(model, "channels", 4))
        if model.obs_normalization:
            out.obs_mean.copy_(model.obs_normalizer._mean[0])
            out.obs_std.copy_(model.obs_normalizer._std[0])
            out.eps = model.obs_normalizer.eps
        else:  # identity: (x - 0) / (1 - eps + eps)
            out.obs_std.fill_(1.0 - out.eps)
        out.gru.load_state_dict(gru.state_dict())
        out.head.load_state_dict(model.mlp.state_dict())
        return out

    def initial_state(self, batch: int = 1) -> torch.Tensor:
        return torch.zeros(self.layers, batch, self.hidden)

    def forward(self, obs: torch.Tensor, h: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """obs [B, D], h [layers, B, H] -> (action [B, A], h')."""
        belief, h_next = self.gru(((obs - self.obs_mean) / (self.obs_std + self.eps))[None], h)
        out = self.head(belief[0])
        if self.latent_start is not None:
            out = with_last_phase(out, obs, self.latent_start, self.channels)
        return out, h_next


def export_onnx(model: StudentPolicy, path: str) -> None:
    model.eval()
    torch.onnx.export(model, (torch.zeros(1, model.obs_dim), model.initial_state()), path,
                      input_names=["obs", "h_in"], output_names=["action", "h_out"], opset_version=18, dynamo=False)
