"""A LiDAR cloud reduced to the fixed sparse conical pattern the policy sees.

Bins are azimuth x elevation around the LiDAR origin, axes of the base frame; each holds the nearest
range of the points that fall in it, clipped to ``max_range``; an empty bin reads ``max_range`` (no
return = nothing near). The default, 36 azimuths x 8 elevations over the VLP-16's +-15 deg, is 288
values whatever the cloud. Training casts one ray per bin centre (``directions``) and passes the hits
through the same rule (``reduce_centre_ranges``: ``reduce`` of points on the bin centres).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np


@dataclass(frozen=True)
class SparseCone:
    num_azimuth: int = 36
    elevation_min_deg: float = -16.0
    elevation_max_deg: float = 16.0
    num_elevation: int = 8
    max_range: float = 10.0
    min_range: float = 0.3   # closer returns are the robot itself or noise

    def __post_init__(self) -> None:
        if self.num_azimuth < 1 or self.num_elevation < 1 or self.elevation_max_deg <= self.elevation_min_deg:
            raise ValueError("sparse cone: need >= 1 bin per axis and elevation_max_deg > elevation_min_deg")
        if not 0 <= self.min_range < self.max_range:
            raise ValueError("sparse cone: need 0 <= min_range < max_range")

    @cached_property
    def azimuth_edges(self) -> np.ndarray:
        return np.linspace(-np.pi, np.pi, self.num_azimuth + 1)

    @cached_property
    def elevation_edges(self) -> np.ndarray:
        return np.deg2rad(np.linspace(self.elevation_min_deg, self.elevation_max_deg, self.num_elevation + 1))

    @property
    def size(self) -> int:
        return self.num_azimuth * self.num_elevation

    @cached_property
    def directions(self) -> np.ndarray:
        """Unit vectors of the bin centres [size, 3], index ia * num_elevation + ie."""
        az = (self.azimuth_edges[:-1] + self.azimuth_edges[1:]) / 2
        el = (self.elevation_edges[:-1] + self.elevation_edges[1:]) / 2
        a, e = np.meshgrid(az, el, indexing="ij")
        return np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], -1).reshape(-1, 3)

    def reduce(self, points: np.ndarray) -> np.ndarray:
        """Points [K, 3] relative to the LiDAR origin (base axes) -> ranges [size] (float32)."""
        return self.reduce_batch(np.asarray(points, dtype=np.float64).reshape(1, -1, 3))[0]

    def reduce_batch(self, points: np.ndarray) -> np.ndarray:
        """Clouds of N robots [N, K, 3] (NaN rows: no return) -> ranges [N, size] (float32).

        The one binning rule: ``reduce`` is this for N = 1, and training's batched cone goes through
        it too, so the node and training compute the same function of the same points."""
        p = np.asarray(points, dtype=np.float64)
        n, k = p.shape[0], p.shape[1]
        flat = p.reshape(-1, 3)
        r = np.sqrt(np.einsum("ij,ij->i", flat, flat))
        keep = np.flatnonzero(r >= self.min_range)  # NaN rows compare False: no return
        robot = keep // max(k, 1)
        p, r = flat[keep], r[keep]
        out = np.full(n * self.size, self.max_range)
        if len(r):
            az = np.arctan2(p[:, 1], p[:, 0])
            el = np.arcsin(np.clip(p[:, 2] / r, -1.0, 1.0))
            ia = np.clip(np.floor((az + np.pi) / (2 * np.pi) * self.num_azimuth).astype(np.int64), 0, self.num_azimuth - 1)
            ie = np.floor((el - self.elevation_edges[0]) / (self.elevation_edges[1] - self.elevation_edges[0])).astype(np.int64)
            ok = (ie >= 0) & (ie < self.num_elevation)
            np.minimum.at(out, robot[ok] * self.size + ia[ok] * self.num_elevation + ie[ok], np.minimum(r[ok], self.max_range))
        return out.reshape(n, self.size).astype(np.float32)

    def reduce_centre_ranges(self, t: np.ndarray) -> np.ndarray:
        """Distances [N, size] along the bin centres (``directions``; < 0, inf or NaN: no return) ->
        ranges [N, size] (float32): ``reduce_batch`` of the points ``directions * t`` without its binning.

        A bin's centre lies in that bin, so each such point is its own bin's only point and the
        binning (arctan2, arcsin, ``minimum.at``: ~5 ms for 512 robots) only keeps the range gate and
        the clip. ``tests/test_raycast.py`` checks this equals ``reduce_batch`` of the same points.
        Float32 input (Embree's) is gated in float32 against the bounds' float32 neighbours, which
        decides every value as the float64 comparison would, without a float64 copy of the batch."""
        t = np.asarray(t)
        far = np.float32(self.max_range)
        if t.dtype != np.float32:
            r = t.astype(np.float64)  # |directions * t| = t: the centres are unit vectors
            return np.where(r >= self.min_range, np.minimum(r, self.max_range), self.max_range).astype(np.float32)
        lo, hi = self._float32_gate
        return np.where((t >= lo) & (t <= hi), t, far)

    @cached_property
    def _float32_gate(self) -> tuple[np.float32, np.float32]:
        """(smallest float32 >= min_range, largest float32 <= max_range): for a float32 t, t >= lo is
        t >= min_range and t <= hi is t <= max_range, exactly; in between t is kept, outside it reads
        max_range (below min_range: no return; above max_range: the clip)."""
        lo, hi = np.float32(self.min_range), np.float32(self.max_range)
        if float(lo) < self.min_range:  # compared in float64 (a float32 against a Python float is float32)
            lo = np.nextafter(lo, np.float32(np.inf))
        if float(hi) > self.max_range:
            hi = np.nextafter(hi, np.float32(-np.inf))
        return lo, hi

    def cast_batch(self, caster, origins: np.ndarray, rotations: np.ndarray) -> np.ndarray:
        """Training's sparse cone for N robots in one call: one ray per bin centre from each LiDAR
        origin [N, 3] (world) with base orientation [N, 3, 3], cast on ``caster``
        (``anymal_prior_sim.raycast.TerrainRaycaster``) -> ranges [N, size]: the node's ``reduce`` of
        those hits, computed as ``reduce_centre_ranges``.

        The rays are built in float32 straight into the one buffer Embree reads (origins through a
        12-byte view, directions by a batched matmul into its last three columns), and the distances
        stay float32 (inf: a miss): the float64 rotation, the broadcast copies and the float64 round
        trip cost ~2 ms of a ~5 ms call for 512 robots (bench_raycast.py)."""
        origins = np.ascontiguousarray(origins, dtype=np.float32).reshape(-1, 3)
        rots = np.asarray(rotations, dtype=np.float32).reshape(-1, 3, 3)
        n = len(origins)
        rays = np.empty((n, self.size, 6), dtype=np.float32)
        rays.view(_XYZ)[:, :, 0] = origins.view(_XYZ)  # [N, 1] items broadcast along the cone
        np.matmul(self._directions32, np.swapaxes(rots, -1, -2), out=rays[:, :, 3:])  # [size, 3] @ [N, 3, 3]
        return self.reduce_centre_ranges(caster.first_hits(rays.reshape(-1, 6)).reshape(n, self.size))

    @cached_property
    def _directions32(self) -> np.ndarray:
        return np.ascontiguousarray(self.directions, dtype=np.float32)


_XYZ = np.dtype((np.void, 12))  # three float32 as one item
