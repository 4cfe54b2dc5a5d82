"""Benchmark: tests/test_goal_stand_still.py's protocol (goal 3 m ahead, 5 s at the goal, a second goal
in a seeded direction; the ROS-free simulator on flat ground) on any student export and seeds, to pick
a student to ship: the suite runs seeds 0-2 on the shipped one.

Run: source scripts/env.sh && python tests/benchmarks/stand_still.py --student training/artifacts/student_runs/s29s --seeds 0 1 2 3 4 5
"""

from __future__ import annotations

import argparse
import pathlib
import sys

import torch

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
import test_goal_stand_still as protocol  # noqa: E402

from anymal_prior_policy.runtime import LowLevel  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--student", type=pathlib.Path, default=protocol.STUDENT, help="a student export folder")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4, 5])
    args = ap.parse_args()
    torch.set_num_threads(1)
    protocol.STUDENT = args.student  # goal_then_hold_then_goal loads the student from here
    ll = LowLevel(protocol.SHIPPED)
    print(f"student {args.student}")
    print(f"{'seed':>4s} {'fell':>12s} {'goal 1 [s]':>10s} {'goal 2 [s]':>10s} {'drift [m]':>9s} {'speed [m/s]':>11s}  walk on")
    fmt = lambda v: "-" if v is None else f"{v:.2f}"  # noqa: E731
    for seed in args.seeds:
        r = protocol.goal_then_hold_then_goal(ll, seed)
        print(f"{seed:4d} {r.fell or 'no':>12s} {fmt(r.goal1_s):>10s} {fmt(r.goal2_s):>10s} {r.drift_m:9.3f} {r.mean_speed:11.3f}  {r.walk_on_motion}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
