"""The latent-parameter interface between FLD, the low-level policy and the high-level policy.

Per latent channel: phase phi (cycles, in [0, 1)), frequency f [Hz], amplitude a, offset b.
Two views:
  - ``command``: [..., 4 C] as (phi, f, a, b) per channel, channel-major: the paper's 16-number
    high-level latent command for C = 4;
  - ``observation``: [..., 5 C] as (sin 2 pi phi, cos 2 pi phi, (f, a, b) standardised with the
    dataset's statistics) per channel: what the low-level policy is fed (as in the FLD reference).

How a runtime forms latents (the one way; the policy node, the high-level environment and the
evaluation all do exactly this, and the low-level policy is trained on it):
  1. Start of a motion: the motion's start latent: phase, amplitude and offset the FLD encoder's
     output for a reference window of that motion, and per channel as frequency the rate at which
     that motion's encoded phase goes round (whole turns over the clip's loop / loop seconds), not the
     encoder's FFT frequency, whose channels are not harmonics of one another and drift apart when
     held (shipped per motion as ``start_latent`` in the policy's manifest;
     ``MotionLibrary.start_latent`` in training).
  2. Every control step (dt = 1 / policy rate): ``propagate``: phi <- (phi + f dt) mod 1, with f, a, b
     held. Training adds Gaussian noise to phi per step and to f, a, b once per motion.
  3. Switching motion: go back to 1 with the new motion's latent (its phase from the new clip, not
     continued from the old one).
  4. Feed ``observation(fab_mean, fab_std)`` with the statistics recorded in the policy's manifest.
     A channel whose amplitude is below ``STILL_AMPLITUDE`` has no oscillation and is fed frequency
     0 whatever its f says (see ``observation``).
A high-level policy that outputs a ``command`` instead is read with ``from_command`` and fed the same
way. Phase unit: cycles (not radians); channel order: the FLD's latent channels 0..C-1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

COMMAND_FIELDS = ("phase", "frequency", "amplitude", "offset")
PHASE_UNIT = "cycles"
# Below this |amplitude| a channel carries no motion (the encoder gives ~1e-8 on a quiet stance; the
# smallest amplitude of any moving clip is 0.019): its frequency is read as 0.
STILL_AMPLITUDE = 1e-3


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
        """``mean``/``std`` [3, C]: statistics of (f, a, b) over the dataset (the encoder's outputs).

        The FFT frequency of a channel without amplitude is the argmax of a spectrum of rounding
        noise (8-14 Hz on the quiet stance, 5.5 std out), while a started, propagated one has the
        phase rate, 0 Hz: the same stance reached the policy as two unrelated latents, and it stood
        on one and drifted ~0.08 m/s on the other. Frequency 0 for such channels makes them one."""
        f = np.where(np.abs(self.amplitude) < STILL_AMPLITUDE, 0.0, self.frequency)
        fab = (np.stack([f, self.amplitude, self.offset], -2) - mean) / std
        ang = 2 * np.pi * self.phase
        return np.concatenate([np.sin(ang)[..., None, :], np.cos(ang)[..., None, :], fab], -2).swapaxes(-1, -2).reshape(
            *self.phase.shape[:-1], -1)


def propagate(params: LatentParams, dt: float, phase_noise: float = 0.0,
              rng: np.random.Generator | None = None) -> LatentParams:
    """Step 2 above: one control step of the latent dynamics, phase noise std in cycles."""
    out = params.advance(dt)
    if phase_noise > 0.0:
        out.phase = (out.phase + phase_noise * (rng or np.random.default_rng()).standard_normal(out.phase.shape)) % 1.0
    return out
