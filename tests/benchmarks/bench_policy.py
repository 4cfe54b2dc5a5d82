"""Benchmark: the policy node's tick (observation assembly + inference + result) in-process, and the
latency from a joint state to its joint target across processes.

  source scripts/env.sh && python tests/benchmarks/bench_policy.py [--lowlevel DIR] [--student DIR] [--ticks 2000]

In-process: ``PolicyCore.tick`` in motion control (the prior) and, with a student export, in goal
control (student + prior). Across processes: a probe plays the robot (it publishes /odom, then
/joint_states, and in goal control the perception topics) to a policy node started as `ros2 run`
does, and times each joint state until the target with its stamp arrives. Aim (issue 10): tick
under 2 ms p99, end to end under 5 ms p99.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import sys
import tempfile
import time

import numpy as np

from anymal_prior_policy.policy_core import CoreParams, Extero, Joints, Odom, PolicyCore
from anymal_prior_policy.runtime import LowLevel, Student
from anymal_prior_sim import robot as R

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
ROOT = pathlib.Path(__file__).resolve().parents[2]


def pct(ts: list[float]) -> str:
    a = np.array(ts) * 1e3
    return f"p50 {np.percentile(a, 50):.3f} / p99 {np.percentile(a, 99):.3f} ms"


def in_process(lowlevel: LowLevel, student: Student | None, ticks: int) -> None:
    quat = np.array([1.0, 0, 0, 0])
    for control in ("motion", "goal"):
        if control == "goal" and student is None:
            continue
        core = PolicyCore(lowlevel, CoreParams(control=control), student if control == "goal" else None)
        core.set_goal(np.array([5.0, 0.0]), None)
        ts = []
        for k in range(ticks):
            t = 0.02 * k
            j = Joints(t, R.DEFAULT_Q + 0.01 * np.sin(k), np.zeros(12))
            o = Odom(t, np.array([0, 0, 0.55]), quat, np.zeros(3), np.zeros(3))
            scan, sparse = Extero(t, np.zeros(208)), Extero(t, np.full(288, 10.0))
            t0 = time.perf_counter()
            core.tick(j, o, scan, sparse)
            ts.append(time.perf_counter() - t0)
        print(f"tick, {control} control: {pct(ts[50:])}")


def across_processes(lowlevel: pathlib.Path, student: str, ticks: int) -> None:
    from test_policy_ros import FakeRobot

    from ros_helpers import Probe, Process, bridge_args, unique_domain_id

    domain = unique_domain_id()
    extra = {"student_path": student, "control": "goal"} if student else {"control": "motion"}
    proc = Process("anymal_prior_policy", "policy", bridge_args(lowlevel_path=str(lowlevel), **extra), domain)
    probe = Probe(domain)
    try:
        robot = FakeRobot(probe)
        if student:
            robot.send_goal(5.0, 0.0)
        ts = []
        for _ in range(ticks):
            t0 = time.perf_counter()
            robot.tick(with_scan=bool(student))
            ts.append(time.perf_counter() - t0)
        print(f"joint state -> joint target across processes ({extra['control']} control, probe publishes and "
              f"receives): {pct(ts[20:])}")
    finally:
        probe.close()
        proc.stop()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lowlevel", default=str(ROOT / "training" / "artifacts" / "lowlevel"))
    ap.add_argument("--student", default="", help="student export; default: a random one made here")
    ap.add_argument("--ticks", type=int, default=2000)
    args = ap.parse_args()
    student = args.student
    if not student:
        from anymal_prior_policy.observations import student_policy
        from anymal_prior_training.models.student import StudentPolicy
        from anymal_prior_training.student import export

        student = str(pathlib.Path(tempfile.mkdtemp()) / "student")
        export(StudentPolicy(student_policy().size), pathlib.Path(args.lowlevel), pathlib.Path(student),
               trained="no: random initialisation (benchmark)")
        print(f"(student: untrained, the shipped network size, {student})")
    ll = LowLevel(args.lowlevel)
    in_process(ll, Student(student, ll, 208, 288), args.ticks)
    across_processes(pathlib.Path(args.lowlevel), "", min(args.ticks, 500))
    across_processes(pathlib.Path(args.lowlevel), student, min(args.ticks, 500))
    print("aim (issue 10): tick < 2 ms p99, end to end < 5 ms p99")
    return 0


if __name__ == "__main__":
    sys.exit(main())
