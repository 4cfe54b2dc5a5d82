"""Benchmark: the bridge's real-time factor with all sensors on vs raw mj_step on the same terrain.

Prints, per terrain: raw physics steps/s (mj_step alone, one thread), the ROS-free core with every
sensor at its default rate, and the bridge node itself in `fast` mode through ROS (started via the
ament index), each as physics steps/s and real-time factor, plus per-sensor costs.
Run: make bench   (or: source scripts/env.sh && python tests/benchmarks/bench_bridge.py [--terrains ...])
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import time

import mujoco
import numpy as np

from anymal_prior_sim import robot as R
from anymal_prior_sim.sensors import LidarPattern
from anymal_prior_sim.simulator import SimConfig, Simulator
from anymal_prior_sim.terrain import TERRAIN_NAMES

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
from ros_helpers import bridge_args, ros2_run_path, ros_env  # noqa: E402


def raw_steps_per_s(sim: Simulator, steps: int = 4000) -> float:
    """mj_step of the same world with the robot standing: torques from the actuator model once per
    control period (not every step, so that Python's per-step cost is not in the reference)."""
    m, d = sim.model, sim.data
    act, dec = sim.config.actuation, sim.config.timing.decimation
    t0 = time.perf_counter()
    for k in range(steps):
        if k % dec == 0:
            d.ctrl[sim._act], _ = act.torque(R.DEFAULT_Q, d.qpos[sim._qadr], d.qvel[sim._vadr])
        mujoco.mj_step(m, d)
    return steps / (time.perf_counter() - t0)


def core_with_sensors(sim: Simulator, seconds: float = 4.0) -> tuple[float, dict[str, float]]:
    """The bridge's per-period work without ROS: physics + state reads + LiDAR and map at 10 Hz."""
    periods = int(seconds / sim.config.timing.control_dt)
    cost = {"physics": 0.0, "state": 0.0, "lidar": 0.0, "elevation_map": 0.0}
    t_all = time.perf_counter()
    for k in range(1, periods + 1):
        t = time.perf_counter(); sim.step_control(); cost["physics"] += time.perf_counter() - t
        t = time.perf_counter(); sim.joint_state(); sim.base_state(); sim.imu(); sim.foot_contacts()
        cost["state"] += time.perf_counter() - t
        if k % 5 == 0:
            t = time.perf_counter(); sim.lidar_scan(); cost["lidar"] += time.perf_counter() - t
            t = time.perf_counter(); sim.elevation_map(); cost["elevation_map"] += time.perf_counter() - t
    wall = time.perf_counter() - t_all
    steps = periods * sim.config.timing.decimation
    return steps / wall, {k: v / seconds for k, v in cost.items()}  # seconds of cost per simulated second


def bridge_rtf(terrain: str, seconds: float, **extra) -> float:
    args = bridge_args(mode="fast", terrain=terrain, duration_s=seconds, **extra)
    out = subprocess.run([ros2_run_path("anymal_prior_sim", "bridge"), *args], env=ros_env(90), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                         text=True, timeout=600).stdout
    m = re.search(r"real-time factor ([0-9.]+)", out)
    if not m:
        raise RuntimeError(f"bridge printed no real-time factor:\n{out}")
    return float(m.group(1))


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--terrains", nargs="+", default=list(TERRAIN_NAMES))
    ap.add_argument("--caster", choices=("embree", "mujoco"), default="embree", help="LiDAR ray caster of the core runs")
    ap.add_argument("--seconds", type=float, default=60.0, help="simulated seconds per bridge run (2-3 s wall)")
    ap.add_argument("--repeats", type=int, default=3,
                    help="raw and all-sensors bridge runs per terrain, interleaved; medians are printed (this "
                         "machine's rates move by 20-40 %% between runs, enough to cross the aim either way)")
    args = ap.parse_args()
    rate = 200.0
    print(f"{'terrain':10s} {'config':22s} {'steps/s':>9s} {'RTF':>7s} {'/raw':>6s}  per simulated second: "
          "physics / state / lidar / map [ms]")
    for terrain in args.terrains:
        sim = Simulator(SimConfig(terrain=terrain))
        for _ in range(50):
            sim.step_control()
        # raw before every bridge run and after the last: each run is divided by the mean of the two
        # raw rates around it, so that the machine's drift between runs cancels in the ratio
        raws, bridges = [raw_steps_per_s(sim, 10000)], []
        for _ in range(args.repeats):
            bridges.append(bridge_rtf(terrain, args.seconds) * rate)
            raws.append(raw_steps_per_s(sim, 10000))
        ratios = [b / (0.5 * (r0 + r1)) for b, r0, r1 in zip(bridges, raws[:-1], raws[1:])]
        raw = float(np.median(raws))
        spread = lambda v, f: f"  (runs {f(min(v))}-{f(max(v))})" if len(v) > 1 else ""  # noqa: E731
        print(f"{terrain:10s} {'raw mj_step':22s} {raw:9.0f} {raw / rate:7.1f} {1.0:6.2f}{spread(raws, '{:.0f}'.format)}")
        for label, az in (("core, VLP-16 0.2 deg", 0.2), ("core, LiDAR 0.8 deg", 0.8)):
            s = Simulator(SimConfig(terrain=terrain, lidar=LidarPattern(azimuth_resolution_deg=az), lidar_caster=args.caster))
            sps, cost = core_with_sensors(s)
            c = " / ".join(f"{cost[k] * 1e3:.1f}" for k in ("physics", "state", "lidar", "elevation_map"))
            print(f"{terrain:10s} {label:22s} {sps:9.0f} {sps / rate:7.1f} {sps / raw:6.2f}  {c}")
        b = float(np.median(bridges))
        print(f"{terrain:10s} {'bridge, all sensors':22s} {b:9.0f} {b / rate:7.1f} {np.median(ratios):6.2f}"
              f"{spread(ratios, '{:.2f}'.format)}  /raw: the median of each run over the raw rates around it")
        for label, extra in (("bridge, LiDAR 0.8 deg", {"lidar_azimuth_resolution_deg": 0.8}),
                             ("bridge, no LiDAR", {"lidar_enabled": False})):
            rtf = bridge_rtf(terrain, args.seconds, **extra)
            print(f"{terrain:10s} {label:22s} {rtf * rate:9.0f} {rtf:7.1f} {rtf * rate / raw:6.2f}")
    print("raw: mj_step of the standing robot, torques refreshed once per control period; the bridge runs the actuator model every step")
    print("aim (issue 9): bridge with all sensors, fast mode, >= 0.15 of raw on every terrain (column /raw)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
