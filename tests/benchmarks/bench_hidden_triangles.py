"""Benchmark, A/B in one run, interleaved: one VLP-16 scan (28,800 rays) from the spawn on each terrain, with the
full triangle set (``drop_hidden=False``) and without the triangles ``hidden_in_boxes`` drops (asserting the same
distances), 1 and 2 threads.

Run: source scripts/env.sh && python tests/benchmarks/bench_hidden_triangles.py
"""

from __future__ import annotations

import time

import numpy as np

from anymal_prior_sim.raycast import TerrainRaycaster
from anymal_prior_sim.sensors import LidarPattern
from anymal_prior_sim.simulator import SimConfig, Simulator
from anymal_prior_sim.terrain import TERRAIN_NAMES


def main() -> None:
    directions = LidarPattern().directions
    for name in TERRAIN_NAMES:
        sim = Simulator(SimConfig(terrain=name))
        origin = sim.data.xpos[1] + np.array([0.0, 0.0, 0.3])
        line = ""
        for threads in (1, 2):
            full = TerrainRaycaster(sim.model, threads, drop_hidden=False)
            kept = TerrainRaycaster(sim.model, threads)
            np.testing.assert_allclose(kept.cast(origin, directions), full.cast(origin, directions), atol=1e-5)
            times: dict[TerrainRaycaster, list[float]] = {full: [], kept: []}
            for _ in range(60):
                for caster, ts in times.items():
                    t = time.perf_counter()
                    caster.cast(origin, directions)
                    ts.append(time.perf_counter() - t)
            line += f" | {threads} thread: " + " -> ".join(f"{np.median(ts) * 1e3:.2f}" for ts in times.values()) + " ms"
        print(f"{name:16s} {full.num_triangles:6d} -> {kept.num_triangles:6d} tris{line}", flush=True)


if __name__ == "__main__":
    main()
