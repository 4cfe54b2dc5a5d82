"""Benchmark, A/B in one run, interleaved: one VLP-16 scan (28,800 rays) from the spawn on each terrain, on the full
triangle set and without the triangles `hidden_in_boxes` drops (asserting the same hits), 1 and 2 threads.

Run: source scripts/env.sh && python tests/benchmarks/bench_hidden_triangles.py
"""
import time

import numpy as np
import open3d as o3d

from anymal_prior_sim.raycast import hidden_in_boxes, terrain_triangles
from anymal_prior_sim.sensors import LidarPattern
from anymal_prior_sim.simulator import SimConfig, Simulator
from anymal_prior_sim.terrain import TERRAIN_NAMES

d = LidarPattern().directions
for name in TERRAIN_NAMES:
    sim = Simulator(SimConfig(terrain=name)); m = sim.model
    v, t, own = terrain_triangles(m); tk = t[~hidden_in_boxes(m, v, t, own)]
    o = sim.data.xpos[1] + np.array([0, 0, 0.3])
    rays = o3d.core.Tensor.from_numpy(np.c_[np.repeat(o[None], len(d), 0), d].astype(np.float32))
    line = f"{name:16s} {len(t):6d} -> {len(tk):6d} tris"
    for th in (1, 2):
        sc = []
        for tri in (t, tk):
            s = o3d.t.geometry.RaycastingScene(nthreads=th)
            s.add_triangles(o3d.core.Tensor(v.astype(np.float32)), o3d.core.Tensor(tri.astype(np.uint32))); sc.append(s)
        a, b = sc[0].cast_rays(rays, nthreads=th)["t_hit"].numpy(), sc[1].cast_rays(rays, nthreads=th)["t_hit"].numpy()
        assert np.array_equal(np.isfinite(a), np.isfinite(b)) and np.allclose(a[np.isfinite(a)], b[np.isfinite(b)], atol=1e-5)
        ta, tb = [], []
        for _ in range(60):
            for s, ts in ((sc[0], ta), (sc[1], tb)):
                x = time.perf_counter(); s.cast_rays(rays, nthreads=th); ts.append(time.perf_counter() - x)
        line += f" | {th} thread: {np.median(ta)*1e3:.2f} -> {np.median(tb)*1e3:.2f} ms"
    print(line, flush=True)
