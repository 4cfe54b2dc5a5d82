"""The latent-parameter interface between FLD, the low-level policy and the high-level policy.

Per latent channel: phase phi (cycles, in [0, 1)), frequency f [Hz], amplitude a, offset b. The
phase advances by f dt each control step. Two views:
  - ``command``: [..., 4 C] as (phi, f, a, b) per channel, channel-major: the paper's 16-number
    high-level latent command for C = 4;
  - ``observation``: [..., 5 C] as (sin 2 pi phi, cos 2 pi phi, (f, a, b) standardised with the
    dataset's statistics) per channel: what the low-level policy is fed (as in the FLD reference).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

COMMAND_FIELDS = ("phase", "frequency", "amplitude", "offset")


@dataclass
class LatentParams:
    phase: np.ndarray
    frequency: np.ndarray
    amplitude: np.ndarray
    offset: np.ndarray

    def advance(self, dt: float, steps: int = 1) -> "LatentParams":
        return LatentParams((self.phase + self.frequency * dt * steps) % 1.0, self.frequency, self.amplitude, self.offset)

    def command(self) -> np.ndarray:
        return np.stack([self.phase % 1.0, self.frequency, self.amplitude, self.offset], -1).reshape(
            *self.phase.shape[:-1], -1)

    @classmethod
    def from_command(cls, v: np.ndarray, channels: int) -> "LatentParams":
        v = np.asarray(v, dtype=np.float64)
        if v.shape[-1] != 4 * channels:
            raise ValueError(f"latent command has {v.shape[-1]} values, expected 4 x {channels} channels")
        r = v.reshape(*v.shape[:-1], channels, 4)
        return cls(r[..., 0] % 1.0, r[..., 1], r[..., 2], r[..., 3])

    def observation(self, mean: np.ndarray, std: np.ndarray) -> np.ndarray:
        """``mean``/``std`` [3, C]: statistics of (f, a, b) over the dataset."""
        fab = (np.stack([self.frequency, self.amplitude, self.offset], -2) - mean) / std
        ang = 2 * np.pi * self.phase
        return np.concatenate([np.sin(ang)[..., None, :], np.cos(ang)[..., None, :], fab], -2).swapaxes(-1, -2).reshape(
            *self.phase.shape[:-1], -1)
