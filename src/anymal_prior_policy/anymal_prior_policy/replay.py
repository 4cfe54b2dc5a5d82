"""Replay a recorded run's inputs through a fresh policy node and compare its joint targets with the
recorded ones: the regression check anyone can run on a bag.

  ros2 run anymal_prior_policy replay_policy BAG [--tolerance 1e-5] [-- --ros-args -p key:=value ...]

Starts the policy node as `ros2 run` would (ament index) on a private ROS domain, with the
parameters after ``--`` (those of the recorded run), publishes the bag's /joint_states, /odom,
perception, goal and command messages in recorded order, waits for the node's answer to each joint
state, and matches answers to the recorded /joint_targets by stamp. Prints the largest difference,
its joint and stamp, and exits 1 if it exceeds --tolerance. A lock-step run reproduces to float
tolerance (the node is deterministic given its inputs' order, which the pairing by stamp fixes).
"""

from __future__ import annotations

import argparse
import bisect
import os
import pathlib
import subprocess
import sys
import tempfile
import time

import numpy as np
import rclpy
from anymal_prior_msgs.msg import PolicyState
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from anymal_prior_sim import robot as R
from anymal_prior_sim.bag_io import BagError, bag_messages, import_msg_type, open_bag
from anymal_prior_sim.node_utils import ros2_run_path
from anymal_prior_sim.ros_msgs import to_seconds

INPUTS = ("/joint_states", "/odom", "/perception/foot_scan", "/perception/sparse_lidar", "/goal_pose", "/cmd_vel",
          "/policy/motion")
RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


COMMANDS = ("/goal_pose", "/cmd_vel", "/policy/motion")


def read_bag(path: str) -> tuple[list[tuple[str, object]], dict[float, np.ndarray], dict[float, PolicyState]]:
    """(inputs in recorded order as (topic, message), recorded targets by stamp in JOINT_NAMES order,
    the policy's state at each tick: its command count, mode and status)."""
    reader = open_bag(path)
    try:
        topics = {c.topic: c for c in reader.connections}
        for need in ("/joint_states", "/odom", "/joint_targets", "/policy/state"):
            if need not in topics:
                raise BagError(f"{path}: no {need} in the bag (topics: {sorted(topics)})")
        conns = [c for c in reader.connections if c.topic in INPUTS or c.topic in ("/joint_targets", "/policy/state")]
        types = {c.id: import_msg_type(c.msgtype) for c in conns}
        inputs, targets, states = [], {}, {}
        for conn, _, data in bag_messages(reader, conns, path):
            try:
                msg = deserialize_message(bytes(data), types[conn.id])
            except Exception as e:  # noqa: BLE001 - rclpy raises several types for bad CDR
                raise BagError(f"{path}: a {conn.topic} message does not deserialise as {conn.msgtype} ({e})") from None
            if conn.topic == "/joint_targets":
                targets[round(to_seconds(msg.header.stamp), 6)] = R.reorder(np.array(msg.position), msg.name)
            elif conn.topic == "/policy/state":
                states[round(to_seconds(msg.header.stamp), 6)] = msg
            else:
                inputs.append((conn.topic, msg))
        return inputs, targets, states
    finally:
        reader.close()


PAIRED = ("/odom", "/perception/foot_scan")  # the node pairs these with the joint state of their stamp


def paired_first(inputs: list[tuple[str, object]]) -> list[tuple[str, object]]:
    """The recorded inputs with each odometry and foot scan that was recorded after the first joint
    state of its stamp (or newer) moved to just before that joint state.

    The recorder's order across topics is its own delivery order: an odometry can be recorded after
    the next joint state although the live node had it in time (in lock-step the bridge cannot have
    stepped on without the node's answer). Replayed in that order the node waited out pair_timeout_s
    and ticked with the older odometry: the one-tick divergence of the replay test (found with
    ``--list``). Everything else keeps its recorded place."""
    js_index = [i for i, (topic, _) in enumerate(inputs) if topic == "/joint_states"]
    # running maximum of the joint-state stamps in file order: the first index where it reaches t is
    # the first joint state of stamp t or newer, found by bisection (bags hold ~10^5 of each)
    reached = np.maximum.accumulate([to_seconds(inputs[i][1].header.stamp) for i in js_index]) if js_index else []
    keyed = []
    for i, (topic, m) in enumerate(inputs):
        key = float(i)
        if topic in PAIRED:
            k = bisect.bisect_left(reached, to_seconds(m.header.stamp) - 1e-9)
            if k < len(js_index) and js_index[k] < i:
                key = js_index[k] - 0.5
        keyed.append((key, i, topic, m))
    return [(topic, m) for _, _, topic, m in sorted(keyed)]


