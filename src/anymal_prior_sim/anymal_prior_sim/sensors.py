"""Simulated exteroception: a VLP-16-pattern LiDAR and a ground-truth elevation map.

Both are plain functions of (model, data) or of the terrain, so the bridge, the training environment
and the tests share them.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import cached_property

import mujoco
import numpy as np

from .raycast import TerrainRaycaster, mujoco_cast
from .terrain import Terrain


@dataclass(frozen=True)
class LidarPattern:
    """Spinning multi-channel LiDAR: ``channels`` rings from ``elevation_min`` to ``elevation_max``."""

    channels: int = 16
    elevation_min_deg: float = -15.0
    elevation_max_deg: float = 15.0
    azimuth_resolution_deg: float = 0.2
    max_range: float = 100.0
    min_range: float = 0.3

    @cached_property
    def elevations(self) -> np.ndarray:
        return np.deg2rad(np.linspace(self.elevation_min_deg, self.elevation_max_deg, self.channels))

    @cached_property
    def azimuths(self) -> np.ndarray:
        n = int(round(360.0 / self.azimuth_resolution_deg))
        return np.arange(n) * (2 * np.pi / n)

    @cached_property
    def directions(self) -> np.ndarray:
        """Unit ray directions in the sensor frame [N, 3], azimuth-major (as a VLP-16 fires)."""
        az, el = np.meshgrid(self.azimuths, self.elevations, indexing="ij")
        d = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], -1)
        return d.reshape(-1, 3)

    @cached_property
    def rings(self) -> np.ndarray:
        return np.tile(np.arange(self.channels, dtype=np.uint16), len(self.azimuths))

    @property
    def num_rays(self) -> int:
        return self.channels * len(self.azimuths)


class LidarCaster:
    """Casts a pattern from a site against the terrain only (the robot never sees itself).

    ``caster="embree"`` (the default) uses ``raycast.TerrainRaycaster``; ``"mujoco"`` is the
    ``mj_multiRay`` reference, split over ``threads`` threads (it releases the GIL). Both skip
    upward rays when the sensor is above ``terrain_top`` (exact). Both give the same hits and
    distances to a few micrometres (``tests/test_raycast.py``). Hits beyond ``max_range`` are misses
    (``mj_multiRay`` returns them; its cutoff only culls geoms).
    """

    def __init__(self, model: mujoco.MjModel, site: str, pattern: LidarPattern, threads: int = 2,
                 terrain_top: float = np.inf, caster: str = "embree"):
        if caster not in ("embree", "mujoco"):
            raise ValueError(f"LiDAR caster: expected 'embree' or 'mujoco', got {caster!r}")
        self.model, self.pattern, self.terrain_top, self.caster = model, pattern, terrain_top, caster
        self.site_id = model.site(site).id
        # directions as [3, N] rows: rotating and gathering columns is 5-15x cheaper than the [N, 3]
        # row gathers (bench_raycast.py: the scan's numpy work was as large as the Embree cast)
        self._dirs_t = np.ascontiguousarray(pattern.directions.T)
        self._all = np.arange(pattern.num_rays)
        self._threads = max(1, threads)
        self._embree = TerrainRaycaster(model, threads) if caster == "embree" else None
        self._pool = ThreadPoolExecutor(self._threads) if self._threads > 1 and caster == "mujoco" else None
        # Embree's path works in float32 on one ray buffer kept across scans: the float64 gathers,
        # the per-scan [N, 6] allocation and the float64 round trip of the distances were 0.5-0.8 ms
        # of a 1.3 ms scan on flat (profiled in the bridge), more than the cast itself
        self._dirs32 = np.ascontiguousarray(pattern.directions, dtype=np.float32)
        self._rays = np.empty((pattern.num_rays, 6), dtype=np.float32)

    def _cast_mujoco(self, data: mujoco.MjData, directions: np.ndarray) -> np.ndarray:
        origin = data.site_xpos[self.site_id]
        bounds = np.linspace(0, len(directions), self._threads + 1).astype(int)
        parts = [directions[a:b] for a, b in zip(bounds[:-1], bounds[1:]) if b > a]
        cast = lambda d: mujoco_cast(self.model, data, origin, d, self.pattern.max_range)[0]  # noqa: E731
        results = list(self._pool.map(cast, parts)) if self._pool is not None and len(parts) > 1 else [cast(p) for p in parts]
        return np.concatenate(results) if results else np.zeros(0)

    def scan(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """Returns (points in the sensor frame [K, 3] float32, ring index [K]) of the rays that hit."""
        if self._embree is not None:
            return self._scan_embree(data)
        rot = data.site_xmat[self.site_id].reshape(3, 3)
        world = rot @ self._dirs_t  # [3, N]
        origin = data.site_xpos[self.site_id]
        # above the highest terrain point no upward ray can hit: exact, and half the rays
        idx = np.flatnonzero(world[2] < 0.0) if origin[2] > self.terrain_top else self._all
        dist = self._cast_mujoco(data, world[:, idx].T)
        ok = np.flatnonzero(dist >= self.pattern.min_range)  # misses and hits beyond max_range are -1
        hit = idx[ok]
        pts = (self._dirs_t[:, hit] * dist[ok]).T.astype(np.float32)
        return pts, self.pattern.rings[hit]

    def _scan_embree(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        # np.take, not fancy indexing, for every row gather (6x cheaper on [N, 3] float32 here), and
        # the origin written through a 12-byte view of the ray buffer (3x cheaper than a broadcast)
        rot = data.site_xmat[self.site_id].reshape(3, 3)
        above = data.site_xpos[self.site_id][2] > self.terrain_top  # decided in float64, as above
        origin = data.site_xpos[self.site_id].astype(np.float32)
        dirs, rings = self._dirs32, self.pattern.rings
        if above:  # the same exact cull of upward rays as above
            idx = np.flatnonzero(dirs @ rot[2].astype(np.float32) < 0.0)
            dirs, rings = np.take(dirs, idx, axis=0), np.take(rings, idx)
        rays = self._rays[: len(dirs)]
        rays.view(_XYZ)[:, 0] = origin.view(_XYZ)[0]
        np.matmul(dirs, rot.T.astype(np.float32), out=rays[:, 3:])
        dist = self._embree.first_hits(rays)
        ok = np.flatnonzero((dist >= self.pattern.min_range) & (dist <= self.pattern.max_range))  # inf: a miss
        return np.take(dirs, ok, axis=0) * np.take(dist, ok)[:, None], np.take(rings, ok)


_XYZ = np.dtype((np.void, 12))  # three float32 as one item


@dataclass(frozen=True)
class ElevationMapSpec:
    """A square robot-centric grid, axis-aligned with the map frame."""

    size: float = 4.0          # [m] edge length
    resolution: float = 0.04   # [m]

    @property
    def cells(self) -> int:
        return int(round(self.size / self.resolution))

    def cell_axes(self, centre_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World x of the cell centres along ix [n], and y along iy [n]."""
        off = (np.arange(self.cells) - self.cells / 2 + 0.5) * self.resolution
        return centre_xy[0] + off, centre_xy[1] + off

    def cell_centres(self, centre_xy: np.ndarray) -> np.ndarray:
        """World xy of every cell centre [n, n, 2], index (ix, iy)."""
        gx, gy = np.meshgrid(*self.cell_axes(centre_xy), indexing="ij")
        return np.stack([gx, gy], -1)


