"""A LiDAR cloud reduced to the fixed sparse conical pattern the policy sees.

Bins are azimuth x elevation around the LiDAR origin, axes of the base frame. Each bin reads one
ray of the LiDAR itself (``lidar``, the VLP-16 pattern the bridge casts): the lowest ring whose
elevation lies in the bin, at the ring azimuth nearest the bin's centre. Its value is that ray's
range, clipped to ``max_range``; no return (or one nearer than ``min_range``) reads ``max_range``
(nothing near). The default, 36 azimuths x 8 elevations over the VLP-16's +-15 deg, is 288 values.

The node and training compute the same function of the same sensor: the perception node picks
those rays' returns out of the cloud (``reduce``), training casts exactly those rays
(``directions``) and gates the hits by the same rule (``reduce_centre_ranges``). (Taking the
nearest return of every cloud point in a bin, as the node once did, read 0.14-0.83 m shorter than
training's one ray per bin and 7-25 % of bins more than 0.5 m off.)
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from anymal_prior_sim.sensors import LidarPattern


@dataclass(frozen=True)
class SparseCone:
    num_azimuth: int = 36
    elevation_min_deg: float = -16.0
    elevation_max_deg: float = 16.0
    num_elevation: int = 8
    max_range: float = 10.0
    min_range: float = 0.3   # closer returns are the robot itself or noise
    lidar: LidarPattern = LidarPattern()  # the sensor whose rays the bins read

    def __post_init__(self) -> None:
        if self.num_azimuth < 1 or self.num_elevation < 1 or self.elevation_max_deg <= self.elevation_min_deg:
            raise ValueError("sparse cone: need >= 1 bin per axis and elevation_max_deg > elevation_min_deg")
        if not 0 <= self.min_range < self.max_range:
            raise ValueError("sparse cone: need 0 <= min_range < max_range")
        self.ray_index  # noqa: B018 - a bin without a ring of the LiDAR is refused here, not at the first cloud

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
    def ray_index(self) -> np.ndarray:
        """The LiDAR ray each bin reads [size] (index into ``lidar.directions``, azimuth-major), bin
        index ia * num_elevation + ie."""
        ring_el = np.rad2deg(self.lidar.elevations)
        edges = np.rad2deg(self.elevation_edges)
        rings = []
        for ie in range(self.num_elevation):
            inside = np.flatnonzero((ring_el >= edges[ie] - 1e-9) & (ring_el < edges[ie + 1] - 1e-9))
            if not len(inside):
                raise ValueError(f"sparse cone: elevation bin [{edges[ie]:g}, {edges[ie + 1]:g}) deg holds no ring of the "
                                 f"LiDAR ({self.lidar.channels} rings from {self.lidar.elevation_min_deg:g} to "
                                 f"{self.lidar.elevation_max_deg:g} deg)")
            rings.append(inside[0])
        n = len(self.lidar.azimuths)
        centres = (self.azimuth_edges[:-1] + self.azimuth_edges[1:]) / 2
        ja = np.floor(np.mod(centres, 2 * np.pi) / (2 * np.pi / n) + 0.5).astype(np.int64) % n
        return (ja[:, None] * self.lidar.channels + np.array(rings)[None, :]).reshape(-1)

    @cached_property
    def directions(self) -> np.ndarray:
        """Unit vectors of the rays the bins read [size, 3] (LiDAR frame = base axes)."""
        return self.lidar.directions[self.ray_index]

    @cached_property
    def _bin_of_ray(self) -> np.ndarray:
        out = np.full(self.lidar.num_rays, -1, dtype=np.int64)
        out[self.ray_index] = np.arange(self.size)
        return out

    def reduce(self, points: np.ndarray) -> np.ndarray:
        """Points [K, 3] relative to the LiDAR origin (base axes) -> ranges [size] (float32)."""
        return self.reduce_batch(np.asarray(points, dtype=np.float64).reshape(1, -1, 3))[0]

    def reduce_batch(self, points: np.ndarray) -> np.ndarray:
        """Clouds of N robots [N, K, 3] (NaN rows: no return) -> ranges [N, size] (float32).

        The one rule: a point is the return of the LiDAR ray whose ring and azimuth it lies on (within
        a quarter of their spacing); the bins read their rays' returns. ``reduce`` is this for N = 1,
        and training's batched cone equals it on its own rays' hits (tests/test_raycast.py)."""
        p = np.asarray(points, dtype=np.float64)
        n, k = p.shape[0], p.shape[1]
        flat = p.reshape(-1, 3)
        r = np.sqrt(np.einsum("ij,ij->i", flat, flat))
        keep = np.flatnonzero(r >= self.min_range)  # NaN rows compare False: no return
        robot = keep // max(k, 1)
        p, r = flat[keep], r[keep]
        out = np.full(n * self.size, self.max_range)
        if len(r):
            pat = self.lidar
            el = np.arcsin(np.clip(p[:, 2] / r, -1.0, 1.0))
            step_el = (pat.elevations[-1] - pat.elevations[0]) / max(pat.channels - 1, 1)
            ring = np.rint((el - pat.elevations[0]) / step_el).astype(np.int64) if pat.channels > 1 else np.zeros(len(el), np.int64)
            step_az = 2 * np.pi / len(pat.azimuths)
            az = np.mod(np.arctan2(p[:, 1], p[:, 0]), 2 * np.pi)
            ja = np.rint(az / step_az).astype(np.int64)
            ok = (ring >= 0) & (ring < pat.channels)
            ring = np.clip(ring, 0, pat.channels - 1)
            ok &= np.abs(el - pat.elevations[ring]) <= 0.25 * step_el if pat.channels > 1 else True
            ok &= np.abs(az - ja * step_az) <= 0.25 * step_az
            b = self._bin_of_ray[(ja % len(pat.azimuths)) * pat.channels + ring]
            ok &= b >= 0
            np.minimum.at(out, robot[ok] * self.size + b[ok], np.minimum(r[ok], self.max_range))
        return out.reshape(n, self.size).astype(np.float32)

    def reduce_centre_ranges(self, t: np.ndarray) -> np.ndarray:
        """Distances [N, size] along the bins' rays (``directions``; < 0, inf or NaN: no return) ->
        ranges [N, size] (float32): ``reduce_batch`` of the points ``directions * t`` without its binning.

        Each such point is its own ray's return, so the binning (arctan2, arcsin, ``minimum.at``: ~5 ms
        for 512 robots) only keeps the range gate and the clip. ``tests/test_raycast.py`` checks this equals ``reduce_batch`` of the same points.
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
        """Training's sparse cone for N robots in one call: each bin's LiDAR ray from each LiDAR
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
