"""Fault injection: the stack as `make demo` runs it, one fault per trial at a random moment of a
walk to a goal, and what the stack does about it.

  python tests/benchmarks/fault_harness.py [--faults all] [--trials 2] [--terrains slope_down]
      [--student DIR] [--out outputs/faults] [--seed 0]

Each trial starts the demo's processes (``scripts/demo.py``'s ``stack_commands``: bag recorder,
bridge in realtime, perception, policy; no video), with a ``fault_relay`` between the bridge /
perception and the policy for the network faults (the policy's inputs remapped to the relayed
names), sends a goal 5 m ahead, injects the fault 1.5-4 s (simulated, seeded) into the walk and
watches until the goal is reached, the robot fell, or --goal-timeout. Then every process gets
SIGINT and must exit within --exit-timeout. Without --student the policy runs in motion control
(the prior alone), which takes no perception input; with one, in goal control.

Per trial (``<out>/trials.jsonl``, a table on stdout, ``<out>/summary.json``): the time from the
fault to the policy's safe stop (its state, and whether its joint targets are the safe stop's:
``commands.stop_target``, the default stance damped by the policy's stop_damping), for a
perception fault in goal control the delay from the input going stale (the newest foot scan
before the stop + the policy's max_age_s) to that stop, whether and when the robot fell (base below min_base_height above the terrain or
tilted past max_tilt, as training/configs/highlevel.yaml), the time from the fault's end to
walking again, whether the goal was reached, whether the bag holds every period the bridge
published (/clock, /joint_states, /odom, /foot_contacts: every stamp from the first recorded to
the bridge's last; /lidar/points, best effort: the share of the clouds after the fault), and each
process's exit. --transports picks the stack's DDS transports (``demo.stack_env``): ``profile``
(default, as make demo) the shipped Fast DDS profile (shared memory with an 8 MiB segment + UDPv4),
``localhost`` rmw_fastrtps's own under ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (shared memory with
the default 512 KiB segment + UDPv4: what the stack ran on before), or any FASTDDS_BUILTIN_TRANSPORTS
value (UDPv4, DEFAULT, LARGE_DATA, ...).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import pathlib
import re
import signal
import subprocess
import sys
import threading
import time
from dataclasses import asdict, dataclass, field

import numpy as np
import rclpy
import yaml
from anymal_prior_msgs.msg import FootHeightScan, PolicyState
from anymal_prior_msgs.srv import ResetRobot
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from anymal_prior_policy.policy_node import FOOT_SCAN, SENSOR_INPUTS
from anymal_prior_sim import node_utils
from anymal_prior_sim import robot as R
from anymal_prior_sim import terrain as T
from anymal_prior_sim.commands import stop_target
from anymal_prior_sim.node_utils import ros2_run_path
from anymal_prior_sim.params import load_ros_params
from anymal_prior_sim.ros_msgs import to_seconds

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts"))
import demo  # noqa: E402  (scripts/demo.py: the stack's command lines, start and stop)

RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
PERIOD = R.Timing().control_dt
SHIPPED = ROOT / "training" / "artifacts" / "lowlevel"
_ENV = yaml.safe_load((ROOT / "training" / "configs" / "highlevel.yaml").read_text())["env"]
MIN_BASE_HEIGHT, MAX_TILT = float(_ENV["min_base_height"]), float(_ENV["max_tilt"])


def _share_params(package: str, filename: str, node: str) -> dict:
    from ament_index_python.packages import get_package_share_directory

    return load_ros_params(pathlib.Path(get_package_share_directory(package)) / "config" / filename, node)


POLICY_MAX_AGE = float(_share_params("anymal_prior_policy", "policy.yaml", "anymal_prior_policy")["max_age_s"])
POLICY_STOP_DAMPING = float(_share_params("anymal_prior_policy", "policy.yaml", "anymal_prior_policy")["stop_damping"])
COMMAND_TIMEOUT = float(_share_params("anymal_prior_sim", "bridge.yaml", "anymal_prior_sim_bridge")["command_timeout_s"])
RELAYED = (*SENSOR_INPUTS, "/clock")  # what the policy consumes from the other nodes (/clock: use_sim_time)
INTERRUPTED = threading.Event()  # Ctrl-C: the trial in progress ends (its processes stopped), no more start
STOPPED_MODES = (PolicyState.MODE_SAFE_STOP, PolicyState.MODE_WAITING_FOR_INPUTS)
GOING_MODES = (PolicyState.MODE_WALKING, PolicyState.MODE_GOAL_REACHED)


@dataclass(frozen=True)
class Fault:
    name: str
    what: str
    kind: str                 # kill | freeze | relay | reset
    target: str = ""          # the process killed or frozen
    hold_s: float = 0.0       # kill: restart after; freeze: SIGCONT after [wall s]
    relay: dict | None = None  # the fault_relay command (JSON)


SENSORS = list(SENSOR_INPUTS)
FAULTS = {f.name: f for f in [
    Fault("perception_kill", "perception SIGKILLed, restarted 2 s later", "kill", "perception", 2.0),
    Fault("policy_kill", "policy SIGKILLed, restarted 2 s later (the goal is sent again)", "kill", "policy", 2.0),
    Fault("perception_freeze_0.5", "perception SIGSTOPped 0.5 s, then SIGCONT", "freeze", "perception", 0.5),
    Fault("perception_freeze_3", "perception SIGSTOPped 3 s, then SIGCONT", "freeze", "perception", 3.0),
    Fault("recorder_freeze_1", "the bag recorder SIGSTOPped 1 s, then SIGCONT", "freeze", "record", 1.0),
    Fault("drop_10", "10 % of the policy's sensor inputs dropped for 10 s", "relay",
          relay={"topics": SENSORS, "drop": 0.1, "duration_s": 10.0}),
    Fault("drop_30", "30 % of the policy's sensor inputs dropped for 10 s", "relay",
          relay={"topics": SENSORS, "drop": 0.3, "duration_s": 10.0}),
    Fault("delay", "the policy's sensor inputs delayed 50-200 ms for 10 s", "relay",
          relay={"topics": SENSORS, "delay": [0.05, 0.2], "duration_s": 10.0}),
    Fault("burst", "40 joint states and odometries out of order and duplicated", "relay",
          relay={"topics": ["/joint_states", "/odom"], "burst": 40, "duration_s": 5.0}),
    Fault("reset", "/sim/reset mid-walk (back to the spawn point)", "reset"),
    Fault("clock_stop", "/clock to the policy stops for 3 s", "relay",
          relay={"topics": ["/clock"], "drop": 1.0, "duration_s": 3.0}),
]}


@dataclass
class Options:
    terrain: str = "slope_down"
    student: str = ""
    lowlevel: str = str(SHIPPED)
    goal_distance: float = 5.0
    goal_timeout: float = 40.0       # [sim s] after the goal was sent
    fault_window: tuple[float, float] = (1.5, 4.0)  # [sim s] after the goal was sent
    exit_timeout: float = 15.0       # [wall s] after SIGINT
    end_after_recovery_s: float = 0.0  # > 0: end the trial this long after recovering (tests)
    transports: str = "profile"      # the stack's DDS transports: demo.stack_env's (profile | localhost | a FASTDDS_BUILTIN_TRANSPORTS value)
    bridge_params: tuple[str, ...] = ()  # extra bridge parameters, "key:=value"
    seed: int = 0


@dataclass
class Outcome:
    fault: str
    terrain: str
    control: str
    trial: int
    transports: str = ""
    fault_sim_s: float = math.nan        # after the goal was sent
    stop_s: float | None = None          # fault -> first safe stop (state and default targets), by the sim clock it came at
    stop_targets_default: bool | None = None
    stale_to_stop_s: float | None = None  # perception faults, goal control: input stale -> the stop, by the sim clock it came at
    stance_s: float | None = None        # policy killed: fault -> the bridge's default stance (its rule)
    fell: bool = False
    fell_s: float | None = None          # fault -> fall
    recover_s: float | None = None       # fault end -> walking again (only if it stopped)
    reached: bool = False
    reach_s: float | None = None         # goal sent -> reached
    bag_complete: bool | None = None
    bag_missing: dict = field(default_factory=dict)
    clouds_after_fault: float | None = None  # share of the bridge's /lidar/points (best effort) after the fault in the bag
    exits: dict = field(default_factory=dict)  # process -> exit code (None: had to be killed)
    no_hang: bool = True
    relay: dict = field(default_factory=dict)
    error: str = ""


class Watch:
    """What the monitor sees, by stamp [sim s]."""

    def __init__(self, node):
        self.odom: list[tuple[float, np.ndarray, np.ndarray]] = []   # (stamp, position, quat wxyz)
        # (stamp, mode, goal distance, status, arrival [steady s], arrival [sim s: the newest odometry's stamp then])
        self.states: list[tuple[float, int, float, str, float, float]] = []
        self.targets: dict[float, np.ndarray] = {}
        self.joints: list[tuple[float, np.ndarray, np.ndarray]] = []  # (stamp, position, velocity)
        self.scans: list[tuple[float, float]] = []  # foot scans: (stamp, arrival [steady s])
        self.relay_status: dict = {}
        node.create_subscription(Odometry, "/odom", self._odom, RELIABLE)
        node.create_subscription(PolicyState, "/policy/state", self._state, RELIABLE)
        node.create_subscription(JointState, "/joint_targets", self._target, RELIABLE)
        node.create_subscription(JointState, "/joint_states", self._joints, RELIABLE)
        node.create_subscription(FootHeightScan, FOOT_SCAN, lambda m: self.scans.append((to_seconds(m.header.stamp), time.monotonic())),
                                 RELIABLE)
        node.create_subscription(String, "/fault_relay/status", lambda m: setattr(self, "relay_status", json.loads(m.data)), 10)
        self.goal_pub = node.create_publisher(PoseStamped, "/goal_pose", 10)

    def _odom(self, m: Odometry) -> None:
        p, q = m.pose.pose.position, m.pose.pose.orientation
        self.odom.append((to_seconds(m.header.stamp), np.array([p.x, p.y, p.z]), np.array([q.w, q.x, q.y, q.z])))

    def _state(self, m: PolicyState) -> None:
        self.states.append((to_seconds(m.header.stamp), int(m.mode), float(m.goal_distance), m.status, time.monotonic(), self.now))

    def _target(self, m: JointState) -> None:
        try:
            self.targets[round(to_seconds(m.header.stamp), 6)] = R.reorder(np.asarray(m.position), m.name)
        except ValueError:
            pass

    def _joints(self, m: JointState) -> None:
        try:
            self.joints.append((to_seconds(m.header.stamp), R.reorder(np.asarray(m.position), m.name),
                                R.reorder(np.asarray(m.velocity), m.name)))
        except ValueError:
            pass

    @property
    def now(self) -> float:
        return self.odom[-1][0] if self.odom else -1.0


_terrains: dict[str, T.Terrain] = {}


def is_stop_target(target: np.ndarray, t: float, joints: list[tuple[float, np.ndarray, np.ndarray]]) -> bool:
    """The safe stop's target (``commands.stop_target``): damped by the velocities of the joint state
    of its stamp, or the plain default stance (a stop on a late joint state, or on none)."""
    if np.allclose(target, R.DEFAULT_Q):
        return True
    qd = next((v for s, _, v in joints if abs(s - t) < 1e-6), None)
    return qd is not None and bool(np.allclose(target, stop_target(qd, POLICY_STOP_DAMPING)))


def fallen(terrain: T.Terrain, pos: np.ndarray, quat: np.ndarray) -> bool:
    ground = float(terrain.height_at(pos[None, :2])[0])
    up = R.quat_wxyz_to_matrix(quat)[2, 2]  # -projected gravity's z
    return pos[2] - ground < MIN_BASE_HEIGHT or up < math.sqrt(1.0 - MAX_TILT ** 2)


def bag_gaps(bag: pathlib.Path, last: float) -> tuple[dict[str, int], dict[str, set[int]]]:
    """Per-period topics: stamps missing between the first recorded and the bridge's last ``last``
    (a topic absent from the bag counts as -1); and every bridge topic's recorded stamps [periods]."""
    from rosbags.highlevel import AnyReader

    stamps: dict[str, set[int]] = {t: set() for t in ("/clock", "/joint_states", "/odom", "/foot_contacts", "/lidar/points")}
    with AnyReader([bag]) as r:
        conns = [c for c in r.connections if c.topic in stamps]
        for c, _, raw in r.messages(connections=conns):
            m = r.deserialize(raw, c.msgtype)
            s = m.clock if c.topic == "/clock" else m.header.stamp
            stamps[c.topic].add(round((s.sec + s.nanosec * 1e-9) / PERIOD))
    last_k = round(last / PERIOD)
    out = {}
    for topic, ks in stamps.items():
        if topic != "/lidar/points":  # best effort, every 5th period: reported apart
            out[topic] = -1 if not ks else len(set(range(min(ks), last_k + 1)) - ks)
    return out, stamps


