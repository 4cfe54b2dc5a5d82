"""Goal reaching through the running nodes: the paper's table on the deployed path.

  python scripts/eval_deployed.py --student training/artifacts/student_wip --trials 4 --out outputs/eval_deployed/student
  python scripts/eval_deployed.py --trials 4 --out outputs/eval_deployed/motion        # motion control (no student)
  python scripts/eval_deployed.py --student DIR --training-metrics DIR/eval/metrics.json --out OUT

The bridge (lock-step: the world advances one period per answer of the policy, so a run does not
depend on the machine's load), perception and the policy run as three processes, their command
lines ``scripts/demo.py``'s ``stack_commands``: the policy in goal control with ``--student``, else
in motion control. Per terrain type the bridge builds the held-out tile (``/sim/set_terrain``: name,
difficulty, terrain seed, tile size and obstacle count); per trial a fresh policy process comes up
(no state carried from the trial before), the bridge puts the robot at the trial's start
(``/sim/reset``), and once the policy stands on a map of the new pose the goal goes out on
``/goal_pose``. The trial runs
``--seconds`` of simulated time from the first policy state that holds the goal.

The protocol is ``python -m anymal_prior_training.eval_highlevel``'s, imported, not restated: its
defaults (difficulty, terrain seed, tile size, goal distance, seconds, radius), its terrain types
and the paper's table (``eval_highlevel.PAPER``); the starts, headings and goals are the ones its
training environment draws for the same trial count and seed (the same trials both ways), the
terrain that environment's geometry (``highlevel_env.terrain_params``), and the fall rule its
config's (base below ``min_base_height`` above the terrain, tilt beyond ``max_tilt``, or base
contact, read from the bridge's ``/sim/body_contacts``). Success: not fallen and within the radius
at the end. Beside each row: the training environment's evaluation of the same export (``--student``
with ``checkpoint.pt``: ``eval_highlevel --student`` is run on it; or ``--training-metrics``) and
the paper's. Writes ``metrics.json`` (rows and every trial) and ``table.md`` to ``--out``.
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
from dataclasses import asdict, dataclass

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))

from anymal_prior_sim import node_utils  # noqa: E402
from anymal_prior_sim import robot as R  # noqa: E402

PERIOD = R.Timing().control_dt


def protocol_defaults() -> dict:
    """eval_highlevel's protocol: the one owner of its numbers."""
    from anymal_prior_training.eval_highlevel import DEFAULTS, TERRAINS

    return dict(DEFAULTS, terrains=list(TERRAINS))


@dataclass(frozen=True)
class Trial:
    terrain: str
    index: int
    start_xy: tuple[float, float]
    yaw: float
    goal_xy: tuple[float, float]


@dataclass(frozen=True)
class FallRule:
    """The training environment's termination (``HighLevelEnv.step``): base less than
    ``min_base_height`` above the terrain under it, |g_xy| > ``max_tilt`` (or upside down), or the
    base's touch sensor in contact."""

    min_base_height: float
    max_tilt: float

    def causes(self, terrain, position: np.ndarray, quat_wxyz: np.ndarray) -> list[str]:
        """Why a pose [3] + orientation [4] counts as fallen ([] if it does not): 'low', 'tilt'."""
        from anymal_prior_training.envs.highlevel_env import fall_causes

        gravity = -R.quat_wxyz_to_matrix(quat_wxyz)[2, :]  # R^T (0, 0, -1)
        low, tilt = fall_causes(position[2] - float(terrain.height_at(np.asarray(position[:2]))), gravity,
                                self.min_base_height, self.max_tilt)
        return [c for c, on in (("low", low), ("tilt", tilt)) if on]


@dataclass
class TrialSet:
    """The trials of one terrain type as eval_highlevel's environment draws them, and what the
    bridge needs to build the same tile."""

    trials: list[Trial]
    terrain: object            # anymal_prior_sim.terrain.Terrain, the tile the trials run on
    tile_size: float
    obstacle_count: tuple[int, int]
    fall: FallRule


