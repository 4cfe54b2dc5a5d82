"""Benchmark: per-update latency of the perception cores for a full VLP-16 cloud (one core).

Prints p50/p99 of the foot scans (208 samples from an elevation map), the sparse cone reduction,
and the LiDAR map update (numpy binning; and open3d's voxel_down_sample in front of it, for
comparison), on clouds simulated over the mixed course. Aim: whole update < 5 ms p99.
Run: source scripts/env.sh && python tests/benchmarks/bench_perception.py
"""

from __future__ import annotations

import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from anymal_prior_policy.foot_scan import RingPattern, foot_scan  # noqa: E402
from anymal_prior_sim.robot import yaw_from_quat_wxyz  # noqa: E402
from anymal_prior_policy.map_builder import MapBuilder  # noqa: E402
from anymal_prior_policy.sparse_lidar import SparseCone  # noqa: E402
from anymal_prior_sim import robot as R  # noqa: E402
from anymal_prior_sim.sensors import GridMap  # noqa: E402
from anymal_prior_sim.simulator import SimConfig, Simulator  # noqa: E402


def percentiles(samples: list[float]) -> str:
    a = np.array(samples) * 1e3
    return f"p50 {np.percentile(a, 50):6.3f} ms   p99 {np.percentile(a, 99):6.3f} ms"


def main() -> None:
    sim = Simulator(SimConfig(terrain="mixed", difficulty=0.7))
    clouds = []
    for k in range(40):
        sim.reset(xy=(0.1 * k, 0.05 * k), yaw=0.05 * k)
        sim.step_control()
        pts, _ = sim.lidar_scan()
        base = sim.base_state()
        q, _, _ = sim.joint_state()
        clouds.append((pts.astype(np.float64), base, q))
    print(f"{len(clouds)} clouds, {np.mean([len(c[0]) for c in clouds]):.0f} points each (VLP-16 pattern, 28,800 rays)")
    pattern, cone, builder = RingPattern(), SparseCone(), MapBuilder()
    t_scan, t_sparse, t_map, t_total, t_o3d = [], [], [], [], []
    for rep in range(5):
        for pts, base, q in clouds:
            t0 = time.perf_counter()
            rot = R.quat_wxyz_to_matrix(base.quat_wxyz)
            world = base.position + (pts + R.LIDAR_IN_BASE) @ rot.T
            builder.update(world, base.position, 0.0)
            t1 = time.perf_counter()
            ranges = cone.reduce(pts)
            t2 = time.perf_counter()
            grid: GridMap = builder.grid()
            feet = R.foot_positions_world(base.position, base.quat_wxyz, q)
            foot_scan(grid.height_at, pattern, feet, yaw_from_quat_wxyz(base.quat_wxyz))
            t3 = time.perf_counter()
            t_map.append(t1 - t0), t_sparse.append(t2 - t1), t_scan.append(t3 - t2), t_total.append(t3 - t0)
            assert ranges.shape == (288,)
    try:
        import open3d as o3d

        for pts, base, q in clouds:
            t0 = time.perf_counter()
            pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
            down = np.asarray(pc.voxel_down_sample(0.04).points)
            builder.update(base.position + (down + R.LIDAR_IN_BASE), base.position, 0.0)
            t_o3d.append(time.perf_counter() - t0)
    except ImportError as e:
        print(f"open3d unavailable: {e}")
    print(f"map update (numpy)          {percentiles(t_map)}")
    if t_o3d:
        print(f"map update (open3d voxel+)  {percentiles(t_o3d)}")
    print(f"sparse cone (288 bins)      {percentiles(t_sparse)}")
    print(f"foot scans (4 x 52)         {percentiles(t_scan)}")
    print(f"whole update                {percentiles(t_total)}   aim: p99 < 5 ms")


if __name__ == "__main__":
    main()
