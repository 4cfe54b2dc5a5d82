"""The policy killed mid-walk, ROS-free: what the bridge's gate does in the wait before its stop.

  python tests/benchmarks/policy_kill_stop.py [--timeouts 0.1 0.06 0.04 0.02]
      [--stops 80] [--seed 2] [--damping 5] [--terrain flat | slope_down] [--level-time 1.0]
      [--out outputs/policy_kill_stop.json]

The simulator walks the shipped prior (motion control, the policy core, a goal 5 m ahead on
`flat`, or down the fault harness's `slope_down`); every control period the "policy" answers the
state with its target, which goes through a ``commands.CommandGate`` as the bridge's ``/joint_targets`` callback hands it over (stamped with the
simulation time it arrived at, the state's), and the bridge's period asks the gate for its target
with the period's measured joint velocities. At a seeded moment of the walk the policy stops
answering (SIGKILL) and the gate alone drives the robot for 2.5 s. Per timeout: the stops
that fell (the fault harness's rule: base lower than 0.25 m or tilted past 0.7) and the median
over the stops of the base's peak tilt after the kill.

``--level-time`` turns the stop's stance level by the base's mean gravity over that many seconds of
the walk (``commands.GravityMean``; 0, the bridge's setting, is the plain stance).

Why ROS-free: a harness trial takes a minute and its kill lands where the loaded machine lets it;
here the same seeded moments are stopped under every timeout, so the timeouts are compared on the
same gaits.
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib
import sys
import time

import numpy as np

from anymal_prior_policy.policy_core import CoreParams, Joints, Odom, PolicyCore
from anymal_prior_policy.runtime import LowLevel
from anymal_prior_sim import robot as R
from anymal_prior_sim.commands import CommandGate
from anymal_prior_sim.simulator import SimConfig, Simulator

ROOT = pathlib.Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "training" / "artifacts" / "lowlevel"
MIN_BASE_HEIGHT, MAX_TILT = 0.25, 0.7  # the fault harness's fall rule (training/configs/highlevel.yaml)
HOLD_S = 2.5


def tilt(sim: Simulator) -> float:
    return math.acos(min(1.0, float(R.quat_wxyz_to_matrix(sim.base_state().quat_wxyz)[2, 2])))


def fallen(sim: Simulator) -> bool:
    b = sim.base_state()
    ground = float(sim.terrain.height_at(b.position[None, :2])[0])
    return b.position[2] - ground < MIN_BASE_HEIGHT or tilt(sim) > math.asin(MAX_TILT)


def kill_mid_walk(ll: LowLevel, walk_s: float, gate: CommandGate, hold_s: float = HOLD_S,
                  silent: int | None = None, terrain: str = "flat") -> dict:
    """Walk ``walk_s`` after the goal, then no more commands (``silent`` given: for that many periods,
    a stalled policy, which then answers again); the gate holds the robot ``hold_s``.

    Returns whether and when (after the kill) it fell, the peak tilt after the kill, and how many
    periods after the kill ran on the last walking target (in full or blended)."""
    sim = Simulator(SimConfig(terrain=terrain, seed=0, lidar_caster="mujoco"))
    core = PolicyCore(ll, CoreParams(control="motion"))
    dt = R.Timing().control_dt
    spawn = sim.base_state().position.copy()
    t_kill = 1.0 + walk_s
    peak, fell, held, walked, k_kill = 0.0, None, 0, None, None
    for k in range(int(round((t_kill + hold_s) / dt))):
        q, qd, _ = sim.joint_state()
        dead = sim.time >= t_kill - 1e-9
        if dead and k_kill is None:
            k_kill = k
        alive = not dead or silent is not None and k >= k_kill + silent
        if alive:  # the policy answers the state just published; its target arrives before the next period
            b = sim.base_state()
            odom = Odom(sim.time, b.position, b.quat_wxyz, b.lin_vel_body, b.ang_vel_body)
            if k == 50:
                assert core.set_goal(spawn[:2] + np.array([5.0, 0.0]), odom) == ""
            r = core.tick(Joints(sim.time, q, qd), odom)
            gate.submit(sim.time, R.JOINT_NAMES, r.q_target)
        elif not gate.timed_out(sim.time):
            held += 1
        gravity = R.quat_wxyz_to_matrix(sim.base_state().quat_wxyz).T @ np.array([0.0, 0.0, -1.0])
        sim.set_joint_targets(gate.target(sim.time, qd, gravity))
        sim.step_control()
        if dead:
            if walked is None:
                walked = float(np.hypot(*(sim.base_state().position[:2] - spawn[:2])))
            peak = max(peak, tilt(sim))
            if fell is None and fallen(sim):
                fell = sim.time - t_kill
                break
    assert walked is not None and walked > 0.5, f"the prior did not walk ({walked} m)"
    return {"walk_s": float(walk_s), "fell_s": fell, "peak_tilt": peak, "held_periods": held, "walked_m": walked}


def summary(rows: list[dict]) -> dict:
    peaks = [r["peak_tilt"] for r in rows]
    return {"stops": len(rows), "falls": sum(r["fell_s"] is not None for r in rows),
            "median_peak_tilt": float(np.median(peaks)), "mean_peak_tilt": float(np.mean(peaks)),
            "held_periods": sorted({r["held_periods"] for r in rows})}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--timeouts", type=float, nargs="+", default=[0.1, 0.06, 0.04, 0.02])
    ap.add_argument("--stops", type=int, default=80)
    ap.add_argument("--seed", type=int, default=2)
    ap.add_argument("--damping", type=float, default=5.0)
    ap.add_argument("--lowlevel", default=str(SHIPPED))
    ap.add_argument("--stall", type=int, default=0, help="the policy misses this many periods, then answers again (0: killed)")
    ap.add_argument("--terrain", default="flat", help="the simulator's terrain (slope_down: the fault harness's)")
    ap.add_argument("--level-time", type=float, default=0.0,
                    help="[s] the gate levels the stop's stance by the base's mean gravity over this long (0: off)")
    ap.add_argument("--out", default="")
    args = ap.parse_args()
    ll = LowLevel(pathlib.Path(args.lowlevel))
    walks = np.random.default_rng(args.seed).uniform(1.5, 4.0, size=args.stops)
    results = {}
    for timeout in args.timeouts:
        t0 = time.monotonic()
        rows = [kill_mid_walk(ll, w, CommandGate(timeout, args.damping, args.level_time), silent=args.stall or None,
                              terrain=args.terrain) for w in walks]
        s = summary(rows)
        results[f"{timeout:g}"] = {**s, "rows": rows}
        print(f"{f'stall {args.stall} ' if args.stall else ''}timeout {timeout:5.3f} s: {s['falls']:2d} of {s['stops']} fell, "
              f"median peak tilt {s['median_peak_tilt']:.3f} rad (mean {s['mean_peak_tilt']:.3f}), periods on the last "
              f"target {s['held_periods']} ({time.monotonic() - t0:.0f} s)", flush=True)
    if args.out:
        pathlib.Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        pathlib.Path(args.out).write_text(json.dumps({"command": " ".join(sys.argv), "results": results}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