def bridge_last_time(log: pathlib.Path) -> float | None:
    found = re.findall(r"stopped at sim time ([0-9.]+) s", log.read_text(errors="replace"))
    return float(found[-1]) if found else None


def free_domain(seed: int | None = None, listen_s: float = 1.0) -> int:
    """A ROS_DOMAIN_ID in 1..100 on which no node is heard for ``listen_s``: another stack on the
    same domain (a parallel test run) mixes its messages in (seen: clouds 38 s from the joint states)."""
    order = np.random.default_rng(os.getpid() if seed is None else seed).permutation(np.arange(1, 101))
    for d in order[:20]:
        ctx = rclpy.Context()
        rclpy.init(context=ctx, domain_id=int(d), signal_handler_options=SignalHandlerOptions.NO)
        node = rclpy.create_node("fault_domain_probe", context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        end, busy = time.monotonic() + listen_s, False
        while time.monotonic() < end and not busy:
            ex.spin_once(timeout_sec=0.05)
            busy = len(node.get_node_names()) > 1
        node.destroy_node()
        ex.shutdown()
        rclpy.try_shutdown(context=ctx)
        if not busy:
            return int(d)
    raise RuntimeError("no free ROS domain among 20 tried")


def run_trial(fault: Fault, trial: int, out: pathlib.Path, opt: Options, domain: int) -> Outcome:
    """One trial: the stack up, a goal, the fault, then every process stopped; never raises for
    what the stack does (it is reported), only for a harness that cannot run."""
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng([opt.seed, trial, sum(map(ord, fault.name))])
    control = "goal" if opt.student else "motion"
    env = demo.stack_env(domain, opt.transports)
    res = Outcome(fault.name, opt.terrain, control, trial, opt.transports)
    remap: tuple[str, ...] = ()
    if fault.kind == "relay":
        remap = tuple(x for t in RELAYED for x in ("-r", f"{t}:=/relay{t}"))
    cmds = demo.stack_commands(out, opt.lowlevel, opt.student, "realtime", opt.terrain, video=False, policy_ros_args=remap,
                               bridge_ros_args=tuple(x for kv in opt.bridge_params for x in ("-p", kv)))
    if fault.kind == "relay":
        cmds = {"relay": [ros2_run_path("anymal_prior_sim", "fault_relay"), "--topics", *RELAYED, "--seed", str(opt.seed + trial)],
                **cmds}
    logs = {name: out / f"{name}.log" for name in cmds}
    procs = {name: demo.start(cmd, logs[name], env) for name, cmd in cmds.items()}
    terrain = _terrains.setdefault(opt.terrain, T.generate(opt.terrain))
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("fault_monitor", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    w = Watch(node)
    relay_cmd = node.create_publisher(String, "/fault_relay/command", 10)
    t_fault = math.nan
    dead: set[str] = set()  # processes the harness killed (not yet restarted)

    def spin(seconds: float = 0.02) -> None:
        if INTERRUPTED.is_set():
            raise RuntimeError("interrupted (Ctrl-C)")
        ex.spin_once(timeout_sec=seconds)
        for name, p in procs.items():
            if name not in dead and name != "record" and p.poll() is not None:
                raise RuntimeError(f"{name} exited by itself ({p.returncode}): see {logs[name]}")

    def wait_for(pred, timeout: float, what: str) -> None:
        end = time.monotonic() + timeout
        while not pred():
            if time.monotonic() > end:
                raise RuntimeError(f"timed out after {timeout:g} s waiting for {what}")
            spin()

    goal = None

    def send_goal() -> None:
        g = PoseStamped()
        g.header.frame_id = "odom"
        g.pose.position.x, g.pose.position.y = float(goal[0]), float(goal[1])
        w.goal_pub.publish(g)

    try:
        wait_for(lambda: w.odom and w.states and w.goal_pub.get_subscription_count() > 0
                 and (fault.kind != "relay" or w.relay_status), 90.0, "the stack (odometry, policy state, goal subscriber)")
        t_up = w.now
        wait_for(lambda: w.now > t_up + 1.0 and w.states[-1][1] == PolicyState.MODE_STANDING, 30.0, "the policy standing")
        pos = w.odom[-1][1]
        goal = (pos[0] + opt.goal_distance, pos[1])
        t_goal = w.now
        send_goal()
        wait_for(lambda: w.states[-1][2] >= 0.0 or w.states[-1][1] == PolicyState.MODE_GOAL_REACHED, 10.0, "the goal taken")
        t_fault = t_goal + float(rng.uniform(*opt.fault_window))
        # the fault
        wait_for(lambda: w.now >= t_fault, 60.0, "the moment of the fault")
        t_fault = w.now
        res.fault_sim_s = t_fault - t_goal
        wall_fault = time.monotonic()
        targets_before = max((t for t in w.targets if t <= t_fault + 1e-9), default=None)
        t_end = None  # sim time the fault ended
        if fault.kind == "kill":
            procs[fault.target].send_signal(signal.SIGKILL)
            procs[fault.target].wait(10)
            dead.add(fault.target)
            wait_for(lambda: time.monotonic() > wall_fault + fault.hold_s, fault.hold_s + 30, "the restart")
            procs[fault.target] = demo.start(cmds[fault.target], out / f"{fault.target}.restarted.log", env)
            logs[fault.target] = out / f"{fault.target}.restarted.log"
            dead.discard(fault.target)
            wall_restart = time.monotonic()
            if fault.target == "policy":  # the new policy knows no goal: send it again until it has it
                last_sent = 0.0
                while not any(s[4] > wall_restart and (s[2] >= 0.0 or s[1] == PolicyState.MODE_GOAL_REACHED) for s in w.states[-5:]):
                    if time.monotonic() > wall_restart + 60:
                        raise RuntimeError("the restarted policy never took the goal")
                    if time.monotonic() - last_sent > 0.5:
                        send_goal()
                        last_sent = time.monotonic()
                    spin()
                t_end = next(s[0] for s in w.states if s[4] > wall_restart)
            else:
                sim_restart = w.now
                try:
                    wait_for(lambda: w.scans and w.scans[-1][0] > t_fault, 60.0, "a foot scan from the restarted perception")
                except RuntimeError as e:  # say what the rest of the stack still did (docs/faults.md: a silent restart)
                    graph = {t: (node.count_publishers(t), node.count_subscribers(t))
                             for t in ("/joint_states", "/odom", "/elevation_map", "/lidar/points", FOOT_SCAN)}
                    raise RuntimeError(f"{e}; meanwhile the odometry went on {w.now - sim_restart:.1f} sim s, and the "
                                       f"monitor saw (publishers, subscribers) {graph}") from None
                t_end = next(s for s, _ in w.scans if s > t_fault)
        elif fault.kind == "freeze":
            os.kill(procs[fault.target].pid, signal.SIGSTOP)
            try:
                wait_for(lambda: time.monotonic() > wall_fault + fault.hold_s, fault.hold_s + 30, "the freeze")
            finally:
                os.kill(procs[fault.target].pid, signal.SIGCONT)
            t_end = w.now
        elif fault.kind == "relay":
            relay_cmd.publish(String(data=json.dumps(fault.relay)))
            dur = fault.relay.get("duration_s", 0.0)
            wait_for(lambda: time.monotonic() > wall_fault + dur, dur + 60, "the end of the relay's fault")
            t_end = w.now
        elif fault.kind == "reset":
            cli = node.create_client(ResetRobot, "/sim/reset")
            res = node_utils.call_resending(cli, ResetRobot.Request(use_spawn=True), spin, 20.0, what="/sim/reset")
            if not res.success:
                raise RuntimeError(f"/sim/reset failed: {res.message}")
            t_end = w.now
        # walk on: until reached, fallen (+1 s), or the timeout
        t_fell = None
        t_recovered = None
        while w.now < t_goal + opt.goal_timeout:
            spin()
            if any(st[1] == PolicyState.MODE_GOAL_REACHED and st[0] > t_fault for st in w.states[-50:]):
                break  # (any of the latest: a stop right after it leaves the goal reached but the mode not)
            if t_fell is None and fallen(terrain, w.odom[-1][1], w.odom[-1][2]):
                t_fell = w.odom[-1][0]
            # a fall ends the trial 1 s on, not before 1 s after the fault's end (its recovery is measured);
            # a trial that ends on recovery (tests) goes on through a fall
            if t_fell is not None and opt.end_after_recovery_s <= 0 and w.now > max(t_fell, t_end) + 1.0:
                break
            if opt.end_after_recovery_s > 0 and t_recovered is None:
                stops = [s for s in w.states if s[0] > t_fault and s[1] in STOPPED_MODES]
                going = [s for s in w.states if s[0] >= max([t_end] + [s[0] for s in stops]) and s[1] in GOING_MODES]
                if stops and going:
                    t_recovered = w.now
            if t_recovered is not None and w.now > t_recovered + opt.end_after_recovery_s:
                break
        spin()
        # what happened
        after = [s for s in w.states if s[0] >= t_fault - 1e-9]
        stop = next((s for s in after if s[1] == PolicyState.MODE_SAFE_STOP), None)
        if stop is not None:
            res.stop_s = max(stop[0], stop[5]) - t_fault  # when it came (a stop answers an older state when inputs are late)
            tgt = w.targets.get(round(stop[0], 6))
            res.stop_targets_default = None if tgt is None else is_stop_target(tgt, stop[0], w.joints)
            before = [s for s, arrived in w.scans if arrived < stop[4]]
            if fault.target == "perception" and before and opt.student:  # the newest scan there was, gone stale
                res.stale_to_stop_s = res.stop_s + t_fault - (max(before) + POLICY_MAX_AGE)
        if fault.name == "policy_kill" and targets_before is not None:
            res.stance_s = targets_before + COMMAND_TIMEOUT - t_fault  # the bridge's rule (it does not publish its target)
        stops = [s for s in after if s[1] in STOPPED_MODES]
        if stops or fault.name == "policy_kill":
            since = max([t_end] + [s[0] for s in stops])
            back = next((s for s in w.states if s[0] >= since - 1e-9 and s[1] in GOING_MODES), None)
            res.recover_s = None if back is None else max(0.0, back[0] - t_end)
        falls = [o for o in w.odom if o[0] >= t_goal and fallen(terrain, o[1], o[2])]
        res.fell = bool(falls)
        res.fell_s = falls[0][0] - t_fault if falls else None
        reached = next((s for s in w.states if s[0] > t_goal and s[1] == PolicyState.MODE_GOAL_REACHED), None)
        res.reached = reached is not None
        res.reach_s = reached[0] - t_goal if reached else None
        res.relay = {t: v["total"] for t, v in w.relay_status.items()} if w.relay_status else {}
    except RuntimeError as e:
        res.error = str(e)
    finally:
        node.destroy_node()
        ex.shutdown()
        rclpy.try_shutdown(context=ctx)
        for name in ("policy", "perception", "relay", "bridge"):
            if name in procs:
                p = procs[name]
                if p.poll() is None:
                    os.kill(p.pid, signal.SIGCONT)  # in case a freeze was cut short
                rc = demo.stop(p, opt.exit_timeout)
                res.exits[name] = rc
        try:
            res.exits["record"] = procs["record"].wait(30)
        except subprocess.TimeoutExpired:
            res.exits["record"] = demo.stop(procs["record"], opt.exit_timeout)
        res.no_hang = all(rc is not None for rc in res.exits.values())
    last = bridge_last_time(logs["bridge"])
    if (out / "bag" / "metadata.yaml").is_file() and last is not None:
        res.bag_missing, stamps = bag_gaps(out / "bag", last)
        res.bag_complete = all(v == 0 for v in res.bag_missing.values())
        if not math.isnan(res.fault_sim_s):
            k0, k1 = round(t_fault / PERIOD), round(last / PERIOD)
            expected = [k for k in range(k0 + 1, k1 + 1) if k % 5 == 0]  # the bridge's clouds: 10 Hz
            res.clouds_after_fault = len(set(expected) & stamps["/lidar/points"]) / max(1, len(expected))
    return res


def _fmt(v, unit: str = "") -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else f"{v:.2f}{unit}"
    return str(v)


COLUMNS = [("fault", "fault"), ("terrain", "terrain"), ("control", "control"), ("transports", "DDS"), ("trial", "#"), ("fault_sim_s", "at [s]"),
           ("stop_s", "stop [s]"), ("stale_to_stop_s", "stale->stop [s]"), ("stance_s", "stance [s]"), ("fell", "fell"), ("fell_s", "fell@ [s]"),
           ("recover_s", "recover [s]"), ("reached", "goal"), ("reach_s", "goal [s]"), ("bag_complete", "bag complete"), ("clouds_after_fault", "clouds in bag"),
           ("no_hang", "clean exit"), ("error", "error")]


def table(rows: list[Outcome]) -> str:
    """A Markdown table of the outcomes."""
    head = "| " + " | ".join(h for _, h in COLUMNS) + " |"
    sep = "|" + "|".join("---" for _ in COLUMNS) + "|"
    lines = [head, sep]
    for r in rows:
        d = asdict(r)
        lines.append("| " + " | ".join(_fmt(d[k]) for k, _ in COLUMNS) + " |")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--faults", nargs="+", default=["all"], help=f"of {', '.join(FAULTS)}; 'all'")
    ap.add_argument("--trials", type=int, default=2, help="per fault and terrain")
    ap.add_argument("--terrains", nargs="+", default=["slope_down"])
    ap.add_argument("--student", default="", help="a student export: goal control (default: motion control)")
    ap.add_argument("--lowlevel", default=str(SHIPPED))
    ap.add_argument("--goal-timeout", type=float, default=40.0, help="[sim s] per trial after the goal")
    ap.add_argument("--out", default=str(ROOT / "outputs" / "faults"))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--transports", default="profile",
                    help="the stack's DDS transports: profile (default, as make demo: the shipped Fast DDS profile), localhost "
                         "(ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST: rmw_fastrtps's own, a 512 KiB shared-memory segment), "
                         "or a FASTDDS_BUILTIN_TRANSPORTS value (UDPv4, DEFAULT, LARGE_DATA, ...)")
    ap.add_argument("--bridge-param", action="append", default=[], metavar="KEY:=VALUE",
                    help="an extra bridge parameter (repeatable), e.g. lidar_azimuth_resolution_deg:=2.0")
    args = ap.parse_args()
    names = list(FAULTS) if args.faults == ["all"] else args.faults
    unknown = [n for n in names if n not in FAULTS]
    if unknown:
        ap.error(f"unknown faults {unknown}; known: {', '.join(FAULTS)}")
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    signal.signal(signal.SIGINT, lambda *_: INTERRUPTED.set())
    rows: list[Outcome] = []
    jsonl = (out / "trials.jsonl").open("w")
    for terrain in args.terrains:
        for name in names:
            for trial in range(args.trials):
                if INTERRUPTED.is_set():
                    break
                opt = Options(terrain=terrain, student=args.student, lowlevel=args.lowlevel, goal_timeout=args.goal_timeout,
                              seed=args.seed, transports=args.transports, bridge_params=tuple(args.bridge_param))
                t0 = time.monotonic()
                r = run_trial(FAULTS[name], trial, out / f"{terrain}_{name}_{trial}", opt, domain=free_domain())
                rows.append(r)
                jsonl.write(json.dumps(asdict(r)) + "\n")
                jsonl.flush()
                print(f"[faults] {name} on {terrain} #{trial} ({time.monotonic() - t0:.0f} s wall): "
                      + json.dumps({c: asdict(r)[c] for c, _ in COLUMNS[5:]}), flush=True)
    jsonl.close()
    print(table(rows))
    cmd = "python tests/benchmarks/fault_harness.py " + " ".join(sys.argv[1:])
    (out / "summary.json").write_text(json.dumps({"command": cmd, "faults": {n: FAULTS[n].what for n in names},
                                                  "trials": [asdict(r) for r in rows]}, indent=1))
    (out / "table.md").write_text(table(rows) + "\n")
    return 1 if any(r.error for r in rows) else 0


if __name__ == "__main__":
    sys.exit(main())
