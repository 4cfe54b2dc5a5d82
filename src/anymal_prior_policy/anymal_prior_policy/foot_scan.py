"""Foot-centred height scans: the terrain the high-level policy sees around each foot.

The same function runs in the training environment (height source: the terrain generator), in the
perception node (height source: an elevation map) and in tests, so the policy gets the same
numbers everywhere. Unknown samples (NaN from a map) are replaced by ``UNKNOWN_FILL`` (0: level with
the foot) and counted, so that no NaN reaches the policy and the caller can mark the scan invalid.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Callable

import numpy as np

UNKNOWN_FILL = 0.0

HeightSource = Callable[[np.ndarray], np.ndarray]  # world xy [..., 2] -> heights [...] (NaN = unknown)


@dataclass(frozen=True)
class RingPattern:
    """Rings of samples around a foot; the published ANYmal pattern is the default (52 per foot)."""

    radii: tuple[float, ...] = (0.08, 0.16, 0.26, 0.36, 0.48)
    counts: tuple[int, ...] = (6, 8, 10, 12, 16)

    def __post_init__(self) -> None:
        if len(self.radii) != len(self.counts) or not self.radii:
            raise ValueError(f"ring pattern: {len(self.radii)} radii but {len(self.counts)} counts")
        if any(r <= 0 for r in self.radii) or any(c < 1 for c in self.counts):
            raise ValueError("ring pattern: radii must be > 0 and counts >= 1")

    @cached_property
    def offsets(self) -> np.ndarray:
        """Sample offsets in the yaw-aligned foot frame [P, 2], ring by ring, counter-clockwise from +x."""
        out = [np.stack([r * np.cos(a), r * np.sin(a)], -1)
               for r, c in zip(self.radii, self.counts) for a in [np.arange(c) * 2 * np.pi / c]]
        return np.concatenate(out)

    @property
    def points_per_foot(self) -> int:
        return int(sum(self.counts))


def sample_points(pattern: RingPattern, feet_xy: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """World xy of every sample [..., F, P, 2] for feet [..., F, 2] and base yaw [...]."""
    c, s = np.cos(yaw)[..., None, None], np.sin(yaw)[..., None, None]
    ox, oy = pattern.offsets[:, 0], pattern.offsets[:, 1]
    rx, ry = c * ox - s * oy, s * ox + c * oy  # [..., 1, P]
    return np.stack([feet_xy[..., :, None, 0] + rx, feet_xy[..., :, None, 1] + ry], -1)


def foot_scan(height: HeightSource, pattern: RingPattern, feet: np.ndarray, yaw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(terrain height minus foot height [..., F, P], unknown fraction [...]).

    ``feet`` are foot positions [..., F, 3] in the height source's frame.
    """
    feet = np.asarray(feet, dtype=np.float64)
    h = height(sample_points(pattern, feet[..., :2], np.asarray(yaw, dtype=np.float64)))
    rel = h - feet[..., :, None, 2]
    unknown = ~np.isfinite(rel)
    rel = np.where(unknown, UNKNOWN_FILL, rel)
    return rel, unknown.reshape(*unknown.shape[:-2], -1).mean(-1)