def replay(bag: str, node_args: list[str], timeout: float = 10.0) -> dict:
    inputs, recorded, recorded_states = read_bag(bag)
    counts = {t: int(m.command_count) for t, m in recorded_states.items()}
    commands = [(topic, msg) for topic, msg in inputs if topic in COMMANDS]
    inputs = paired_first([(topic, msg) for topic, msg in inputs if topic not in COMMANDS])
    domain = 150 + os.getpid() % 80
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    exe = ros2_run_path("anymal_prior_policy", "policy")
    log = tempfile.NamedTemporaryFile("w+", suffix=".policy.log", delete=False)
    proc = subprocess.Popen([str(exe), *node_args], env=env, stdout=log, stderr=subprocess.STDOUT)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node("policy_replay", context=ctx)
    try:
        from rclpy.executors import SingleThreadedExecutor

        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        got: dict[float, np.ndarray] = {}
        got_states: dict[float, PolicyState] = {}
        node.create_subscription(PolicyState, "/policy/state",
                                 lambda m: got_states.__setitem__(round(to_seconds(m.header.stamp), 6), m), RELIABLE)
        node.create_subscription(JointState, "/joint_targets",
                                 lambda m: got.__setitem__(round(to_seconds(m.header.stamp), 6),
                                                           R.reorder(np.array(m.position), m.name)), RELIABLE)
        pubs = {}
        for topic, msg in inputs + commands:
            if topic not in pubs:
                pubs[topic] = node.create_publisher(type(msg), topic, RELIABLE)

        def spin_until(pred, what: str, limit: float = timeout, strict: bool = True) -> None:
            deadline = time.monotonic() + limit
            while not pred():
                if proc.poll() is not None:
                    raise RuntimeError(f"the policy node exited ({proc.returncode}):\n{pathlib.Path(log.name).read_text()}")
                if time.monotonic() > deadline:
                    if not strict:
                        return
                    raise RuntimeError(f"timed out waiting for {what}")
                ex.spin_once(timeout_sec=0.01)

        def answered(stamp: float) -> None:
            # every joint state is answered before the next goes out, as in the lock-step run: the
            # states before the bag's first recorded target too. Sent in a burst (hundreds when the
            # recorder found the policy's topics late), they overran the node's queue and it ticked
            # fewer times than the live one (a phase apart: the replay test's CI failure, 0.44 rad).
            # Whether the live node answered those is not in the bag: wait for them, not on them.
            if stamp in recorded:
                spin_until(lambda: stamp in got, f"the answer to the joint state at {stamp}")
            else:
                spin_until(lambda: stamp in got, "", limit=min(timeout, 2.0), strict=False)

        spin_until(lambda: all(p.get_subscription_count() for p in pubs.values()), "the policy node's subscriptions")
        sent, awaiting = 0, None
        for topic, msg in inputs:
            if topic == "/joint_states":
                t = round(to_seconds(msg.header.stamp), 6)
                # the previous joint state's answer first: its odometry (recorded after it) is out now
                if awaiting is not None:
                    answered(awaiting)
                # the commands the recorded policy had received when it ticked on this joint state
                if sent < counts.get(t, sent):
                    while sent < min(counts[t], len(commands)):
                        pubs[commands[sent][0]].publish(commands[sent][1])
                        sent += 1
                    end = time.monotonic() + 0.1
                    while time.monotonic() < end:  # delivered before the joint state that applies them
                        ex.spin_once(timeout_sec=0.005)
                got.pop(t, None)  # a republished stamp: wait for its own answer
                pubs[topic].publish(msg)
                awaiting = t
            else:
                pubs[topic].publish(msg)
        if awaiting is not None:
            answered(awaiting)
        common = sorted(set(got) & set(recorded))
        if not common:
            raise RuntimeError("no joint targets to compare (no stamps in common)")
        diffs = np.array([np.abs(got[t] - recorded[t]) for t in common])
        k, j = np.unravel_index(np.argmax(diffs), diffs.shape)
        worst = diffs.max(1)
        first = next((common[i] for i in np.flatnonzero(worst > 0.0)), None)
        return {"first_difference": None if first is None else
                (first, _describe(recorded_states.get(first)), _describe(got_states.get(first))),
                "compared": len(common), "recorded": len(recorded), "max_abs_diff": float(diffs.max()),
                "at_stamp": common[k], "joint": R.JOINT_NAMES[j], "mean_abs_diff": float(diffs.mean()),
                "differing": [(common[i], float(worst[i])) for i in np.flatnonzero(worst > 0.0)]}
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()


def _describe(state: PolicyState | None) -> str:
    return "no policy state" if state is None else f"mode {state.mode} '{state.status}'"


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    node_args = argv[argv.index("--") + 1:] if "--" in argv else []
    own = argv[:argv.index("--")] if "--" in argv else argv
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("bag")
    ap.add_argument("--tolerance", type=float, default=1e-5, help="largest acceptable joint-target difference [rad]")
    ap.add_argument("--list", action="store_true", help="also print every stamp whose targets differ at all")
    args = ap.parse_args(own)
    try:
        r = replay(args.bag, node_args)
    except (BagError, RuntimeError) as e:
        print(f"replay_policy: {e}", file=sys.stderr)
        return 2
    print(f"compared {r['compared']} of {r['recorded']} recorded joint-target messages: largest difference "
          f"{r['max_abs_diff']:.3g} rad ({r['joint']} at t = {r['at_stamp']:.3f} s), mean {r['mean_abs_diff']:.3g} rad")
    if r["first_difference"]:
        t, rec, new = r["first_difference"]
        print(f"first difference at t = {t:.3f} s: recorded {rec}; replayed {new}")
    if args.list:
        for t, d in r["differing"]:
            print(f"  t = {t:.3f} s: {d:.3g} rad")
    return 0 if r["max_abs_diff"] <= args.tolerance else 1


if __name__ == "__main__":
    sys.exit(main())
