"""Start and Ctrl-C the bridge many times; print how many stops did not exit cleanly.

  python tests/benchmarks/repeat_bridge_stops.py [--runs 120] [--after 0.5]

The measurement behind the bridge's own signal handling: with rclpy's handler, about 1 stop in 30
crashed with SIGSEGV on this 2-core machine under load (e.g. with `yes > /dev/null &` running).
Each run: a realtime bridge, a probe that commands it for 1 s, then --after s of quiet, then SIGINT.
Run it with PYTHONFAULTHANDLER=1 to see where a crashing process was.
"""

from __future__ import annotations

import argparse
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from sensor_msgs.msg import JointState  # noqa: E402

from anymal_prior_sim import robot as R  # noqa: E402
from ros_helpers import Probe, Process, bridge_args, unique_domain_id  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=120)
    ap.add_argument("--after", type=float, default=0.5, help="[s] quiet time before the SIGINT")
    args = ap.parse_args()
    codes: dict[int, int] = {}
    for _ in range(args.runs):
        domain = unique_domain_id()
        proc = Process("anymal_prior_sim", "bridge", bridge_args(mode="realtime", terrain="flat", lidar_enabled=False),
                       domain)
        probe = Probe(domain)
        try:
            joints = probe.collect(JointState, "/joint_states")
            pub = probe.node.create_publisher(JointState, "/joint_targets", 10)
            probe.spin_until(lambda: pub.get_subscription_count() > 0 and joints, 15.0, "the bridge")
            stance = JointState(name=list(R.JOINT_NAMES), position=R.DEFAULT_Q.tolist())
            timer = probe.node.create_timer(0.05, lambda: pub.publish(stance))
            probe.spin_for(1.0)
            timer.cancel()
            probe.spin_for(args.after)
            out = proc.stop()
        finally:
            probe.close()
        codes[proc.returncode] = codes.get(proc.returncode, 0) + 1
        if proc.returncode != 0:
            print(out[-2000:])
    bad = sum(n for rc, n in codes.items() if rc != 0)
    print(f"{args.runs} stops: exit codes {codes}; not clean: {bad}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
