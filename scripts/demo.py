"""The main job: bridge, perception and policy as three processes, a goal 5 m away, every topic
recorded, then a summary. Exit 0 only if the goal was reached.

  python scripts/demo.py [--out outputs/demo] [--lowlevel DIR] [--student DIR] [--timeout 60]

With a student export the policy runs in goal control on the mixed course; without one (today) it
walks the flat course in motion control (the prior alone, steered by choosing library motions from
the goal's bearing), and says so. Every process is resolved through the ament index, as `ros2 run`.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import pathlib
import signal
import subprocess
import sys
import time

import numpy as np
import rclpy
from anymal_prior_msgs.msg import PolicyState
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from anymal_prior_sim.node_utils import ros2_run_path
from anymal_prior_sim.ros_msgs import to_seconds

ROOT = pathlib.Path(__file__).resolve().parents[1]
RELIABLE = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE)


def start(cmd: list[str], log: pathlib.Path, env: dict) -> subprocess.Popen:
    return subprocess.Popen(cmd, stdout=open(log, "w"), stderr=subprocess.STDOUT, env=env)


def stop(p: subprocess.Popen, timeout: float = 20.0) -> int | None:
    """SIGINT; the exit code, or None if it had to be killed after ``timeout`` (a hang)."""
    if p.poll() is None:
        p.send_signal(signal.SIGINT)
        try:
            p.wait(timeout)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
            return None
    return p.returncode


def dds_profile() -> str:
    """The stack's Fast DDS profile, as installed: the default transports with an 8 MiB shared-memory
    segment (``src/anymal_prior_sim/config/fastdds.xml``, docs/ros.md "DDS transports")."""
    from ament_index_python.packages import get_package_share_directory

    return str(pathlib.Path(get_package_share_directory("anymal_prior_sim")) / "config" / "fastdds.xml")


def stack_env(domain: int, transports: str = "profile") -> dict[str, str]:
    """The environment of the stack's processes: ``domain`` and the DDS transports. ``profile`` (the
    demo's): FASTRTPS_DEFAULT_PROFILES_FILE as the environment has it, else ``dds_profile()``;
    ``localhost``: ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, under which rmw_fastrtps puts in its own
    transports (a 512 KiB segment) whatever else is set (what the stack ran on before the profile);
    anything else: that FASTDDS_BUILTIN_TRANSPORTS (UDPv4, DEFAULT, LARGE_DATA, ...), no profile.
    Discovery spans the subnet except with ``localhost``."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET")
    if transports == "localhost":
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        env.pop("FASTRTPS_DEFAULT_PROFILES_FILE", None)
    elif transports == "profile":
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = env.get("FASTRTPS_DEFAULT_PROFILES_FILE") or dds_profile()
        env.pop("FASTDDS_BUILTIN_TRANSPORTS", None)
    else:
        env.pop("FASTRTPS_DEFAULT_PROFILES_FILE", None)
        env["FASTDDS_BUILTIN_TRANSPORTS"] = transports
    return env