def training_trials(terrain: str, trials: int, difficulty: float, terrain_seed: int, tile_size: float,
                    distance: float, seconds: float, radius: float, seed: int = 0) -> TrialSet:
    """Build eval_highlevel's student environment exactly as its ``evaluate`` does (its protocol,
    ``trials`` robots, ``seed``) and read the starts, headings and goals it drew, its tile and its
    fall rule; the evaluation itself does not run."""
    from anymal_prior_training import config as cfgmod
    from anymal_prior_training import eval_highlevel as E

    env, cfg = E.protocol_env(cfgmod.CONFIG_DIR / "student.yaml", trials,
                              E.protocol(terrain, difficulty, terrain_seed, tile_size, distance, seconds), seed, student=True)
    e = cfg["teacher"]["env"]
    q = env.state["qpos"]
    yaw = R.yaw_from_quat_wxyz(q[:, 3:7])
    out = [Trial(terrain, i, (float(q[i, 0]), float(q[i, 1])), float(yaw[i]), (float(env.goal[i, 0]), float(env.goal[i, 1])))
           for i in range(trials)]
    tp = env.terrain_params
    return TrialSet(out, env.terrain, float(tp.tile_size), tuple(int(c) for c in tp.obstacle_count),
                    FallRule(float(e["min_base_height"]), float(e["max_tilt"])))


def judge(trial: Trial, t0: float, seconds: float, radius: float, rule: FallRule, terrain,
          odom: list[tuple[float, np.ndarray, np.ndarray]], contacts: list[tuple[float, bool]]) -> dict:
    """A trial's outcome from the odometry (stamp, position, quaternion wxyz) and base contacts
    (stamp, in contact) stamped in (t0, t0 + seconds]: fell (first cause and time), reached (not
    fallen, within ``radius`` at the end), time to first come within ``radius``, final distance,
    path walked (10 Hz samples) and the simulated time covered."""
    end = t0 + seconds + 1e-6
    samples = [(t, p, q) for t, p, q in odom if t0 < t <= end]
    fall_t, cause = math.inf, ""
    for t, p, q in samples:
        c = rule.causes(terrain, p, q)
        if c:
            fall_t, cause = t, c[0]
            break
    touch = [t for t, c in contacts if t0 < t <= end and c]
    if touch and touch[0] < fall_t:
        fall_t, cause = touch[0], "base_contact"
    alive = [s for s in samples if s[0] < fall_t]
    goal = np.array(trial.goal_xy)
    dist = [float(np.linalg.norm(goal - p[:2])) for _, p, _ in alive]
    first = next((t - t0 for (t, _, _), d in zip(alive, dist) if d < radius), None)
    xy = np.array([p[:2] for _, p, _ in alive[::5]]).reshape(-1, 2)
    fell = math.isfinite(fall_t)
    final = dist[-1] if dist else float(np.linalg.norm(goal - np.array(trial.start_xy)))
    covered = (fall_t - t0) if fell else (samples[-1][0] - t0) if samples else 0.0
    return {"fell": fell, "fall_cause": cause, "fall_time_s": (fall_t - t0) if fell else None,
            "reached": (not fell) and bool(dist) and covered >= seconds - PERIOD / 2 and final < radius,
            "final_distance_m": final, "time_to_goal_s": first,
            "path_m": float(np.linalg.norm(np.diff(xy, axis=0), axis=1).sum()) if len(xy) > 1 else 0.0,
            "simulated_s": covered}


def summarise(terrain: str, difficulty: float, outcomes: list[dict]) -> dict:
    mean = lambda v: float(np.mean(v)) if len(v) else None  # noqa: E731
    ok = [o for o in outcomes if o["reached"]]
    return {"terrain": terrain, "difficulty": difficulty, "trials": len(outcomes), "success": len(ok),
            "falls": sum(o["fell"] for o in outcomes),
            "fall_causes": {c: sum(o["fall_cause"] == c for o in outcomes) for c in ("low", "tilt", "base_contact")},
            "time_to_goal_s": mean([o["time_to_goal_s"] for o in ok]),
            "final_distance_m": mean([o["final_distance_m"] for o in outcomes if not o["fell"]]),
            "completed": sum(o["completed"] for o in outcomes)}


