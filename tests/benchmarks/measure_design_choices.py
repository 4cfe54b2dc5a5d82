"""Reruns the measurements behind two design choices quoted in README and the notes.

1. noslip: standing height under default targets with and without ``noslip_iterations``, and the
   step cost of each (the shipped model uses noslip 5).
2. Map building: a LiDAR-built map (robot moved along x on `boxes`, one scan per stop) against the
   generator's heights: median error, share within 1 cm, share within the cell's own height range.
Run: source scripts/env.sh && python tests/benchmarks/measure_design_choices.py
"""

from __future__ import annotations

import time

import mujoco
import numpy as np

from anymal_prior_policy.map_builder import MapBuilder, MapBuilderConfig
from anymal_prior_sim import mjcf
from anymal_prior_sim import robot as R
from anymal_prior_sim.simulator import SimConfig, Simulator


def noslip() -> None:
    original = mjcf.scene_xml
    for label, opt in (("noslip_iterations=5 (shipped)", None), ("noslip_iterations=0", 'noslip_iterations="0"')):
        if opt:
            mjcf.scene_xml = lambda *a, opt=opt: original(*a).replace('noslip_iterations="5"', opt)
        sim = Simulator(SimConfig(terrain="flat"))
        z = []
        t0 = time.perf_counter()
        for _ in range(500):
            sim.step_control()
            z.append(sim.base_state().position[2])
        us = (time.perf_counter() - t0) / 2000 * 1e6
        print(f"{label:30s} base height at 1 s {z[49]:.3f} m, 5 s {z[249]:.3f} m, 10 s {z[-1]:.3f} m; "
              f"{us:.1f} us per physics step")
        mjcf.scene_xml = original


def map_accuracy() -> None:
    sim = Simulator(SimConfig(terrain="boxes", difficulty=1.0, seed=3))
    b = MapBuilder(MapBuilderConfig(size=8.0, resolution=0.04))
    for x in np.linspace(0.0, 2.5, 6):
        sim.reset(xy=(x, 0.3))
        sim.step_control()
        pts, _ = sim.lidar_scan()
        base = sim.base_state()
        rot = R.quat_wxyz_to_matrix(base.quat_wxyz)
        b.update(base.position + (R.LIDAR_IN_BASE + pts.astype(np.float64)) @ rot.T, base.position, sim.time)
    g = b.grid()
    off = (np.arange(b.n) - b.n / 2 + 0.5) * 0.04
    gx, gy = np.meshgrid(g.centre[0] + off, g.centre[1] + off, indexing="ij")
    sub = (-0.018, 0.0, 0.018)
    truth = np.stack([sim.terrain.height_at(np.stack([gx + a, gy + c], -1)) for a in sub for c in sub])
    seen = np.isfinite(g.heights)
    h, err = g.heights[seen], np.abs(g.heights[seen] - truth[4][seen])
    within = ((h >= truth.min(0)[seen] - 1e-3) & (h <= truth.max(0)[seen] + 1e-3)).mean()
    print(f"LiDAR map on boxes: {seen.mean():.0%} of cells seen, median error {np.median(err) * 1e3:.1f} mm, "
          f"{(err < 0.01).mean():.0%} within 1 cm, {within:.0%} within the cell's own height range")


if __name__ == "__main__":
    mujoco.set_mjcb_control(None)
    noslip()
    map_accuracy()
