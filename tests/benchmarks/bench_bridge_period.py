"""Benchmark: what one bridge control period costs, piece by piece, inside the node itself.

The bridge node is built in this process (fast mode, its own ROS domain, no subscribers) and
``advance`` is called directly; each piece of the period is timed where it runs. Printed per
terrain, in ms per control period (the LiDAR and the map run every fifth period, so their
per-period figure is a fifth of one scan or map): physics (``step_control``: the actuator model
and mj_step), state messages, LiDAR scan, cloud message (serialising and publishing it), elevation
map (computing and publishing it), and the rest of the period.

Run: source scripts/env.sh && python tests/benchmarks/bench_bridge_period.py [--terrains ...] [--periods 3000]
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import rclpy

from anymal_prior_sim import bridge_node as B
from anymal_prior_sim.terrain import TERRAIN_NAMES

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
from ros_helpers import unique_domain_id  # noqa: E402

PIECES = ("physics", "state", "lidar scan", "cloud msg", "map", "other")


def _timed(cost: dict, key: str, fn):
    def run(*args, **kwargs):
        t = time.perf_counter()
        out = fn(*args, **kwargs)
        cost[key] += time.perf_counter() - t
        return out
    return run


def period_costs(terrain: str, periods: int) -> tuple[float, dict[str, float]]:
    rclpy.init(domain_id=unique_domain_id(), args=["--ros-args", "-p", f"terrain:={terrain}", "-p", "mode:=fast"])
    node = None
    try:
        node = B.SimBridge()
        for _ in range(50):
            node.advance()
        cost = dict.fromkeys(PIECES, 0.0)
        node.sim.step_control = _timed(cost, "physics", node.sim.step_control)
        node._publish_state = _timed(cost, "state", node._publish_state)
        node.sim.lidar_scan = _timed(cost, "lidar scan", node.sim.lidar_scan)
        publish_cloud = node.pub_cloud.publish
        node.pub_cloud.publish = _timed(cost, "cloud msg", publish_cloud)
        node._cloud.serialize = _timed(cost, "cloud msg", node._cloud.serialize)
        node._publish_map = _timed(cost, "map", node._publish_map)
        t0 = time.perf_counter()
        for _ in range(periods):
            node.advance()
        wall = time.perf_counter() - t0
        cost["other"] = wall - sum(v for k, v in cost.items() if k != "other")
        return wall / periods, {k: v / periods for k, v in cost.items()}
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.shutdown()


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--terrains", nargs="+", default=list(TERRAIN_NAMES))
    ap.add_argument("--periods", type=int, default=3000)
    args = ap.parse_args()
    print(f"{'terrain':16s} {'period':>7s}  " + "  ".join(f"{p:>10s}" for p in PIECES) + "   [ms per control period]")
    for terrain in args.terrains:
        total, cost = period_costs(terrain, args.periods)
        print(f"{terrain:16s} {total * 1e3:7.3f}  " + "  ".join(f"{cost[p] * 1e3:10.3f}" for p in PIECES))
    print("LiDAR and map run every 5th period: one scan costs 5x its column; state is 5 messages a period")
    return 0


if __name__ == "__main__":
    sys.exit(main())