def table(rows: list[dict], training: dict[str, dict], paper: dict[str, int]) -> str:
    head = ("| terrain | deployed: success | falls | time to goal [s] | final distance [m] | training env: success | falls "
            "| paper (student, of 100) |\n| --- | --- | --- | --- | --- | --- | --- | --- |\n")
    fmt = lambda v, f: "-" if v is None else format(v, f)  # noqa: E731
    frac = lambda rs: f"{sum(t['success'] for t in rs)}/{sum(t['trials'] for t in rs)}" if rs else "-"  # noqa: E731
    falls = lambda rs: str(sum(t["falls"] for t in rs)) if rs else "-"  # noqa: E731
    lines = []
    for r in rows:
        t = [training[r["terrain"]]] if r["terrain"] in training else []
        lines.append(f"| {r['terrain']} | {r['success']}/{r['trials']} | {r['falls']} | {fmt(r['time_to_goal_s'], '.1f')} | "
                     f"{fmt(r['final_distance_m'], '.2f')} | {frac(t)} | {falls(t)} | {paper.get(r['terrain'], '-')} |")
    tot = lambda key: sum(r[key] for r in rows)  # noqa: E731
    tt = [training[r["terrain"]] for r in rows if r["terrain"] in training]
    lines.append(f"| total | {tot('success')}/{tot('trials')} | {tot('falls')} | | | {frac(tt)} | {falls(tt)} | |")
    return head + "\n".join(lines) + "\n"


