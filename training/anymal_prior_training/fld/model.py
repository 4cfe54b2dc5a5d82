"""The FLD network: the one definition, imported by training, export, the policy and tests.

Encoder Conv1d 64-64-C (kernel = segment length, 'same' padding, BatchNorm + ELU), per latent
channel: frequency, amplitude and offset from the FFT of the channel over the window, phase from
Linear(H -> 2) + atan2. The latent trajectory of a shift i is a sin(2 pi (f (tau + i dt) + phi)) + b
over the window's time axis tau; the decoder Conv1d 64-64-D mirrors the encoder. The paper's table
lists ELU after the decoder's last layer too; we leave that layer linear, since normalised states
are not bounded below by -1.
"""

from __future__ import annotations

import math

import torch
from torch import nn


def _conv_block(c_in: int, c_out: int, k: int, act: bool = True) -> list[nn.Module]:
    layers: list[nn.Module] = [nn.Conv1d(c_in, c_out, k, padding="same", padding_mode="replicate")]
    if act:
        layers += [nn.BatchNorm1d(c_out), nn.ELU()]
    return layers


def fft_params(z: torch.Tensor, dt: float) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Frequency [Hz], amplitude and offset per channel of latent windows z [B, C, H].

    f = sum(freq * power) / sum(power), a = 2 sqrt(sum(power)) / H, b = DC / H, over the
    non-DC rFFT bins.
    """
    h = z.shape[-1]
    spec = torch.fft.rfft(z, dim=-1)
    power = spec[..., 1:].abs() ** 2
    freqs = torch.fft.rfftfreq(h, d=dt, dtype=z.dtype, device=z.device)[1:]
    total = power.sum(-1).clamp_min(1e-12)
    f = (power * freqs).sum(-1) / total
    a = 2.0 * torch.sqrt(total) / h
    b = spec[..., 0].real / h
    return f, a, b


class FLD(nn.Module):
    def __init__(self, state_dim: int, segment_length: int = 31, latent_channels: int = 4, hidden: int = 64,
                 dt: float = 0.02):
        super().__init__()
        self.state_dim, self.h, self.c, self.dt = state_dim, segment_length, latent_channels, dt
        k = segment_length
        self.encoder = nn.Sequential(*_conv_block(state_dim, hidden, k), *_conv_block(hidden, hidden, k),
                                     *_conv_block(hidden, latent_channels, k))
        self.phase_heads = nn.ModuleList(nn.Linear(segment_length, 2) for _ in range(latent_channels))
        self.decoder = nn.Sequential(*_conv_block(latent_channels, hidden, k), *_conv_block(hidden, hidden, k),
                                     *_conv_block(hidden, state_dim, k, act=False))
        tau = (torch.arange(segment_length) - (segment_length - 1) / 2) * dt
        self.register_buffer("tau", tau)

    def encode(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """State windows [B, D, H] -> (phase in [-0.5, 0.5), frequency, amplitude, offset), each [B, C]."""
        z = self.encoder(x)
        f, a, b = fft_params(z, self.dt)
        xy = torch.stack([head(z[:, i]) for i, head in enumerate(self.phase_heads)], 1)  # [B, C, 2]
        phase = torch.atan2(xy[..., 1], xy[..., 0]) / (2 * math.pi)
        return phase, f, a, b

    def latent(self, phase: torch.Tensor, f: torch.Tensor, a: torch.Tensor, b: torch.Tensor,
               shift: torch.Tensor | int = 0) -> torch.Tensor:
        """Latent trajectories [B, C, H], or [B, N, C, H] for a vector of shifts [N]."""
        shift = torch.as_tensor(shift, dtype=self.tau.dtype, device=self.tau.device)
        if shift.ndim == 0:
            arg = f[..., None] * self.tau + phase[..., None] + f[..., None] * shift * self.dt
            return a[..., None] * torch.sin(2 * math.pi * arg) + b[..., None]
        arg = (f[:, None, :, None] * (self.tau + shift[None, :, None, None] * self.dt)
               + phase[:, None, :, None])
        return a[:, None, :, None] * torch.sin(2 * math.pi * arg) + b[:, None, :, None]

    def decode(self, z: torch.Tensor) -> torch.Tensor:
        return self.decoder(z)

    def forward(self, x: torch.Tensor, horizon: int) -> torch.Tensor:
        """Reconstructions of the windows shifted by 0..horizon [B, N+1, D, H] from window 0 [B, D, H]."""
        phase, f, a, b = self.encode(x)
        z = self.latent(phase, f, a, b, torch.arange(horizon + 1))
        bsz, n = z.shape[:2]
        return self.decode(z.reshape(bsz * n, self.c, self.h)).reshape(bsz, n, self.state_dim, self.h)


def fld_loss(recon: torch.Tensor, target: torch.Tensor, decay: float = 1.0) -> torch.Tensor:
    """sum_i decay^i MSE(s_{t+i}, s_hat_{t+i}) over the propagation horizon; [B, N+1, D, H] each."""
    per_shift = ((recon - target) ** 2).mean(dim=(0, 2, 3))
    weights = decay ** torch.arange(per_shift.shape[0], dtype=per_shift.dtype, device=per_shift.device)
    return (weights * per_shift).sum()