@dataclass
class GridMap:
    """A robot-centric 2.5D grid as the ElevationMap message lays it out (the one definition).

    Cell (ix, iy) covers x in [cx + (ix - n/2) r, cx + (ix - n/2 + 1) r), likewise y; NaN = unknown.
    """

    heights: np.ndarray          # [nx, ny]
    centre: np.ndarray           # [2] world/odom xy of the grid centre
    resolution: float

    def index(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        nx, ny = self.heights.shape
        ix = np.floor((xy[..., 0] - self.centre[0]) / self.resolution + nx / 2).astype(np.int64)
        iy = np.floor((xy[..., 1] - self.centre[1]) / self.resolution + ny / 2).astype(np.int64)
        inside = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
        return np.clip(ix, 0, nx - 1), np.clip(iy, 0, ny - 1), inside

    def height_at(self, xy: np.ndarray) -> np.ndarray:
        """Nearest-cell height at points [..., 2]; NaN outside the grid or where unknown."""
        ix, iy, inside = self.index(np.asarray(xy, dtype=np.float64))
        return np.where(inside, self.heights[ix, iy], np.nan)


def elevation_map(terrain: Terrain, spec: ElevationMapSpec, centre_xy: np.ndarray,
                  noise_std: float = 0.0, rng: np.random.Generator | None = None) -> np.ndarray:
    """Ground-truth heights around ``centre_xy`` [n, n] (float32), plus optional Gaussian noise."""
    h = terrain.height_grid(*spec.cell_axes(centre_xy))
    if noise_std > 0.0:
        h = h + (rng or np.random.default_rng()).normal(0.0, noise_std, size=h.shape)
    return h.astype(np.float32)