def stack_commands(out: pathlib.Path, lowlevel: str, student: str = "", mode: str = "realtime", terrain: str = "",
                   video: bool = True, policy_ros_args: tuple[str, ...] = (),
                   bridge_ros_args: tuple[str, ...] = ()) -> dict[str, list[str]]:
    """The demo's four processes as `ros2 run` command lines, in start order: the bag recorder
    (into ``out/bag``), the bridge, perception and the policy (goal control with a student, else
    motion control). ``terrain`` '' picks the demo's (mixed with a student, else flat);
    ``policy_ros_args`` / ``bridge_ros_args`` go after the policy's / bridge's parameters (e.g.
    remappings ``-r a:=b``, ``-p key:=value``)."""
    control = "goal" if student else "motion"
    terrain = terrain or ("mixed" if student else "flat")
    video_args = ["-p", f"video_path:={out / 'run.mp4'}", "-p", "video_fps:=10.0"] if video else []
    policy = ["--ros-args", "-p", "use_sim_time:=true", "-p", f"lowlevel_path:={lowlevel}", "-p", f"control:={control}"]
    if student:
        policy += ["-p", f"student_path:={student}"]
    return {
        "record": [ros2_run_path("anymal_prior_sim", "record_bag"), str(out / "bag"), "--until-gone", "--discovery-timeout", "30"],
        "bridge": [ros2_run_path("anymal_prior_sim", "bridge"), "--ros-args", "-p", f"mode:={mode}", "-p", f"terrain:={terrain}",
                   *video_args, "-p", "use_sim_time:=false", *bridge_ros_args],
        "perception": [ros2_run_path("anymal_prior_policy", "perception"), "--ros-args", "-p", "use_sim_time:=true"],
        "policy": [ros2_run_path("anymal_prior_policy", "policy"), *policy, *policy_ros_args],
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "outputs" / "demo"))
    ap.add_argument("--lowlevel", default=str(ROOT / "training" / "artifacts" / "lowlevel"))
    ap.add_argument("--student", default="", help="student export; '' = none (motion control)")
    ap.add_argument("--goal", type=float, nargs=2, default=(5.0, 0.0), help="goal relative to the start [m]")
    ap.add_argument("--timeout", type=float, default=60.0, help="[s] simulated time allowed to reach the goal")
    ap.add_argument("--mode", default="realtime", choices=("realtime", "lockstep", "fast"))
    args = ap.parse_args()
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    domain = 1 + os.getpid() % 100
    env = stack_env(domain)
    student = args.student or os.environ.get("DEMO_STUDENT", "")
    control = "goal" if student else "motion"
    terrain = "mixed" if student else "flat"
    if not student:
        print("[demo] the shipped student (training/artifacts/student_wip, work in progress) is not the default yet: the policy "
              "walks in MOTION control (the low-level prior alone, steered by choosing library motions toward the goal) "
              "on the FLAT course; --student DIR runs goal control")
    procs = {name: start(cmd, out / f"{name}.log", env)
             for name, cmd in stack_commands(out, args.lowlevel, student, args.mode, terrain).items()}
    rclpy.init(domain_id=domain)
    node = rclpy.create_node("demo_monitor")
    odom, states, joints = [], [], []
    node.create_subscription(Odometry, "/odom", odom.append, RELIABLE)
    node.create_subscription(PolicyState, "/policy/state", states.append, RELIABLE)
    node.create_subscription(JointState, "/joint_states", joints.append, RELIABLE)
    result = {"reached": False}
    try:
        deadline = time.monotonic() + 60
        while not (odom and states) and time.monotonic() < deadline:
            for name, p in procs.items():
                if p.poll() is not None:
                    raise RuntimeError(f"{name} exited ({p.returncode}): see {out / (name + '.log')}")
            rclpy.spin_once(node, timeout_sec=0.05)
        if not (odom and states):
            raise RuntimeError("the stack did not come up within 60 s (no /odom or /policy/state)")
        t_start = to_seconds(odom[-1].header.stamp)
        p0 = odom[-1].pose.pose.position
        goal = (p0.x + args.goal[0], p0.y + args.goal[1])
        sender = subprocess.run([ros2_run_path("anymal_prior_policy", "send_goal"), "--frame", "odom", "--", f"{goal[0]:.4f}", f"{goal[1]:.4f}"],
                                env=env, capture_output=True, text=True, timeout=60)
        print(f"[demo] {sender.stdout.strip() or sender.stderr.strip()}")
        while True:
            rclpy.spin_once(node, timeout_sec=0.05)
            t = to_seconds(odom[-1].header.stamp)
            if states and states[-1].mode == PolicyState.MODE_GOAL_REACHED:
                result["reached"] = True
                break
            if t - t_start > args.timeout:
                break
            for name, p in procs.items():
                if name != "record" and p.poll() is not None:
                    raise RuntimeError(f"{name} exited ({p.returncode}): see {out / (name + '.log')}")
        t_end = to_seconds(odom[-1].header.stamp)
        xy = np.array([[o.pose.pose.position.x, o.pose.pose.position.y] for o in odom
                       if t_start <= to_seconds(o.header.stamp) <= t_end])[::5]  # 10 Hz: sway is not travel
        path = float(np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=1))) if len(xy) > 1 else 0.0
        # cost of transport (the paper's): sum |tau qdot| / (m g v), over the run
        js = [j for j in joints if t_start <= to_seconds(j.header.stamp) <= t_end]
        power = np.array([np.sum(np.abs(np.array(j.effort) * np.array(j.velocity))) for j in js]) if js else np.zeros(1)
        dt = (t_end - t_start) / max(len(js), 1)
        energy = float(power.sum() * dt)
        final = math.hypot(goal[0] - odom[-1].pose.pose.position.x, goal[1] - odom[-1].pose.pose.position.y)
        result.update(control=control, terrain=terrain, time_s=t_end - t_start, path_length_m=path,
                      final_distance_m=final, cost_of_transport=energy / (51.6 * 9.8 * max(path, 1e-6)),
                      last_state=states[-1].status, modes=sorted({s.mode for s in states}))
    except RuntimeError as e:
        result["error"] = str(e)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        for name in ("policy", "perception", "bridge"):
            stop(procs[name])
        try:
            procs["record"].wait(30)
        except subprocess.TimeoutExpired:
            stop(procs["record"])
    (out / "summary.json").write_text(json.dumps(result, indent=1))
    strip = subprocess.run([sys.executable, str(ROOT / "scripts" / "frame_strip.py"), str(out / "run.mp4"), str(out / "strip.png")],
                           capture_output=True, text=True)
    print("[demo] summary: " + json.dumps(result))
    print(f"[demo] bag {out / 'bag'}, video {out / 'run.mp4'}, frames {out / 'strip.png'}" + ("" if strip.returncode == 0 else f" (no strip: {strip.stderr.strip()[-200:]})"))
    if "error" in result:
        print(f"[demo] FAILED: {result['error']}")
        return 1
    print(f"[demo] goal {'REACHED' if result['reached'] else 'NOT reached'} in {result['time_s']:.1f} s, "
          f"path {result['path_length_m']:.2f} m, {result['final_distance_m']:.2f} m from the goal, CoT {result['cost_of_transport']:.2f}")
    return 0 if result["reached"] else 1


if __name__ == "__main__":
    sys.exit(main())
