"""The policy node's core, without ROS: input checks, goals, the state machine, one tick.

States (``PolicyState`` modes):
  WAITING_FOR_INPUTS  nothing valid received yet: the default stance is held
  STANDING            inputs valid, nothing to do: the prior plays its quiet-stance motion
  WALKING             toward a goal, or following a motion command
  GOAL_REACHED        within ``reach_distance`` for ``reach_dwell_s``: standing until a new goal
  SAFE_STOP           an input is stale (older than ``max_age_s``), invalid or non-finite: the
                      safe stop's target (``commands.stop_target``: the default stance, damped by
                      ``stop_damping`` from the tick's joint velocities when they are on time) is
                      held by the PD, the student's belief is reset; valid inputs bring it back on
                      the next tick
Two ways to act: ``goal`` (the student's latent command and residuals on the prior) and ``motion``
(the prior alone: a named library motion, ``/cmd_vel`` mapped to the nearest library motion, or a
goal steered by choosing motions from the goal's bearing and distance).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np

from anymal_prior_sim import robot as R
from anymal_prior_sim.commands import stop_target

from .latent import LatentParams
from .runtime import LowLevel, MotionCommander, Proprio, Student


class Mode(enum.IntEnum):
    WAITING_FOR_INPUTS = 0
    STANDING = 1
    WALKING = 2
    GOAL_REACHED = 3
    SAFE_STOP = 4


@dataclass(frozen=True)
class CoreParams:
    control: str = "motion"          # goal | motion
    max_age_s: float = 0.2           # inputs older than this (vs the joint state) -> safe stop
    max_latency_s: float = 0.0       # a joint state older than this vs the clock when ticked -> safe stop; 0: off
    reach_distance: float = 0.3      # [m]
    reach_dwell_s: float = 0.5       # [s] within reach_distance this long -> goal reached
    max_goal_distance: float = 20.0  # [m] farther goals are refused
    velocity_command: float = 1.0    # [m/s] v_cmd for the student
    cmd_vel_timeout_s: float = 0.5   # [s] a /cmd_vel this old no longer counts (robot stands)
    goal_turn_gain: float = 1.5      # motion mode's goal steering: yaw rate per rad of bearing
    goal_speed_gain: float = 0.6     # motion mode's goal steering: forward speed per m of distance
    goal_max_speed: float = 0.6      # motion mode's goal steering: forward speed at most [m/s]
    goal_turn_speed: float = 0.0     # motion mode's goal steering: forward speed while turning [m/s]; 0 turns in place
    stop_damping: float = 0.0        # [N m s/rad] joint damping of the safe stop's target (commands.stop_target)


@dataclass
class Odom:
    stamp: float
    position: np.ndarray     # [3] odom frame
    quat_wxyz: np.ndarray    # [4]
    lin_vel: np.ndarray      # [3] base frame
    ang_vel: np.ndarray      # [3] base frame


@dataclass
class Joints:
    stamp: float
    position: np.ndarray     # [12] JOINT_NAMES order
    velocity: np.ndarray     # [12]


@dataclass
class Extero:
    stamp: float
    values: np.ndarray       # foot scan heights [208] or sparse ranges [288]
    valid: bool = True
    status: str = "ok"


@dataclass
class TickResult:
    q_target: np.ndarray
    mode: Mode
    status: str
    latent_command: np.ndarray = field(default_factory=lambda: np.zeros(0))
    residual: np.ndarray = field(default_factory=lambda: np.zeros(R.NUM_JOINTS))
    goal_distance: float = -1.0  # no goal (PolicyState: nothing published is NaN)
    motion: str = ""


def goal_in_base(goal_xy: np.ndarray, odom: Odom) -> np.ndarray:
    """Goal in the yaw-aligned base frame [2]."""
    yaw = float(R.yaw_from_quat_wxyz(odom.quat_wxyz))
    d = np.asarray(goal_xy, dtype=np.float64) - odom.position[:2]
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])


def goal_twist(goal_b: np.ndarray, p: CoreParams) -> np.ndarray:
    """Motion control's body twist (vx, vy, yaw rate) [..., 3] toward goals [..., 2] in the
    yaw-aligned base frame: turn toward the bearing, walk on at a speed that falls with the distance;
    a wide bearing turns in place (or on an arc at ``goal_turn_speed``, for a prior that turns better
    walking than standing). The training environment's goal-steered nominal runs the same rule."""
    goal_b = np.asarray(goal_b, dtype=np.float64)
    bearing, dist = np.arctan2(goal_b[..., 1], goal_b[..., 0]), np.hypot(goal_b[..., 0], goal_b[..., 1])
    wz = np.clip(p.goal_turn_gain * bearing, -1.0, 1.0)
    vx = np.where(np.abs(bearing) > 0.6, p.goal_turn_speed,
                  np.clip(p.goal_speed_gain * dist, 0.0, p.goal_max_speed) * np.cos(bearing))
    return np.stack([vx, np.zeros_like(vx), wz], -1)


