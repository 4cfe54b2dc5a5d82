"""Terrain ray casting on Embree (open3d's ``RaycastingScene``), and MuJoCo's ``mj_multiRay`` as the
reference it is tested against.

The scene is made from the compiled model, not from the terrain generator, so it holds exactly what
``mj_multiRay`` sees with ``RAY_GEOMGROUP``: the ground plane (two triangles of the plane's size),
every terrain box (12 triangles at its world pose) and the ray-only meshes of the slopes; robot
geoms are in another group and never in it. MuJoCo tests every box against every ray (the mixed
course has ~870 geoms), Embree walks a BVH, which is why it is 4-70x faster here
(``tests/benchmarks/bench_raycast.py``).

Distances are float32 inside Embree: a few micrometres at LiDAR ranges.
"""

from __future__ import annotations

import mujoco
import numpy as np

from .mjcf import RAY_GEOMGROUP

_BOX_CORNERS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64)
# two triangles per face, outward winding (Embree hits both sides; winding only matters for normals)
_BOX_TRIS = np.array([
    [0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5],  # -x, +x
    [0, 4, 5], [0, 5, 1], [2, 3, 7], [2, 7, 6],  # -y, +y
    [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3],  # -z, +z
], dtype=np.int64)


def ray_geoms(model: mujoco.MjModel) -> np.ndarray:
    """Ids of the geoms ``mj_multiRay`` tests with ``RAY_GEOMGROUP`` (world-fixed terrain only)."""
    groups = np.flatnonzero(RAY_GEOMGROUP)
    ids = np.flatnonzero(np.isin(model.geom_group, groups))
    moving = ids[model.geom_bodyid[ids] != 0]
    if len(moving):
        raise ValueError(f"ray-cast geoms must be fixed to the world; geoms {moving.tolist()} are not")
    return ids


def terrain_triangles(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertices [V, 3] float64, triangles [T, 3] int64, geom of each triangle [T]) in the world frame of
    every ray-cast geom."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    verts, tris, owner, n = [], [], [], 0
    for g in ray_geoms(model):
        pos, rot = data.geom_xpos[g], data.geom_xmat[g].reshape(3, 3)
        kind, size = model.geom_type[g], model.geom_size[g]
        if kind == mujoco.mjtGeom.mjGEOM_BOX:
            local, faces = _BOX_CORNERS * size, _BOX_TRIS
        elif kind == mujoco.mjtGeom.mjGEOM_PLANE:
            hx, hy = size[0], size[1]
            if hx <= 0 or hy <= 0:
                raise ValueError(f"geom {g}: an infinite plane cannot be ray-cast on Embree; give it a size")
            local = np.array([[-hx, -hy, 0], [hx, -hy, 0], [hx, hy, 0], [-hx, hy, 0]], dtype=np.float64)
            faces = np.array([[0, 1, 2], [0, 2, 3]])
        elif kind == mujoco.mjtGeom.mjGEOM_MESH:
            m = model.geom_dataid[g]
            v0, nv = model.mesh_vertadr[m], model.mesh_vertnum[m]
            f0, nf = model.mesh_faceadr[m], model.mesh_facenum[m]
            local = model.mesh_vert[v0 : v0 + nv].astype(np.float64)
            faces = model.mesh_face[f0 : f0 + nf].astype(np.int64)
        else:
            raise ValueError(f"geom {g} ({mujoco.mjtGeom(kind).name}) is ray-cast but has no triangle form here")
        verts.append(local @ rot.T + pos)
        tris.append(faces + n)
        owner.append(np.full(len(faces), g))
        n += len(local)
    if not verts:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), np.zeros(0, dtype=np.int64)
    return np.concatenate(verts), np.concatenate(tris), np.concatenate(owner)


def hidden_in_boxes(model: mujoco.MjModel, verts: np.ndarray, tris: np.ndarray, owner: np.ndarray) -> np.ndarray:
    """[T] bool: triangles inside or on the surface of a world-aligned box of another geom.

    No ray from outside the terrain can reach such a triangle before that box: where the box's
    surface holds the triangle the box gives the same distance, so dropping them changes no hit.
    The terrain's boxes are columns on z = 0 whose shared and buried walls are such triangles
    (stairs_up: 386 -> 210 triangles, its scan ~30 % faster on Embree). Rotated boxes are skipped,
    and a box never hides another box's triangle when the two overlap: two equal boxes, or equal
    tops, would each hide the other's faces and leave a hole.
    """
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    eps = 1e-6
    lo_all = np.full((model.ngeom, 3), np.nan)  # the extent of each world-aligned box, NaN elsewhere
    hi_all = np.full((model.ngeom, 3), np.nan)
    boxes = [g for g in ray_geoms(model) if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX
             and np.allclose(data.geom_xmat[g], np.eye(3).ravel())]
    for g in boxes:
        lo_all[g], hi_all[g] = data.geom_xpos[g] - model.geom_size[g], data.geom_xpos[g] + model.geom_size[g]
    corners = verts[tris]  # [T, 3 vertices, 3]
    lo_x = corners[..., 0].min(axis=1)
    order = np.argsort(lo_x)
    sorted_lo_x = lo_x[order]
    hidden = np.zeros(len(tris), dtype=bool)
    for g in boxes:  # only triangles starting inside the box's x-range can lie in it: a sorted slice
        lo, hi = lo_all[g] - eps, hi_all[g] + eps
        cand = order[np.searchsorted(sorted_lo_x, lo[0]):np.searchsorted(sorted_lo_x, hi[0], side="right")]
        inside = np.all((corners[cand] >= lo) & (corners[cand] <= hi), axis=(1, 2)) & (owner[cand] != g)
        overlap = np.minimum(hi_all[owner[cand]], hi_all[g]) - np.maximum(lo_all[owner[cand]], lo_all[g])
        inside &= ~np.all(overlap > eps, axis=1)  # NaN (the owner is no box) compares False: not overlapping
        hidden[cand[inside]] = True
    return hidden


