"""Benchmark: one full VLP-16 scan (28,800 rays) per terrain, Embree vs mj_multiRay, 1 and 2 threads;
and training's batched sparse cone (N robots x 288 rays in one call).

Run: source scripts/env.sh && python tests/benchmarks/bench_raycast.py [--robots 512] [--repeats 30]
     python tests/benchmarks/bench_raycast.py --agreement 30   # rays where Embree and mj_multiRay differ
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

import mujoco
import numpy as np

from anymal_prior_policy.sparse_lidar import SparseCone
from anymal_prior_sim.raycast import TerrainRaycaster
from anymal_prior_sim.sensors import LidarCaster, LidarPattern
from anymal_prior_sim.simulator import SimConfig, Simulator
from anymal_prior_sim.terrain import TERRAIN_NAMES


def percentiles(fn, repeats: int) -> tuple[float, float]:
    fn()
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return float(np.percentile(ts, 50) * 1e3), float(np.percentile(ts, 99) * 1e3)


def agreement(seeds: int) -> None:
    """Per terrain, 3 random poses x ``seeds`` (the test's pose sampler, 1-deg pattern): how many rays
    hit in one caster only or differ by more than 1e-4 m, and the largest difference."""
    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
    from test_raycast import PATTERN, _poses, _rot

    from anymal_prior_sim.mjcf import build_model
    from anymal_prior_sim.raycast import mujoco_cast
    from anymal_prior_sim.terrain import generate

    print(f"rays that differ, {3 * seeds} poses x {PATTERN.num_rays} rays per terrain")
    for name in TERRAIN_NAMES:
        terrain = generate(name, 0.8, seed=3)
        model = build_model(terrain)
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        caster = TerrainRaycaster(model, threads=1)
        bad, worst = 0, 0.0
        for seed in range(seeds):
            for o, yaw, pitch in zip(*_poses(terrain, np.random.default_rng(seed))):
                dirs = PATTERN.directions @ _rot(yaw, pitch).T
                ref, _ = mujoco_cast(model, data, o, dirs, PATTERN.max_range)
                ref[ref > PATTERN.max_range] = -1.0
                got = caster.cast(o, dirs, PATTERN.max_range)
                both = (ref >= 0) & (got >= 0)
                d = np.abs(got - ref)[both]
                bad += int(((ref >= 0) != (got >= 0)).sum() + (d > 1e-4).sum())
                worst = max(worst, float(d.max()) if len(d) else 0.0)
        print(f"{name:16s} {bad:3d} rays, largest distance difference {worst:.2e} m")


def open3d_floor(num_rays: int, repeats: int) -> tuple[float, float]:
    """p50 ms of ``cast_rays`` for ``num_rays`` downward rays on a scene of two triangles, 1 and 2
    threads: what open3d's Embree binding costs a ray whatever the terrain (traversal is trivial)."""
    import open3d as o3d

    rng = np.random.default_rng(0)
    d = rng.normal(size=(num_rays, 3))
    d[:, 2] = -np.abs(d[:, 2])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    rays = o3d.core.Tensor.from_numpy(np.c_[np.zeros((num_rays, 2)), np.full(num_rays, 0.76), d].astype(np.float32))
    out = []
    for threads in (1, 2):
        scene = o3d.t.geometry.RaycastingScene(nthreads=threads)
        scene.add_triangles(o3d.core.Tensor(np.array([[-50, -50, 0], [50, -50, 0], [50, 50, 0], [-50, 50, 0]], np.float32)),
                            o3d.core.Tensor(np.array([[0, 1, 2], [0, 2, 3]], np.uint32)))
        out.append(percentiles(lambda: scene.cast_rays(rays, nthreads=threads), repeats)[0])
    return out[0], out[1]


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=30)
    ap.add_argument("--robots", type=int, default=512)
    ap.add_argument("--agreement", type=int, default=0, metavar="SEEDS", help="only the agreement check")
    args = ap.parse_args()
    if args.agreement:
        agreement(args.agreement)
        return 0
    pattern = LidarPattern()
    print(f"full VLP-16 scan, {pattern.num_rays} rays from the spawn pose, p50 / p99 [ms]")
    print(f"{'terrain':16s} {'mj_multiRay 1 thr':>18s} {'mj_multiRay 2 thr':>18s} {'Embree 1 thr':>14s} {'Embree 2 thr':>14s}")
    for name in TERRAIN_NAMES:
        sim = Simulator(SimConfig(terrain=name))
        mujoco.mj_forward(sim.model, sim.data)
        cols = []
        for caster in ("mujoco", "embree"):
            for threads in (1, 2):
                lc = LidarCaster(sim.model, "lidar", pattern, threads=threads, caster=caster,
                                 terrain_top=sim.lidar.terrain_top)
                p50, p99 = percentiles(lambda: lc.scan(sim.data), args.repeats)
                cols.append(f"{p50:7.2f} / {p99:7.2f}")
        print(f"{name:16s} {cols[0]:>18s} {cols[1]:>18s} {cols[2]:>14s} {cols[3]:>14s}")
    cone = SparseCone()
    print(f"\nbatched sparse cone: {args.robots} robots x {cone.size} rays = {args.robots * cone.size} rays a call, "
          "random poses on the course, p50 / p99 [ms] (cast only | cast_batch: rotate, cast, ranges)")
    rng = np.random.default_rng(0)
    for name in ("flat", "mixed", "curriculum"):
        sim = Simulator(SimConfig(terrain=name))
        t = sim.terrain
        x0, x1, y0, y1 = t.extent
        xy = np.c_[rng.uniform(x0 + 1, x1 - 1, args.robots), rng.uniform(y0 + 1, y1 - 1, args.robots)]
        origins = np.c_[xy, t.height_at(xy) + 0.76]
        yaw = rng.uniform(-np.pi, np.pi, args.robots)
        rots = np.zeros((args.robots, 3, 3))
        rots[:, 0, 0], rots[:, 0, 1], rots[:, 1, 0], rots[:, 1, 1], rots[:, 2, 2] = np.cos(yaw), -np.sin(yaw), np.sin(yaw), np.cos(yaw), 1
        world = cone.directions @ np.swapaxes(rots, -1, -2)
        row = []
        for threads in (1, 2):
            rc = TerrainRaycaster(sim.model, threads)
            a = percentiles(lambda: rc.cast(origins[:, None, :], world, cone.max_range), args.repeats)
            b = percentiles(lambda: cone.cast_batch(rc, origins, rots), args.repeats)
            row.append(f"{threads} thr: {a[0]:6.2f} / {a[1]:6.2f} | {b[0]:6.2f} / {b[1]:6.2f}")
        print(f"{name:12s} " + "    ".join(row))
    floor = open3d_floor(args.robots * cone.size, args.repeats)
    print(f"open3d floor: the same number of rays on a two-triangle plane, p50 [ms]: "
          f"1 thr {floor[0]:.2f} ({floor[0] / (args.robots * cone.size) * 1e6:.0f} ns a ray), 2 thr {floor[1]:.2f}")
    print("aim (issue 9): batched cone, 512 robots, under 5 ms on 2 threads")
    return 0


if __name__ == "__main__":
    sys.exit(main())