def finite(*arrays: np.ndarray) -> bool:
    return all(np.isfinite(np.asarray(a, dtype=np.float64)).all() for a in arrays)


class PolicyCore:
    def __init__(self, lowlevel: LowLevel, params: CoreParams, student: Student | None = None):
        if params.control not in ("goal", "motion"):
            raise ValueError(f"control: expected 'goal' or 'motion', got {params.control!r}")
        if params.control == "goal" and student is None:
            raise ValueError("control 'goal' needs a student export (student_path)")
        self.ll, self.p, self.student = lowlevel, params, student
        self.motion = MotionCommander(lowlevel)
        self.mode, self.status = Mode.WAITING_FOR_INPUTS, "waiting for joint states and odometry"
        self.goal: np.ndarray | None = None
        self.named_motion: int | None = None
        self.cmd_vel: tuple[float, np.ndarray] | None = None  # (stamp, twist)
        self.reached_since: float | None = None
        self.last_action = np.zeros(R.NUM_JOINTS)
        self.goal_latent: LatentParams | None = None

    # --- commands ------------------------------------------------------------------------------
    def set_goal(self, xy: np.ndarray, odom: Odom | None) -> str:
        """A goal in the odom frame; '' if accepted, else why not (the current goal stays)."""
        xy = np.asarray(xy, dtype=np.float64)
        if xy.shape != (2,) or not finite(xy):
            return "goal refused: position is not finite"
        if odom is not None and np.hypot(*(xy - odom.position[:2])) > self.p.max_goal_distance:
            return (f"goal refused: {np.hypot(*(xy - odom.position[:2])):.1f} m away, beyond max_goal_distance "
                    f"{self.p.max_goal_distance:g} m")
        self.goal, self.named_motion, self.reached_since = xy, None, None
        if self.student is not None:
            self.student.reset()
        if self.mode == Mode.GOAL_REACHED:
            self.mode = Mode.STANDING
        return ""

    def set_motion(self, name: str) -> str:
        """Play a named library motion (motion control); '' if accepted."""
        if name == "":
            self.named_motion = None
            return ""
        try:
            self.named_motion = self.ll.motion_index(name)
        except KeyError as e:
            return str(e.args[0])
        self.goal = None
        return ""

    def set_cmd_vel(self, stamp: float | None, twist: np.ndarray) -> str:
        """A body twist (vx, vy, yaw rate); ``stamp`` None: it counts from the next tick's joint
        state (what the node does: the answer then depends on the tick that took it, not on when
        the message happened to arrive)."""
        twist = np.asarray(twist, dtype=np.float64)
        if twist.shape != (3,) or not finite(twist):
            return "cmd_vel refused: not finite"
        self.cmd_vel = (stamp, twist)
        return ""

    # --- one control step ----------------------------------------------------------------------
    def snapshot(self) -> dict:
        """What a tick changes (not the commands): taken before a tick, restored to answer a
        republished joint state of the same stamp as if the first had not been seen, so the answer
        to a stamp depends only on the last state of that stamp (a bridge reset republishes)."""
        lat = self.motion.latent
        return {"mode": self.mode, "status": self.status, "reached_since": self.reached_since,
                "last_action": self.last_action.copy(), "motion": self.motion.current,
                "latent": LatentParams(lat.phase.copy(), lat.frequency.copy(), lat.amplitude.copy(), lat.offset.copy()),
                "h": None if self.student is None else (self.student.h.copy(), self.student.last_command.copy()),
                "goal": self.goal}

    def restore(self, snap: dict) -> None:
        self.mode, self.status, self.reached_since = snap["mode"], snap["status"], snap["reached_since"]
        self.last_action, self.motion.current, self.motion.latent = snap["last_action"], snap["motion"], snap["latent"]
        if self.student is not None:
            self.student.h, self.student.last_command = snap["h"]
        if self.goal is None and snap["goal"] is not None and self.mode != Mode.GOAL_REACHED:
            self.goal = snap["goal"]  # reached in the tick being redone: it may not be reached this time

    def tick(self, joints: Joints | None, odom: Odom | None, scan: Extero | None = None,
             sparse: Extero | None = None, now: float | None = None) -> TickResult:
        """One control step for ``joints``; ``now`` (the clock the stamps are on, None: unknown)
        lets a joint state that comes too late (``max_latency_s``) stop the robot."""
        problem = self._check(joints, odom, scan, sparse, now)
        if problem:
            if self.mode != Mode.WAITING_FOR_INPUTS or joints is not None and odom is not None:
                self.mode = Mode.SAFE_STOP
            self.status = problem
            self._stop()
            # damped by this tick's joint velocities only when they are on time: damping from
            # velocities a few periods old (inputs delayed) rocks the robot more than none
            late = joints is None or now is not None and self.p.max_latency_s > 0 and now - joints.stamp > self.p.max_latency_s
            return TickResult(self._stop_target(None if late else joints.velocity), self.mode, problem)
        now = joints.stamp
        if self.cmd_vel is not None and self.cmd_vel[0] is None:
            self.cmd_vel = (now, self.cmd_vel[1])
        rot = R.quat_wxyz_to_matrix(odom.quat_wxyz)
        prop = Proprio(odom.lin_vel, odom.ang_vel, -rot[2, :], joints.position, joints.velocity)
        dist = -1.0  # no goal
        goal_b = None
        if self.goal is not None:
            goal_b = goal_in_base(self.goal, odom)
            dist = float(np.hypot(*goal_b))
            if dist < self.p.reach_distance:
                self.reached_since = now if self.reached_since is None else self.reached_since
                if now - self.reached_since >= self.p.reach_dwell_s:
                    self.mode, self.status, self.goal = Mode.GOAL_REACHED, f"goal reached ({dist:.2f} m)", None
                    goal_b = None  # nothing more to steer toward: stand this very tick (else the twist
                    # toward the reached goal picked a walking motion, and WALKING overwrote the mode)
                    if self.student is not None:
                        self.student.reset()
            else:
                self.reached_since = None
        if self.goal is not None and self.p.control == "goal":
            return self._goal_step(prop, odom, goal_b, dist, scan, sparse)
        twist, what = self._motion_twist(now, goal_b)
        if self.named_motion is not None:
            self.motion.select(self.named_motion)
            what = f"motion {self.motion.name}"
        else:
            self.motion.select(self.motion.nearest(twist))
        walking = self.named_motion is not None or self.motion.current != self.motion.stand_index or self.goal is not None
        if self.mode != Mode.GOAL_REACHED or walking:
            self.mode = Mode.WALKING if walking else Mode.STANDING
            self.status = what if walking else "standing"
        latent = self.motion.step()
        action = self.ll.act(prop, latent, self.last_action)
        self.last_action = action
        return TickResult(R.DEFAULT_Q + self.ll.action_scale * action, self.mode, self.status, latent.command(),
                          np.zeros(R.NUM_JOINTS), dist, self.motion.name)

    def _goal_step(self, prop: Proprio, odom: Odom, goal_b: np.ndarray, dist: float, scan: Extero,
                   sparse: Extero) -> TickResult:
        self.mode, self.status = Mode.WALKING, f"walking to goal ({dist:.2f} m)"
        cmd, residual = self.student.act({
            "base_lin_vel": prop.lin_vel, "base_ang_vel": prop.ang_vel, "projected_gravity": prop.gravity,
            "joint_pos": prop.joint_pos - R.DEFAULT_Q, "joint_vel": prop.joint_vel, "last_action": self.last_action,
            "goal": goal_b, "velocity_command": np.array([self.p.velocity_command]),
            "foot_scan": np.clip(scan.values, -1.0, 1.0), "sparse_lidar": sparse.values})
        if not finite(cmd, residual):
            self._stop()
            self.mode, self.status = Mode.SAFE_STOP, "student produced a non-finite action"
            return TickResult(self._stop_target(prop.joint_vel), self.mode, self.status)
        latent = LatentParams.from_command(cmd, self.ll.channels)
        low = self.ll.act(prop, latent, self.last_action)
        action = low + residual
        self.last_action = action
        return TickResult(R.DEFAULT_Q + self.ll.action_scale * action, self.mode, self.status, latent.command(),
                          residual, dist, "student")

    def _motion_twist(self, now: float, goal_b: np.ndarray | None) -> tuple[np.ndarray, str]:
        if goal_b is not None:  # steer the prior by choosing motions from the goal's bearing and distance
            return goal_twist(goal_b, self.p), f"walking to goal ({float(np.hypot(*goal_b)):.2f} m) with the prior's motions"
        if self.cmd_vel is not None and now - self.cmd_vel[0] <= self.p.cmd_vel_timeout_s:
            return self.cmd_vel[1], "following cmd_vel"
        return np.zeros(3), "standing"

    def _check(self, joints: Joints | None, odom: Odom | None, scan: Extero | None, sparse: Extero | None,
               now: float | None = None) -> str:
        if joints is None or odom is None:
            return "waiting for joint states and odometry"
        # a state delayed on its way (or held waiting for its odometry) describes a robot that has
        # moved on: acting on it 50-200 ms late, the prior fell (the fault harness's delay trials)
        if now is not None and self.p.max_latency_s > 0 and now - joints.stamp > self.p.max_latency_s:
            return f"joint state {now - joints.stamp:.3f} s old when its turn came (max_latency_s {self.p.max_latency_s:g})"
        if not finite(joints.position, joints.velocity):
            return "joint states not finite"
        if not finite(odom.position, odom.quat_wxyz, odom.lin_vel, odom.ang_vel):
            return "odometry not finite"
        if abs(joints.stamp - odom.stamp) > self.p.max_age_s:
            return f"odometry {abs(joints.stamp - odom.stamp):.3f} s from the joint state (max_age_s {self.p.max_age_s:g})"
        if self.p.control == "goal" and self.goal is not None:
            for name, e in (("foot scan", scan), ("sparse LiDAR", sparse)):
                if e is None:
                    return f"waiting for the {name}"
                if abs(joints.stamp - e.stamp) > self.p.max_age_s:
                    return f"{name} {abs(joints.stamp - e.stamp):.3f} s from the joint state (max_age_s {self.p.max_age_s:g})"
                if not e.valid:
                    return f"{name} invalid: {e.status}"
                if not finite(e.values):
                    return f"{name} not finite"
        return ""

    def force_stop(self, reason: str) -> TickResult:
        """Safe stop from outside a tick (the node's watchdog: no joint states for max_age_s)."""
        if self.mode != Mode.WAITING_FOR_INPUTS:
            self.mode = Mode.SAFE_STOP
        self.status = reason
        self._stop()
        return TickResult(self._stop_target(None), self.mode, reason)  # no joint state of this time: undamped

    def _stop_target(self, joint_velocity: np.ndarray | None) -> np.ndarray:
        """The safe stop's target, by the rule the bridge's gate uses too (one definition)."""
        return stop_target(joint_velocity, self.p.stop_damping)

    def _stop(self) -> None:
        self.last_action = np.zeros(R.NUM_JOINTS)
        self.reached_since = None
        if self.student is not None:
            self.student.reset()