class TerrainRaycaster:
    """First hits of rays against the terrain of one compiled model; rebuild it when the model changes.

    ``cast`` takes any number of rays (one LiDAR scan, or a sparse cone for N robots in one call) and
    returns distances with -1 for a miss or a hit beyond ``max_range``, as ``mj_multiRay`` does.
    """

    def __init__(self, model: mujoco.MjModel | list[mujoco.MjModel], threads: int = 0, drop_hidden: bool = True,
                 shifts: np.ndarray | None = None):
        """``model``: one model, or several with ``shifts`` [M, 3]: one scene holding each model's
        terrain moved by its shift (worlds side by side that no ray crosses between: a robot's rays
        are cast from its origin plus its world's shift; ``TileWorlds``)."""
        import open3d as o3d  # heavy import, only where rays are cast

        self._o3d = o3d
        self.threads = threads
        models = model if isinstance(model, list) else [model]
        shifts = np.zeros((len(models), 3)) if shifts is None else np.asarray(shifts, dtype=np.float64)
        if shifts.shape != (len(models), 3):
            raise ValueError(f"TerrainRaycaster: {len(models)} models need shifts [{len(models)}, 3], got {shifts.shape}")
        parts, n, ground = [], 0, []
        for m, shift in zip(models, shifts):
            verts, tris, owner = terrain_triangles(m)
            if drop_hidden:  # off only to measure what dropping them saves (bench_hidden_triangles.py)
                keep = ~hidden_in_boxes(m, verts, tris, owner)
                tris, owner = tris[keep], owner[keep]
            if len(models) > 1:
                # Side by side, each world's ground plane would overlap all the others (every plane
                # spans the LiDAR's range past its world): one large triangle per world under every
                # ray made the BVH useless (5.6 ms for 64 cones). The worlds' planes, all at z = 0,
                # become one plane over all of them, which each ray sees where its own would be.
                plane = m.geom_type[owner] == mujoco.mjtGeom.mjGEOM_PLANE
                if plane.any():
                    ground.append(verts[tris[plane].ravel()] + shift)
                tris = tris[~plane]
            parts.append((verts + shift, tris + n))
            n += len(verts)
        if ground:
            g = np.concatenate(ground)
            if np.ptp(g[:, 2]) > 1e-9:
                raise ValueError("TerrainRaycaster: worlds side by side need their ground planes at one height")
            (x0, y0), (x1, y1), z = g[:, :2].min(0), g[:, :2].max(0), g[0, 2]
            parts.append((np.array([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]]), np.array([[0, 1, 2], [0, 2, 3]]) + n))
        verts = np.concatenate([v for v, _ in parts]) if parts else np.zeros((0, 3))
        tris = np.concatenate([t for _, t in parts]) if parts else np.zeros((0, 3), dtype=np.int64)
        self.num_triangles = len(tris)
        self.scene = o3d.t.geometry.RaycastingScene(nthreads=threads)
        if len(tris):
            self.scene.add_triangles(o3d.core.Tensor(verts.astype(np.float32)),
                                     o3d.core.Tensor(tris.astype(np.uint32)))

    def first_hits(self, rays: np.ndarray) -> np.ndarray:
        """rays [K, 6] float32 C-contiguous (origin, unit direction) -> distance [K] float32, inf for a
        miss. The allocation-free form for a caller that fills one ray buffer per scan (the LiDAR)."""
        return self.scene.cast_rays(self._o3d.core.Tensor.from_numpy(rays), nthreads=self.threads)["t_hit"].numpy()

    def cast(self, origins: np.ndarray, directions: np.ndarray, max_range: float = np.inf) -> np.ndarray:
        """origins [..., 3] (broadcast against) unit directions [..., 3] -> distance [...] (float64, -1: none)."""
        origins, directions = np.asarray(origins), np.asarray(directions)
        shape = np.broadcast_shapes(origins.shape, directions.shape)[:-1]
        rays = np.empty(shape + (6,), dtype=np.float32)
        rays[..., :3], rays[..., 3:] = origins, directions  # one float32 copy each, no broadcast copies
        hit = self.scene.cast_rays(self._o3d.core.Tensor.from_numpy(rays.reshape(-1, 6)), nthreads=self.threads)
        t = hit["t_hit"].numpy().astype(np.float64)
        t[~(np.isfinite(t) & (t <= max_range))] = -1.0  # inf (a miss, also under the default range) and beyond it
        return t.reshape(shape)


def mujoco_cast(model: mujoco.MjModel, data: mujoco.MjData, origin: np.ndarray, directions: np.ndarray,
                max_range: float = np.inf) -> tuple[np.ndarray, np.ndarray]:
    """The reference: ``mj_multiRay`` from one origin, terrain groups only -> (distance [K] (-1: none), geom [K])."""
    d = np.ascontiguousarray(directions, dtype=np.float64).reshape(-1, 3)
    dist, geom = np.full(len(d), -1.0), np.full(len(d), -1, dtype=np.int32)
    mujoco.mj_multiRay(model, data, np.asarray(origin, dtype=np.float64), d.reshape(-1), RAY_GEOMGROUP, 1, -1,
                       geom, dist, None, len(d), max_range if np.isfinite(max_range) else 1e10)
    return dist, geom