# --- the running nodes --------------------------------------------------------------------------
class Stack:
    """Bridge and perception for the whole run, a policy process per trial; a monitor node that
    calls the bridge's services, sends goals and collects what the trial is judged on."""

    def __init__(self, args, out: pathlib.Path, first_terrain: str):
        import rclpy
        from anymal_prior_msgs.msg import BodyContacts, ElevationMap, PolicyState
        from anymal_prior_msgs.srv import ResetRobot, SetTerrain
        from demo import stack_commands, start
        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import Odometry
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        from anymal_prior_sim.ros_msgs import to_seconds

        self.rclpy, self.PoseStamped, self.ResetRobot, self.SetTerrain = rclpy, PoseStamped, ResetRobot, SetTerrain
        self.args, self.out, self.logs = args, out, out / "logs"
        self.logs.mkdir(parents=True, exist_ok=True)
        self.env = dict(os.environ, ROS_DOMAIN_ID=str(args.domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        cmds = stack_commands(out, args.lowlevel, args.student, mode="lockstep", terrain=first_terrain, video=False)
        cmds["bridge"] += ["-p", f"difficulty:={args.difficulty}", "-p", f"seed:={args.terrain_seed}"]
        self.policy_cmd, self.start = cmds["policy"], start
        self.policy: subprocess.Popen | None = None
        from rclpy.signals import SignalHandlerOptions

        # Ctrl-C is a KeyboardInterrupt here (not rclpy's context shutdown), so close() still stops the nodes
        rclpy.init(domain_id=args.domain_id, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("eval_deployed")
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        stamp = lambda m: to_seconds(m.header.stamp)  # noqa: E731
        self.odom: list[tuple[float, np.ndarray, np.ndarray]] = []
        self.contacts: list[tuple[float, bool]] = []
        self.states: list[tuple[float, int, float, int, str]] = []  # stamp, mode, goal distance, command count, status
        self.map_stamp = -math.inf

        def on_odom(m):
            p, q = m.pose.pose.position, m.pose.pose.orientation
            self.odom.append((stamp(m), np.array([p.x, p.y, p.z]), np.array([q.w, q.x, q.y, q.z])))

        def on_contacts(m):
            self.contacts.append((stamp(m), bool(m.in_contact[list(m.body_names).index("base")])))

        self.node.create_subscription(Odometry, "/odom", on_odom, qos)
        self.node.create_subscription(BodyContacts, "/sim/body_contacts", on_contacts, qos)
        self.node.create_subscription(PolicyState, "/policy/state", lambda m: self.states.append(
            (stamp(m), int(m.mode), float(m.goal_distance), int(m.command_count), m.status)), qos)
        self.node.create_subscription(ElevationMap, "/elevation_map", lambda m: setattr(
            self, "map_stamp", max(self.map_stamp, stamp(m))), QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
        self.goal_pub = self.node.create_publisher(PoseStamped, "/goal_pose", qos)
        self.reset_client = self.node.create_client(ResetRobot, "/sim/reset")
        self.terrain_client = self.node.create_client(SetTerrain, "/sim/set_terrain")
        self.baseline = 1  # subscribers of /joint_states without a policy node: perception
        self.procs = {k: start(cmds[k], self.logs / f"{k}.log", self.env) for k in ("bridge", "perception")}

    def check(self) -> None:
        for name, p in [*self.procs.items(), ("policy", self.policy)]:
            if p is not None and p.poll() is not None:
                raise RuntimeError(f"{name} exited ({p.returncode}): see {self.logs}")

    def spin(self) -> None:
        """Callbacks for a moment, once every process is known to be alive."""
        self.check()
        self.rclpy.spin_once(self.node, timeout_sec=0.02)

    def spin_until(self, predicate, timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                self.check()
                raise RuntimeError(f"timed out after {timeout:g} s waiting for {what}")
            self.spin()

    def call(self, client, request, what: str, resend_s: float = 3.0):
        res = node_utils.call_resending(client, request, self.spin, self.args.discovery_timeout + 60.0, resend_s, what)
        if not res.success:
            raise RuntimeError(f"{what} refused: {res.message}")
        return res

    def set_terrain(self, name: str, ts: TrialSet) -> str:
        req = self.SetTerrain.Request(name=name, difficulty=float(self.args.difficulty), seed=int(self.args.terrain_seed),
                                      tile_size=ts.tile_size, obstacle_count=list(ts.obstacle_count))
        return self.call(self.terrain_client, req, "/sim/set_terrain", resend_s=10.0).message  # (a rebuild takes seconds)

    def run_trial(self, trial: Trial, ts: TrialSet, log_name: str) -> dict:
        a = self.args
        wall0 = time.monotonic()
        # the node first, then the reset: the goal goes out as soon as it stands on the new pose's map,
        # not after the seconds (of simulated standing, in lock-step) its discovery by this monitor takes
        self.policy = self.start(self.policy_cmd, self.logs / f"{log_name}.log", self.env)
        self.spin_until(lambda: self.goal_pub.get_subscription_count() > 0, a.discovery_timeout, "the policy node")
        reset = self.ResetRobot.Request(use_spawn=False, x=trial.start_xy[0], y=trial.start_xy[1], yaw=trial.yaw)
        self.call(self.reset_client, reset, "/sim/reset")
        at_start = lambda: bool(self.odom) and np.linalg.norm(self.odom[-1][1][:2] - trial.start_xy) < 0.02 and abs(  # noqa: E731
            (R.yaw_from_quat_wxyz(self.odom[-1][2]) - trial.yaw + math.pi) % (2 * math.pi) - math.pi) < 0.01
        self.spin_until(at_start, 30.0, "the odometry of the reset")
        t_reset = self.odom[-1][0]
        new = lambda: [s for s in self.states if s[0] > t_reset]  # noqa: E731
        # The lock-step bridge gives a new controller the current state when its subscriber count rises;
        # had it not yet seen the last node's go, the count did not rise and nothing moves: a reset
        # to the same pose publishes the state again.
        for _ in range(3):
            self._wait_quietly(lambda: bool(new()), 10.0)
            if new():
                break
            self.call(self.reset_client, reset, "/sim/reset")
        # the policy standing on a map and a cloud of the new pose (both every 5th period)
        self.spin_until(lambda: self.map_stamp > t_reset and any(s[0] > self.map_stamp + PERIOD / 2 for s in new()),
                        a.discovery_timeout, "the policy node standing after the reset")
        g = self.PoseStamped()
        g.header.frame_id = "odom"
        g.pose.position.x, g.pose.position.y = trial.goal_xy
        held = lambda: next((s for s in new() if s[2] >= 0), None)  # noqa: E731
        sent = 0
        while not any(s[3] > 0 for s in new()):  # the node counts every goal it receives (command_count)
            if sent == 3:
                raise RuntimeError(f"the policy node received none of {sent} goals in {3 * 10} s")
            self.goal_pub.publish(g)  # a goal lost in discovery goes out again
            sent += 1
            self._wait_quietly(lambda: any(s[3] > 0 for s in new()), 10.0)
        self.spin_until(lambda: held() is not None, a.discovery_timeout, "the policy node to hold the goal")
        goal_state = held()
        t0 = goal_state[0]
        wall_limit = a.wall_factor * a.seconds + 60.0

        def fell_or_done() -> bool:
            if self.odom[-1][0] >= t0 + a.seconds - 1e-6:
                return True
            t, p, q = self.odom[-1]
            return bool(ts.fall.causes(ts.terrain, p, q)) or any(c and s > t0 for s, c in self.contacts[-5:])

        self.spin_until(fell_or_done, wall_limit, f"{a.seconds:g} s of simulated time of {trial.terrain} trial {trial.index}")
        t_last = min(self.odom[-1][0], t0 + a.seconds)
        self.spin_until(lambda: bool(self.contacts) and self.contacts[-1][0] >= t_last - 1e-9, 10.0, "the body contacts")
        self.stop_policy()
        res = judge(trial, t0, a.seconds, a.radius, ts.fall, ts.terrain, self.odom, self.contacts)
        states = [s for s in self.states if t0 <= s[0] <= t0 + a.seconds + 1e-6]
        window = lambda xs: sum(1 for x in xs if t0 < x[0] <= t0 + res["simulated_s"] + 1e-6)  # noqa: E731
        res.update(asdict(trial), goal_received=True, goal_sent=sent, t_goal_s=t0, standing_s=t0 - t_reset,
                   command_count=goal_state[3], odom_samples=window(self.odom), contact_samples=window(self.contacts),
                   policy_states=len(states), modes=sorted({s[1] for s in states}),
                   last_status=states[-1][4] if states else "", wall_s=time.monotonic() - wall0,
                   completed=res["fell"] or res["simulated_s"] >= a.seconds - PERIOD / 2)
        self.odom, self.contacts, self.states = self.odom[-1:], self.contacts[-1:], []
        return res

    def _wait_quietly(self, predicate, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while not predicate() and time.monotonic() < deadline:
            self.check()
            self.rclpy.spin_once(self.node, timeout_sec=0.02)

    def stop_policy(self) -> None:
        from demo import stop

        if self.policy is not None:
            stop(self.policy)
            self.policy = None
        # its subscriptions gone (the goal's and the bridge's inputs), so that the next trial waits
        # for the next node's and the bridge sees a new controller come
        self._wait_quietly(lambda: self.goal_pub.get_subscription_count() == 0 and
                           self.node.count_subscribers("/joint_states") <= self.baseline, 10.0)

    def close(self) -> None:
        from demo import stop

        try:
            self.stop_policy()
            self.node.destroy_node()
            self.rclpy.try_shutdown()
        finally:
            for name in ("perception", "bridge"):
                stop(self.procs[name])


def training_rows(args, out: pathlib.Path) -> tuple[dict[str, dict], str]:
    """The training environment's evaluation of the same export: --training-metrics, or
    eval_highlevel --student run on <student>/checkpoint.pt with this protocol; ({} , why) if none."""
    path = pathlib.Path(args.training_metrics) if args.training_metrics else None
    if path is None:
        ckpt = pathlib.Path(args.student) / "checkpoint.pt" if args.student else None
        if args.no_training_eval or ckpt is None or not ckpt.is_file():
            return {}, "not run (motion control, --no-training-eval, or no checkpoint.pt beside the export)"
        from anymal_prior_training import eval_highlevel as E

        E.main(["--student", "--checkpoint", str(ckpt), "--out", str(out / "training_env"), "--terrains", *args.terrains,
                "--difficulty", str(args.difficulty), "--terrain-seed", str(args.terrain_seed), "--tile-size", str(args.tile_size),
                "--trials", str(args.trials), "--distance", str(args.distance), "--seconds", str(args.seconds),
                "--radius", str(args.radius), "--threads", str(args.threads)])
        path = out / "training_env" / "metrics.json"
    data = json.loads(path.read_text())
    theirs = data.get("protocol", {})
    ours = {k: getattr(args, k) for k in ("trials", "distance", "seconds", "radius", "terrain_seed", "tile_size")}
    ours["difficulty"] = [args.difficulty]
    differ = sorted(k for k, v in ours.items() if theirs.get(k, v) != v or k not in theirs)
    if differ:  # an evaluation under other conditions is still shown, named as such
        what = ", ".join(f"{k} {theirs.get(k, 'unset')}" for k in differ)
        print(f"[eval_deployed] {path}: another protocol ({what})", flush=True)
    rows = {r["terrain"]: r for r in data["terrains"] if r.get("difficulty", args.difficulty) == args.difficulty}
    return rows, str(path) + (f" (differs in {', '.join(differ)})" if differ else "")


def main(argv: list[str] | None = None) -> int:
    from anymal_prior_training import eval_highlevel as E

    d = protocol_defaults()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--student", default="", help="student export (goal control); '' = motion control")
    ap.add_argument("--lowlevel", default=str(ROOT / "training" / "artifacts" / "lowlevel"))
    ap.add_argument("--out", default=str(ROOT / "outputs" / "eval_deployed"))
    ap.add_argument("--terrains", nargs="+", default=list(E.TERRAINS), choices=E.TERRAINS)
    ap.add_argument("--trials", type=int, default=d["trials"], help="per terrain type")
    ap.add_argument("--difficulty", type=float, default=d["difficulty"])
    ap.add_argument("--terrain-seed", type=int, default=d["terrain_seed"])
    ap.add_argument("--tile-size", type=float, default=d["tile_size"])
    ap.add_argument("--distance", type=float, default=d["distance"])
    ap.add_argument("--seconds", type=float, default=d["seconds"], help="[s] simulated, per trial")
    ap.add_argument("--radius", type=float, default=d["radius"])
    ap.add_argument("--seed", type=int, default=0, help="the training environment's seed that draws the trials")
    ap.add_argument("--training-metrics", default="", help="eval_highlevel metrics.json of the same export")
    ap.add_argument("--no-training-eval", action="store_true", help="do not run eval_highlevel --student on the export")
    ap.add_argument("--threads", type=int, default=1, help="torch threads of the training-environment parts")
    ap.add_argument("--domain-id", type=int, default=1 + os.getpid() % 100)
    ap.add_argument("--discovery-timeout", type=float, default=60.0, help="[s wall] for a process to come up")
    ap.add_argument("--wall-factor", type=float, default=30.0, help="a trial may take this many times --seconds of wall time (+60 s)")
    args = ap.parse_args(argv)
    for key, ok in (("trials", args.trials >= 1), ("seconds", args.seconds > 0), ("radius", args.radius > 0),
                    ("distance", args.distance > 0), ("difficulty", 0.0 <= args.difficulty <= 1.0),
                    ("domain-id", 0 <= args.domain_id <= 101), ("wall-factor", args.wall_factor > 0)):
        if not ok:
            ap.error(f"--{key}: out of range ({getattr(args, key.replace('-', '_'))!r})")
    if args.student and not (pathlib.Path(args.student) / "manifest.json").is_file():
        ap.error(f"--student: expected an export folder with manifest.json, got {args.student!r}")
    import torch

    torch.set_num_threads(args.threads)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    control = "goal" if args.student else "motion"
    print(f"[eval_deployed] {control} control{' with ' + args.student if args.student else ''}: {args.trials} trials x "
          f"{len(args.terrains)} terrain types, difficulty {args.difficulty:g}, terrain seed {args.terrain_seed}, "
          f"{args.tile_size:g} m tiles, goals {args.distance:g} m away, {args.seconds:g} s, radius {args.radius:g} m", flush=True)
    trials, rows, error = [], [], ""
    stack = Stack(args, out, args.terrains[0])
    try:
        for name in args.terrains:
            ts = training_trials(name, args.trials, args.difficulty, args.terrain_seed, args.tile_size, args.distance,
                                 args.seconds, args.radius, args.seed)
            print(f"[eval_deployed] {stack.set_terrain(name, ts)}", flush=True)
            outcomes = []
            for trial in ts.trials:
                o = stack.run_trial(trial, ts, f"policy_{name}_{trial.index}")
                outcomes.append(o)
                print(f"[eval_deployed] {name} {trial.index}: {'REACHED' if o['reached'] else 'fell (' + o['fall_cause'] + ')' if o['fell'] else 'not reached'}"
                      f", {o['final_distance_m']:.2f} m from the goal after {o['simulated_s']:.1f} s ({o['wall_s']:.0f} s wall)", flush=True)
            trials += outcomes
            rows.append(summarise(name, args.difficulty, outcomes))
    except (RuntimeError, KeyboardInterrupt) as e:
        error = str(e) or type(e).__name__
        print(f"[eval_deployed] FAILED: {error}", flush=True)
    finally:
        stack.close()
    training, source = training_rows(args, out) if rows and not error else ({}, "not run")
    text = table(rows, training, E.PAPER)
    meta = {"command": " ".join(["python", "scripts/eval_deployed.py", *(argv if argv is not None else sys.argv[1:])]),
            "control": control, "student": args.student, "lowlevel": args.lowlevel, "protocol": vars(args),
            "fall_rule": asdict(ts.fall) if rows else None, "training_env": source, "error": error,
            "terrains": rows, "training_env_terrains": list(training.values()), "paper": E.PAPER, "trials": trials}
    (out / "metrics.json").write_text(json.dumps(meta, indent=1))
    (out / "table.md").write_text(text)
    print(f"\n[eval_deployed] {control} control, difficulty {args.difficulty:g}; training env: {source}\n{text}", flush=True)
    return 1 if error else 0


if __name__ == "__main__":
    sys.exit(main())
