"""Long run: the whole stack walking between goals for a long time, to see that nothing degrades.

  python tests/benchmarks/long_run.py [--minutes 30] [--out outputs/long_run] [--record]

Bridge (realtime, flat course), perception and policy as three processes resolved like `ros2 run`
(with --record, the bag recorder as a fourth). Goals 5 m away in seeded random directions, one
after the other, each given --goal-timeout seconds of simulated time. Prints and writes to
``<out>/summary.json``:
  - memory: each process's resident set (VmRSS) sampled every 10 s; growth from the end of the
    warm-up (first 2 min) to the end, against the stated bound (--rss-bound-mb, default 30 MB);
  - deadlines at 50 Hz: a joint state whose target (same stamp) did not reach this monitor within
    one control period of the joint state's arrival, or never; and bridge periods that came late
    (a gap between joint states over 1.5 periods);
  - every goal's outcome (reached or not, time, final distance) in ``<out>/goals.jsonl``.
A benchmark, not a test: it reports numbers and exits 0 unless the stack failed to run.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import pathlib
import subprocess
import sys
import time

import numpy as np
import rclpy
from anymal_prior_msgs.msg import PolicyState
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from anymal_prior_sim import robot as R
from anymal_prior_sim.node_utils import ros2_run_path
from anymal_prior_sim.ros_msgs import to_seconds

ROOT = pathlib.Path(__file__).resolve().parents[2]
RELIABLE = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE)
PERIOD = R.Timing().control_dt


def rss_mb(pid: int) -> float:
    try:
        for line in pathlib.Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except FileNotFoundError:
        pass
    return float("nan")


class Monitor:
    """Arrival times of joint states and targets by stamp, and the latest odometry and state."""

    def __init__(self, node):
        self.js_arrival: dict[float, float] = {}
        self.target_arrival: dict[float, float] = {}
        self.odom: Odometry | None = None
        self.state: PolicyState | None = None
        node.create_subscription(JointState, "/joint_states", self._js, RELIABLE)
        node.create_subscription(JointState, "/joint_targets", self._target, RELIABLE)
        node.create_subscription(Odometry, "/odom", lambda m: setattr(self, "odom", m), RELIABLE)
        node.create_subscription(PolicyState, "/policy/state", lambda m: setattr(self, "state", m), RELIABLE)
        self.goal_pub = node.create_publisher(PoseStamped, "/goal_pose", RELIABLE)

    def _js(self, m: JointState) -> None:
        self.js_arrival.setdefault(round(to_seconds(m.header.stamp), 6), time.monotonic())

    def _target(self, m: JointState) -> None:
        self.target_arrival.setdefault(round(to_seconds(m.header.stamp), 6), time.monotonic())

    def deadlines(self, until: float) -> tuple[int, int, int]:
        """(joint states considered, targets late or missing, late bridge periods), for joint states
        that arrived before ``until`` (monotonic) so that their answer had time to come."""
        stamps = sorted(s for s, a in self.js_arrival.items() if a < until)
        late = sum(1 for s in stamps if self.target_arrival.get(s, math.inf) - self.js_arrival[s] > PERIOD)
        arrivals = np.array([self.js_arrival[s] for s in stamps])
        slow = int(np.sum(np.diff(arrivals) > 1.5 * PERIOD)) if len(arrivals) > 1 else 0
        return len(stamps), late, slow


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=30.0, help="wall (= simulated, realtime) minutes")
    ap.add_argument("--out", default=str(ROOT / "outputs" / "long_run"))
    ap.add_argument("--lowlevel", default=str(ROOT / "training" / "artifacts" / "lowlevel"))
    ap.add_argument("--goal-distance", type=float, default=5.0)
    ap.add_argument("--goal-timeout", type=float, default=60.0, help="[s] simulated time per goal")
    ap.add_argument("--warmup", type=float, default=120.0, help="[s] memory growth is counted after this")
    ap.add_argument("--rss-bound-mb", type=float, default=30.0, help="allowed RSS growth per process after warm-up")
    ap.add_argument("--record", action="store_true", help="also run the bag recorder on every topic")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    domain = 1 + (os.getpid() * 7) % 100
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    cmds = {
        "bridge": [ros2_run_path("anymal_prior_sim", "bridge"), "--ros-args", "-p", "mode:=realtime", "-p", "terrain:=flat",
                   "-p", "use_sim_time:=false"],
        "perception": [ros2_run_path("anymal_prior_policy", "perception"), "--ros-args", "-p", "use_sim_time:=true"],
        "policy": [ros2_run_path("anymal_prior_policy", "policy"), "--ros-args", "-p", "use_sim_time:=true",
                   "-p", f"lowlevel_path:={args.lowlevel}", "-p", "control:=motion"],
    }
    if args.record:
        cmds["record"] = [ros2_run_path("anymal_prior_sim", "record_bag"), str(out / "bag"), "--until-gone"]
    if args.record and (out / "bag").exists():
        raise SystemExit(f"{out / 'bag'} exists: remove it or pass another --out")
    procs = {k: subprocess.Popen(c, stdout=open(out / f"{k}.log", "w"), stderr=subprocess.STDOUT, env=env)
             for k, c in cmds.items()}
    rclpy.init(domain_id=domain)
    node = rclpy.create_node("long_run_monitor")
    mon = Monitor(node)
    rng = np.random.default_rng(args.seed)
    memory: list[dict] = []
    goals_log = (out / "goals.jsonl").open("w")
    outcomes: list[dict] = []
    error = ""
    t0 = time.monotonic()
    next_sample = t0
    try:
        while mon.odom is None or mon.state is None:
            rclpy.spin_once(node, timeout_sec=0.05)
            if time.monotonic() - t0 > 90:
                raise RuntimeError("the stack did not come up within 90 s")
        t_run = time.monotonic()
        end = t_run + 60.0 * args.minutes
        goal = None
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.02)
            now = time.monotonic()
            if now >= next_sample:
                memory.append({"t": now - t_run, **{k: rss_mb(p.pid) for k, p in procs.items()}})
                next_sample = now + 10.0
            for k, p in procs.items():
                if p.poll() is not None:
                    raise RuntimeError(f"{k} exited with {p.returncode}: see {out / (k + '.log')}")
            t_sim = to_seconds(mon.odom.header.stamp)
            pos = mon.odom.pose.pose.position
            if goal is None:
                a = rng.uniform(-math.pi, math.pi)
                goal = {"index": len(outcomes), "x": pos.x + args.goal_distance * math.cos(a),
                        "y": pos.y + args.goal_distance * math.sin(a), "sent_sim_s": t_sim}
                msg = PoseStamped()
                msg.header.frame_id = "odom"
                msg.pose.position.x, msg.pose.position.y = goal["x"], goal["y"]
                mon.goal_pub.publish(msg)
                continue
            reached = mon.state.mode == PolicyState.MODE_GOAL_REACHED and t_sim > goal["sent_sim_s"] + 0.5
            if reached or t_sim - goal["sent_sim_s"] > args.goal_timeout:
                goal.update(reached=bool(reached), time_s=t_sim - goal["sent_sim_s"],
                            final_distance_m=math.hypot(goal["x"] - pos.x, goal["y"] - pos.y), last_status=mon.state.status)
                goals_log.write(json.dumps(goal) + "\n")
                goals_log.flush()
                outcomes.append(goal)
                print(f"[long_run] goal {goal['index']}: {'reached' if reached else 'not reached'} after "
                      f"{goal['time_s']:.1f} s, {goal['final_distance_m']:.2f} m from it", flush=True)
                goal = None
        n_js, late, slow = mon.deadlines(time.monotonic() - 1.0)
    except RuntimeError as e:
        error = str(e)
        n_js = late = slow = 0
    except KeyboardInterrupt:
        error = "interrupted"
        n_js, late, slow = mon.deadlines(time.monotonic() - 1.0)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        for p in procs.values():
            if p.poll() is None:
                p.send_signal(2)
        for p in procs.values():
            try:
                p.wait(30)
            except subprocess.TimeoutExpired:
                p.kill()
        goals_log.close()
    warm = [m for m in memory if m["t"] >= args.warmup]
    growth = {k: (warm[-1][k] - warm[0][k]) if len(warm) > 1 else float("nan") for k in procs}
    summary = {
        "minutes": args.minutes, "error": error,
        "rss_mb_after_warmup": {k: warm[0][k] for k in procs} if warm else {},
        "rss_mb_at_end": {k: warm[-1][k] for k in procs} if warm else {},
        "rss_growth_mb": growth, "rss_bound_mb": args.rss_bound_mb,
        "rss_within_bound": bool(warm) and all(g <= args.rss_bound_mb for g in growth.values()),
        "joint_states": n_js, "targets_late_or_missing": late, "bridge_periods_late": slow,
        "goals": len(outcomes), "goals_reached": sum(o["reached"] for o in outcomes),
    }
    (out / "memory.json").write_text(json.dumps(memory))
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    print("[long_run] " + json.dumps(summary))
    return 1 if error else 0


if __name__ == "__main__":
    sys.exit(main())
