"""Reference motions for imitation: clips as looping arrays plus their FLD latents, per frame.

The encoder is deterministic and its input is the ground-truth reference window (the paper bypasses
the decoder and uses ground-truth targets), so the latent parameters of every (clip, frame) are
computed once here, from the clip tiled around itself, instead of in the step loop.
"""

from __future__ import annotations

import numpy as np
import torch

from ..fld.data import all_windows
from anymal_prior_policy.latent import LatentParams
from ..fld.model import FLD
from ..motion.clip import JOINT_CHANNELS, MotionClip


class MotionLibrary:
    def __init__(self, clips: list[MotionClip], fld: FLD, fld_ckpt: dict):
        self.clips = clips
        self.names = [c.name for c in clips]
        self.gaits = [c.gait for c in clips]
        channels, mean, std = tuple(fld_ckpt["channels"]), fld_ckpt["mean"], fld_ckpt["std"]
        h = fld.h
        # clips loop: frame P equals frame 0 (up to the forward displacement of the base)
        self.period = np.array([c.num_frames - 1 for c in clips])
        self.joint_pos = [c.joint_pos[:-1] for c in clips]
        self.joint_vel = [c.joint_vel[:-1] for c in clips]
        self.lin_vel = [c.base_lin_vel[:-1] for c in clips]
        self.ang_vel = [c.base_ang_vel[:-1] for c in clips]
        self.gravity = [c.gravity[:-1] for c in clips]
        self.height = [c.base_pos[:-1, 2] for c in clips]
        self.quat = [c.base_quat[:-1] for c in clips]
        self._fld = fld
        self._fld_mean, self._fld_std = np.asarray(mean), np.asarray(std)
        has_joints = set(JOINT_CHANNELS) <= set(channels)
        self._joint_channels = [channels.index(c) for c in JOINT_CHANNELS] if has_joints else None
        self.latent = []
        with torch.no_grad():
            for c, p in zip(clips, self.period):
                looped = _loop(c, 3)
                phase, f, a, b = fld.encode(all_windows(looped, channels, mean, std, h))
                # window starting at s is centred on frame s + h//2: take the middle copy's frames
                start = p - h // 2
                sl = slice(start, start + p)
                self.latent.append(np.stack([phase[sl].numpy() % 1.0, f[sl].numpy(), a[sl].numpy(), b[sl].numpy()], -1))
        # per clip and channel: the cycles the encoded phase goes round over the loop, per second
        self.phase_rate = np.stack([_phase_cycles(lat[..., 0]) * c.fps / len(lat) for c, lat in zip(clips, self.latent)])
        allp = np.concatenate(self.latent)  # [*, C, 4]
        self.fab_mean = allp[..., 1:].mean(0).T  # [3, C]
        self.fab_std = allp[..., 1:].std(0).T + 1e-6
        self.channels = allp.shape[1]
        # stacked for vectorised lookup
        self._offset = np.concatenate([[0], np.cumsum(self.period)[:-1]])
        cat = lambda xs: np.concatenate(xs)  # noqa: E731
        self._jp, self._jv, self._lv, self._av = cat(self.joint_pos), cat(self.joint_vel), cat(self.lin_vel), cat(self.ang_vel)
        self._g, self._h, self._q, self._lat = cat(self.gravity), cat(self.height), cat(self.quat), cat(self.latent)

    def __len__(self) -> int:
        return len(self.clips)

    def index(self, clip: np.ndarray, frame: np.ndarray) -> np.ndarray:
        return self._offset[clip] + frame % self.period[clip]

    def reference(self, clip: np.ndarray, frame: np.ndarray) -> dict[str, np.ndarray]:
        i = self.index(clip, frame)
        return {"joint_pos": self._jp[i], "joint_vel": self._jv[i], "lin_vel": self._lv[i], "ang_vel": self._av[i],
                "gravity": self._g[i], "height": self._h[i], "quat": self._q[i]}

    def latent_at(self, clip: np.ndarray, frame: np.ndarray) -> LatentParams:
        """The encoder's latent of the reference window centred on (clip, frame)."""
        p = self._lat[self.index(clip, frame)]
        return LatentParams(p[..., 0].copy(), p[..., 1].copy(), p[..., 2].copy(), p[..., 3].copy())

    def start_latent(self, clip: np.ndarray, frame: np.ndarray) -> LatentParams:
        """The latent a runtime starts a motion with and then propagates (``anymal_prior_policy/latent.py``):
        the encoder's phase, amplitude and offset at (clip, frame), and per channel the frequency at
        which the clip's encoded phase actually goes round (``phase_rate``), not the encoder's FFT
        estimate. The FFT frequencies of one motion are not harmonics of one another (trot: 1.25, 2.38,
        1.16, 1.43 Hz for a 1.30 Hz stride; a channel whose phase never turns still reports 2-3 Hz), so
        held for seconds they slid the channels apart into latents no frame of the clip has: the FLD
        decoder's pose from them was up to 0.19 rad off the matched reference frame on trots and paces
        after a second, against 0.03-0.06 with the phase rate (``latent_drift`` measures both)."""
        lat = self.latent_at(clip, frame)
        lat.frequency = self.phase_rate[clip].copy()
        return lat

    def latent_obs(self, clip: np.ndarray, frame: np.ndarray) -> np.ndarray:
        return self.latent_at(clip, frame).observation(self.fab_mean, self.fab_std)

    @torch.no_grad()
    def decoded_joint_pos(self, lat: LatentParams) -> np.ndarray | None:
        """The joint positions [N, 12] (JOINT_NAMES order) the FLD decoder makes of ``lat``: the centre
        frame of its reconstruction. The policy sees only the latent, so this is the reference as far as
        the latent can tell it; its distance to the clip's frame is a floor under the policy's joint
        error. None where the FLD's state has no joint-position channels."""
        if self._joint_channels is None:
            return None
        t = lambda x: torch.as_tensor(np.asarray(x), dtype=torch.float32)  # noqa: E731
        z = self._fld.latent(t(lat.phase), t(lat.frequency), t(lat.amplitude), t(lat.offset))
        rec = self._fld.decode(z)[:, :, self._fld.h // 2].numpy() * self._fld_std + self._fld_mean
        return rec[:, self._joint_channels]

    def match_phase(self, clip: np.ndarray, guess: np.ndarray, phase: np.ndarray, amplitude: np.ndarray,
                    window: int = 8) -> np.ndarray:
        """The frame of ``clip`` within ``window`` frames of ``guess`` whose encoded phases are nearest
        ``phase`` [N, C] (circular distance, weighted by ``amplitude``): the reference a propagated
        latent describes. Searching near the guess keeps channels at twice the stride rate from
        aliasing to the other half of the stride."""
        cand = guess[:, None] + np.arange(-window, window + 1)[None, :]            # [N, K]
        ph = self._lat[self.index(np.repeat(clip[:, None], cand.shape[1], 1), cand)][..., 0]  # [N, K, C]
        w = np.abs(amplitude)[:, None, :] + 1e-6
        cost = np.sum(w * (1.0 - np.cos(2 * np.pi * (ph - phase[:, None, :]))), -1)
        return cand[np.arange(len(cand)), np.argmin(cost, 1)] % self.period[clip]


def _phase_cycles(phase: np.ndarray) -> np.ndarray:
    """Whole turns [C] of per-frame phases [P, C] (cycles) over one loop of a clip, the step from the
    last frame back to the first included: an integer for a looping clip, each step taken as the
    shortest way round (phases move well under half a cycle a frame)."""
    step = np.diff(np.concatenate([phase, phase[:1]]), axis=0)
    return np.round(np.sum((step + 0.5) % 1.0 - 0.5, axis=0))


def _loop(c: MotionClip, copies: int) -> MotionClip:
    """The clip's state channels repeated (velocities, gravity and joints are periodic)."""
    rep = lambda a: np.concatenate([a[:-1]] * copies + [a[-1:]])  # noqa: E731
    return MotionClip(c.name, c.gait, c.source, c.synthetic, rep(c.base_pos), rep(c.base_quat), rep(c.joint_pos),
                      rep(c.joint_vel), rep(c.base_lin_vel), rep(c.base_ang_vel), rep(c.gravity), rep(c.foot_pos))
