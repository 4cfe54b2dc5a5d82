"""A robot-centric 2.5D elevation map accumulated from LiDAR clouds registered with odometry.

For robots without a ready map. The grid follows the robot in whole cells (so cells never blur),
keeps the max or the mean of the points per cell, forgets cells not seen for ``decay_s``, and is
NaN where nothing was ever seen. Binning is numpy (``np.maximum.at`` / ``bincount``): measured
against open3d's voxel_down_sample in tests/benchmarks/bench_perception.py.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from anymal_prior_sim.sensors import GridMap


@dataclass(frozen=True)
class MapBuilderConfig:
    size: float = 4.0          # [m] edge of the square grid
    resolution: float = 0.04   # [m]
    reduce: str = "max"        # "max": highest point per cell (tops of steps win); "mean"
    decay_s: float = 0.0       # forget cells not updated for this long; 0 keeps them
    min_z: float = -5.0        # [m] points outside [min_z, max_z] relative to the base are dropped
    max_z: float = 1.0

    def __post_init__(self) -> None:
        n = self.size / self.resolution
        if abs(n - round(n)) > 1e-6 or round(n) < 2:
            raise ValueError("map builder: size must be a multiple of resolution")
        if self.reduce not in ("max", "mean"):
            raise ValueError(f"map builder: reduce must be 'max' or 'mean', got '{self.reduce}'")


class MapBuilder:
    def __init__(self, config: MapBuilderConfig | None = None):
        self.config = c = config or MapBuilderConfig()
        self.n = int(round(c.size / c.resolution))
        self.heights = np.full((self.n, self.n), np.nan, dtype=np.float64)
        self.count = np.zeros((self.n, self.n))
        self.stamp = np.full((self.n, self.n), -np.inf)
        self.centre = np.zeros(2)
        self._centred = False

    def grid(self) -> GridMap:
        return GridMap(self.heights.astype(np.float32), self.centre.copy(), self.config.resolution)

    def _recentre(self, xy: np.ndarray) -> None:
        r = self.config.resolution
        new = np.round(np.asarray(xy[:2]) / r) * r
        if not self._centred:
            self.centre, self._centred = new, True
            return
        shift = np.round((new - self.centre) / r).astype(int)
        if not shift.any():
            return
        for arr, fill in ((self.heights, np.nan), (self.count, 0.0), (self.stamp, -np.inf)):
            moved = np.full_like(arr, fill)
            dx, dy = shift
            src = arr[max(dx, 0) : self.n + min(dx, 0), max(dy, 0) : self.n + min(dy, 0)]
            moved[max(-dx, 0) : self.n + min(-dx, 0), max(-dy, 0) : self.n + min(-dy, 0)] = src
            arr[...] = moved
        self.centre = new

    def update(self, points_odom: np.ndarray, base_position: np.ndarray, stamp: float) -> int:
        """Fuse one registered cloud [K, 3] (odom frame); returns the number of cells it touched."""
        c = self.config
        self._recentre(base_position)
        p = np.asarray(points_odom, dtype=np.float64).reshape(-1, 3)
        dz = p[:, 2] - base_position[2]
        p = p[np.isfinite(p).all(axis=1) & (dz >= c.min_z) & (dz <= c.max_z)]
        grid = GridMap(self.heights, self.centre, c.resolution)
        ix, iy, inside = grid.index(p[:, :2])
        flat = ix[inside] * self.n + iy[inside]
        z = p[inside, 2]
        if c.decay_s > 0:
            stale = stamp - self.stamp > c.decay_s
            self.heights[stale], self.count[stale] = np.nan, 0.0
        if not len(flat):
            return 0
        cnt = np.bincount(flat, minlength=self.n * self.n).reshape(self.n, self.n)
        seen = cnt > 0
        if c.reduce == "max":
            top = np.full(self.n * self.n, -np.inf)
            np.maximum.at(top, flat, z)
            top = top.reshape(self.n, self.n)
            self.heights[seen] = np.fmax(self.heights[seen], top[seen])
        else:
            s = np.bincount(flat, weights=z, minlength=self.n * self.n).reshape(self.n, self.n)
            old = np.nan_to_num(self.heights[seen]) * self.count[seen]
            self.heights[seen] = (old + s[seen]) / (self.count[seen] + cnt[seen])
        self.count[seen] += cnt[seen]
        self.stamp[seen] = stamp
        return int(seen.sum())
