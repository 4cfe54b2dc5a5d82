"""A subscriber SIGKILLed and restarted, over and over, against one publisher of the bridge's sizes:
how often the restarted subscriber hears nothing, and whether a subscriber that stays up keeps hearing.

The fault harness met it once in the suite (docs/faults.md, "A restarted perception that hears
nothing"); a stack trial takes 30 s, so this isolates the DDS part at a few seconds a cycle. The
publisher sends what the bridge does that matters here: a 250 kB cloud at 10 Hz (sensor-data QoS)
and a small reliable state at 50 Hz. Each cycle starts the subscriber, waits for both topics
(``--hear-timeout``), kills it at a random moment 0.2-1.5 s later and restarts it 0-0.5 s on. A
restart that hears nothing within the timeout is a failure; the cycle then waits ``--recover-s``
more to see whether it ever does. Prints one line per cycle and a summary.

    python tests/benchmarks/shm_restart.py --cycles 100 [--transports profile|localhost|UDPv4|...]
"""

from __future__ import annotations

import argparse
import json
import pathlib
import signal
import subprocess
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts"))
sys.path.insert(0, str(ROOT / "tests"))
import demo  # noqa: E402
from ros_helpers import unique_domain_id  # noqa: E402

PUBLISHER = r"""
import sys, time
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import JointState, PointCloud2
rclpy.init()
node = rclpy.create_node("shm_restart_publisher")
cloud_pub = node.create_publisher(PointCloud2, "/lidar/points", qos_profile_sensor_data)
state_pub = node.create_publisher(JointState, "/joint_states", QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
cloud = PointCloud2(height=1, width=250_000 // 16, point_step=16, row_step=250_000, is_dense=True)
cloud.data = bytes(250_000)
state = JointState(name=[f"j{i}" for i in range(12)], position=[0.0] * 12)
print("publishing", flush=True)
k, t0 = 0, time.monotonic()
while rclpy.ok():
    state.header.stamp.sec = k
    state_pub.publish(state)
    if k % 5 == 0:
        cloud.header.stamp.sec = k
        cloud_pub.publish(cloud)
    k += 1
    time.sleep(max(0.0, t0 + 0.02 * k - time.monotonic()))
"""

SUBSCRIBER = r"""
import sys, time
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import JointState, PointCloud2
rclpy.init()
node = rclpy.create_node(sys.argv[1])
seen = {}
def heard(topic):
    def cb(msg):
        if topic not in seen:
            seen[topic] = 0
            print(f"first {topic} {time.monotonic():.3f}", flush=True)
        seen[topic] += 1
    return cb
node.create_subscription(PointCloud2, "/lidar/points", heard("/lidar/points"), qos_profile_sensor_data)
node.create_subscription(JointState, "/joint_states", heard("/joint_states"), QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
print(f"started {time.monotonic():.3f}", flush=True)
last = time.monotonic()
while rclpy.ok():
    rclpy.spin_once(node, timeout_sec=0.05)
    if time.monotonic() - last > 1.0:
        last = time.monotonic()
        print("counts " + " ".join(f"{k}={v}" for k, v in sorted(seen.items())), flush=True)
"""


def firsts(log: pathlib.Path) -> set[str]:
    return {line.split()[1] for line in log.read_text().splitlines() if line.startswith("first ")}


def counts(log: pathlib.Path) -> dict[str, int]:
    lines = [line for line in log.read_text().splitlines() if line.startswith("counts")]
    return {} if not lines else {k: int(v) for k, v in (kv.split("=") for kv in lines[-1].split()[1:])}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=50)
    ap.add_argument("--transports", default="profile", help="as fault_harness.py's --transports")
    ap.add_argument("--hear-timeout", type=float, default=10.0, help="[s] for the restarted subscriber's first messages")
    ap.add_argument("--recover-s", type=float, default=20.0, help="[s] more, after a failure, to see whether it ever hears")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=str(ROOT / "outputs" / "shm_restart"))
    args = ap.parse_args()
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(args.seed)
    env = demo.stack_env(unique_domain_id(), args.transports)
    pub = demo.start([sys.executable, "-c", PUBLISHER], out / "publisher.log", env)
    steady = demo.start([sys.executable, "-c", SUBSCRIBER, "steady"], out / "steady.log", env)
    rows, failures = [], 0
    try:
        for cycle in range(args.cycles):
            log = out / f"victim_{cycle}.log"
            t_start = time.monotonic()
            victim = demo.start([sys.executable, "-c", SUBSCRIBER, "victim"], log, env)
            want = {"/lidar/points", "/joint_states"}
            while firsts(log) != want and time.monotonic() < t_start + args.hear_timeout:
                time.sleep(0.05)
            heard_s = time.monotonic() - t_start if firsts(log) == want else None
            recovered_s = None
            if heard_s is None:
                failures += 1
                while firsts(log) != want and time.monotonic() < t_start + args.hear_timeout + args.recover_s:
                    time.sleep(0.1)
                recovered_s = time.monotonic() - t_start if firsts(log) == want else None
            before = counts(out / "steady.log")
            time.sleep(float(rng.uniform(0.2, 1.5)))
            victim.send_signal(signal.SIGKILL)
            victim.wait(10)
            time.sleep(float(rng.uniform(0.0, 0.5)))
            row = {"cycle": cycle, "heard_s": heard_s, "missing": sorted(want - firsts(log)), "recovered_s": recovered_s,
                   "steady_counts": before}
            rows.append(row)
            print(json.dumps(row), flush=True)
            if pub.poll() is not None or steady.poll() is not None:
                print("the publisher or the steady subscriber exited", flush=True)
                break
        steady_end = counts(out / "steady.log")
    finally:
        for p in (steady, pub):
            demo.stop(p, 10.0)
    heard = [r["heard_s"] for r in rows if r["heard_s"] is not None]
    summary = {"transports": args.transports, "cycles": len(rows), "restarts_that_heard_nothing": failures,
               "of_those_recovered": sum(r["recovered_s"] is not None for r in rows if r["heard_s"] is None),
               "heard_s_p50": float(np.median(heard)) if heard else None, "heard_s_max": max(heard) if heard else None,
               "steady_counts_end": steady_end}
    print(json.dumps(summary))
    (out / "summary.json").write_text(json.dumps({"command": " ".join(sys.argv), **summary, "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
