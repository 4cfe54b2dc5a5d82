"""Noise and fault models of exteroception, for the student's training only.

Applied to batches of foot scans [N, F, P] and sparse LiDAR ranges [N, B]: Gaussian height noise,
outliers, a per-episode offset plus a slow drift, and missing patches (contiguous runs of samples
that read as unknown and are filled the same way as the perception node fills them). Nothing here
runs in the nodes: the real sensors bring their own.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .foot_scan import UNKNOWN_FILL


@dataclass(frozen=True)
class ExteroNoiseConfig:
    height_std: float = 0.02        # [m] per sample
    outlier_prob: float = 0.01      # per sample
    outlier_scale: float = 0.3      # [m] uniform +- on an outlier
    offset_std: float = 0.03        # [m] per-episode constant offset per foot
    drift_std: float = 0.002        # [m] random-walk step per update
    missing_prob: float = 0.02      # per foot and update: a run of samples goes missing
    missing_fraction: float = 0.25  # length of that run, as a fraction of the foot's samples
    range_std: float = 0.05         # [m] on sparse LiDAR ranges
    range_dropout: float = 0.02     # per bin: reads as empty (max range)


class ExteroNoise:
    """Stateful per environment (offsets and drift persist until ``reset``)."""

    def __init__(self, num_envs: int, num_feet: int, config: ExteroNoiseConfig | None = None,
                 rng: np.random.Generator | None = None):
        self.config = config or ExteroNoiseConfig()
        self.rng = rng or np.random.default_rng()
        self.offset = np.zeros((num_envs, num_feet))
        self.drift = np.zeros((num_envs, num_feet))
        self.reset(np.arange(num_envs))

    def reset(self, env_ids: np.ndarray) -> None:
        self.offset[env_ids] = self.rng.normal(0, self.config.offset_std, self.offset[env_ids].shape)
        self.drift[env_ids] = 0.0

    def foot_scans(self, scans: np.ndarray) -> np.ndarray:
        c, rng = self.config, self.rng
        n, f, p = scans.shape
        self.drift += rng.normal(0, c.drift_std, self.drift.shape)
        out = scans + rng.normal(0, c.height_std, scans.shape) + (self.offset + self.drift)[..., None]
        outlier = rng.random(scans.shape) < c.outlier_prob
        out = np.where(outlier, out + rng.uniform(-c.outlier_scale, c.outlier_scale, scans.shape), out)
        run = max(1, int(round(c.missing_fraction * p)))
        lose = rng.random((n, f)) < c.missing_prob
        if lose.any():
            start = rng.integers(0, p, size=(n, f))
            idx = (start[..., None] + np.arange(run)) % p
            mask = np.zeros(scans.shape, dtype=bool)
            ni, fi = np.nonzero(lose)
            mask[ni[:, None], fi[:, None], idx[ni, fi]] = True
            out = np.where(mask, UNKNOWN_FILL, out)
        return out

    def sparse_ranges(self, ranges: np.ndarray, max_range: float) -> np.ndarray:
        c, rng = self.config, self.rng
        out = np.clip(ranges + rng.normal(0, c.range_std, ranges.shape), 0.0, max_range)
        return np.where(rng.random(ranges.shape) < c.range_dropout, max_range, out).astype(np.float32)
