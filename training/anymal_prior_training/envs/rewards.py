"""Reward terms as a table of named functions; weights come from YAML (the paper's tables).

Each term returns its un-weighted value per environment; ``RewardTable`` multiplies by the weight
and by the control period dt (the legged_gym/Isaac Gym convention the paper's weights were tuned
in), sums, and keeps per-term episode sums for logging under the term's name.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass
from typing import Callable

import numpy as np

from anymal_prior_sim.robot import DEFAULT_Q


@dataclass
class StepData:
    """Everything a term may read, for N environments (world frame unless said)."""

    lin_vel: np.ndarray        # [N, 3] base, base frame
    ang_vel: np.ndarray        # [N, 3] base, base frame
    gravity: np.ndarray        # [N, 3] projected gravity
    joint_pos: np.ndarray      # [N, 12]
    joint_acc: np.ndarray      # [N, 12]
    torque: np.ndarray         # [N, 12]
    action: np.ndarray         # [N, 12]
    last_action: np.ndarray    # [N, 12]
    foot_vel: np.ndarray       # [N, 4, 3]
    last_foot_vel: np.ndarray  # [N, 4, 3]
    foot_force: np.ndarray     # [N, 4] contact normal force
    thigh_contact: np.ndarray  # [N, 4] bool
    shank_contact: np.ndarray  # [N, 4] bool
    ref: dict                  # reference: joint_pos, lin_vel, ang_vel, gravity (same frames)
    effort_limit: float
    torque_demand: np.ndarray | None = None  # [N, 12] |PD torque| before the motor's limits
    task: "TaskData | None" = None             # the high-level's goal task (None in the low-level)
    feet_on_edge: np.ndarray | None = None   # [N, 4] bool: loaded feet on a step's edge (envs/foot_edges.py), where a table asks


@dataclass
class TaskData:
    """What the high-level's task terms read, for N environments. The paper's symbols: d is the
    displacement from the base to the goal, T the interval between position commands, T_r the last
    stretch of it in which reaching is rewarded."""

    goal: np.ndarray           # [N, 2] d, the goal relative to the base, yaw-aligned base frame [m]
    time_left: np.ndarray      # [N] T - t: seconds until this goal's interval ends
    velocity_command: np.ndarray  # [N] v_cmd [m/s]
    residual: np.ndarray       # [N, 12] joint residual a_res
    terminated: np.ndarray     # [N] bool: the episode ended by failure (not a time-out)


def lin_vel_tracking(s: StepData, sigma: float = 1.0) -> np.ndarray:
    """exp(-|v - v_ref|^2 / sigma)."""
    return np.exp(-np.sum((s.lin_vel - s.ref["lin_vel"]) ** 2, -1) / sigma)


def ang_vel_tracking(s: StepData, scale: float = 0.8) -> np.ndarray:
    """exp(-scale |w - w_ref|^2)."""
    return np.exp(-scale * np.sum((s.ang_vel - s.ref["ang_vel"]) ** 2, -1))


def joint_pos_tracking(s: StepData, scale: float = 2.0) -> np.ndarray:
    """exp(-scale sum_i (q_i - q_ref,i)^2)."""
    return np.exp(-scale * np.sum((s.joint_pos - s.ref["joint_pos"]) ** 2, -1))


def joint_pos_fine(s: StepData, scale: float = 10.0) -> np.ndarray:
    """exp(-scale sum_i (q_i - q_ref,i)^2) again, narrower: not in the paper. The broad kernel has to
    keep a gradient on the pace and canter (0.18-0.3 rad off), so near the reference it is flat: at
    the walk's 0.10 rad per joint it still pays 70 % of the term. A second, narrow kernel pulls where
    the broad one no longer does (DeepMimic-style multi-scale tracking)."""
    return joint_pos_tracking(s, scale)


def gravity_tracking(s: StepData, scale: float = 3.0) -> np.ndarray:
    """exp(-scale |g - g_ref|^2)."""
    return np.exp(-scale * np.sum((s.gravity - s.ref["gravity"]) ** 2, -1))


def action_rate(s: StepData) -> np.ndarray:
    return np.sum((s.action - s.last_action) ** 2, -1)


def collision(s: StepData) -> np.ndarray:
    """Number of thighs and shanks touching anything."""
    return s.thigh_contact.sum(-1) + s.shank_contact.sum(-1).astype(np.float64)


def torque_limits(s: StepData, soft_ratio: float = 1.0) -> np.ndarray:
    """sum_i max(|tau_i| - soft_ratio tau_lim, 0), with tau the PD's demand before the motor clips it.

    The applied torque can never exceed the limit (the actuator model clips it), so on applied torque
    this term was always zero; on the demand it penalises targets the motors cannot follow."""
    tau = s.torque if s.torque_demand is None else s.torque_demand
    return np.sum(np.clip(np.abs(tau) - soft_ratio * s.effort_limit, 0.0, None), -1)


def torques(s: StepData) -> np.ndarray:
    return np.sum(s.torque**2, -1)


def joint_acc(s: StepData) -> np.ndarray:
    return np.sum(s.joint_acc**2, -1)


def feet_acc(s: StepData) -> np.ndarray:
    """sum_feet |v_t - v_{t-1}|^2 (velocity change over one control period)."""
    return np.sum((s.foot_vel - s.last_foot_vel) ** 2, axis=(-1, -2))


def contact_forces(s: StepData, threshold: float = 0.0) -> np.ndarray:
    """sum_feet max(F - threshold, 0)^2; threshold 0 is the paper's sum F^2."""
    return np.sum(np.clip(s.foot_force - threshold, 0.0, None) ** 2, -1)


# --- the high-level's task terms (the paper's "Reward Equations for High-Level Policy") ----------
# Its action rate, sum (a_res,t - a_res,t-1 + a_t - a_t-1)^2, is ``action_rate`` of the joint action
# a + a_res the high-level environment passes as ``action``; the other shared terms are as above.

def _task(s: StepData, term: str) -> TaskData:
    if s.task is None:
        raise ValueError(f"rewards.{term}: a task term, it needs the goal task's TaskData (the high-level "
                         "environment's); this environment has none")
    return s.task


def position_tracking(s: StepData, reach_time: float = 1.0, radius: float = 2.0) -> np.ndarray:
    """r_reach = (1 / T_r)(1 - |d| / 2) in the last T_r = ``reach_time`` seconds of the goal's
    interval while |d| < 2 (``radius``), else 0. Summed over those T_r seconds (x dt) it is at most 1."""
    t = _task(s, "position_tracking")
    dist = np.linalg.norm(t.goal, axis=-1)
    return np.where((t.time_left < reach_time) & (dist < radius), (1.0 - dist / radius) / reach_time, 0.0)


def heading_velocity(s: StepData, min_distance: float = 0.15, unit_direction: float = 1.0) -> np.ndarray:
    """r_vel = min(v_cmd, <v, d / |d|>) while |d| > 0.15, else 0. The paper writes <v, d>; with d
    the unit direction (our reading, ``unit_direction`` 1) the term is a speed toward the goal, capped
    by v_cmd, and does not grow with the distance. ``unit_direction`` 0 is the paper as written: far
    from the goal a slow walk already reaches the cap (v_cmd / |d|), so speed pays only near it."""
    t = _task(s, "heading_velocity")
    dist = np.linalg.norm(t.goal, axis=-1)
    toward = np.sum(s.lin_vel[:, :2] * t.goal, -1)
    if unit_direction:
        toward = toward / np.maximum(dist, 1e-9)
    return np.where(dist > min_distance, np.minimum(t.velocity_command, toward), 0.0)


def overspeed(s: StepData) -> np.ndarray:
    """max(|v_xy| - v_cmd, 0)^2: not in the paper, whose r_vel caps the reward at v_cmd but charges
    nothing above it; a teacher that ignores v_cmd then walks as fast whatever v_cmd (1.8 m/s on
    flat ground at every v_cmd, docs/training.md), also where a step or a box needs a slower walk."""
    t = _task(s, "overspeed")
    return np.clip(np.linalg.norm(s.lin_vel[:, :2], axis=-1) - t.velocity_command, 0.0, None) ** 2


def feet_edge(s: StepData) -> np.ndarray:
    """Number of loaded feet standing on a step's or box's edge (``envs/foot_edges.py``): not in the
    paper. Extreme Parkour (Cheng et al. 2023) charges feet on edges as well; here it is the
    perceptive foot placement the stairs need, as a dense signal where the task's terms pay only for
    the climb it enables. Counted on step-like tiles only (the slopes' raster has edges everywhere)."""
    if s.feet_on_edge is None:
        raise ValueError("rewards.feet_edge: needs the feet-on-edge flags, which the high-level environment computes "
                         "when its table has this term; this environment has none")
    return s.feet_on_edge.sum(-1).astype(np.float64)


def joint_residual(s: StepData) -> np.ndarray:
    """sum_i a_res,i^2."""
    return np.sum(_task(s, "joint_residual").residual ** 2, -1)


def stand_still(s: StepData, lin: float = 2.5, ang: float = 1.0, radius: float = 0.15) -> np.ndarray:
    """lin |v|^2 + ang |w|^2 once at the goal (|d| < ``radius``). The paper gives no condition; a
    penalty on all motion would fight the task, so (our reading) it applies where r_vel stops."""
    at_goal = np.linalg.norm(_task(s, "stand_still").goal, axis=-1) < radius
    return np.where(at_goal, lin * np.sum(s.lin_vel**2, -1) + ang * np.sum(s.ang_vel**2, -1), 0.0)


def stand_pose(s: StepData, joint: float = 0.2, tilt: float = 5.0, radius: float = 0.15) -> np.ndarray:
    """joint sum_i (q_i - q*_i)^2 + tilt (g_x^2 + g_y^2) once at the goal (as ``stand_still``)."""
    at_goal = np.linalg.norm(_task(s, "stand_pose").goal, axis=-1) < radius
    pose = joint * np.sum((s.joint_pos - DEFAULT_Q) ** 2, -1) + tilt * np.sum(s.gravity[:, :2] ** 2, -1)
    return np.where(at_goal, pose, 0.0)


def termination(s: StepData) -> np.ndarray:
    """1 in the step an episode ends by failure (a time-out is no failure)."""
    return _task(s, "termination").terminated.astype(np.float64)


TERMS: dict[str, Callable[..., np.ndarray]] = {f.__name__: f for f in (
    lin_vel_tracking, ang_vel_tracking, joint_pos_tracking, joint_pos_fine, gravity_tracking, action_rate, collision,
    torque_limits, torques, joint_acc, feet_acc, contact_forces,
    position_tracking, heading_velocity, overspeed, feet_edge, joint_residual, stand_still, stand_pose, termination)}


class RewardTable:
    def __init__(self, table: dict, dt: float, num_envs: int):
        unknown = sorted(set(table) - set(TERMS))
        if unknown:
            raise ValueError(f"rewards: unknown term(s) {unknown}; known: {sorted(TERMS)}")
        self.terms = []
        for name, spec in table.items():
            if not isinstance(spec, dict) or "weight" not in spec:
                raise ValueError(f"rewards.{name}: expected a mapping with 'weight' (and the term's parameters)")
            known = set(inspect.signature(TERMS[name]).parameters) - {"s"}
            if set(spec) - known - {"weight"}:
                raise ValueError(f"rewards.{name}: unknown parameter(s) {sorted(set(spec) - known - {'weight'})}; "
                                 f"known: {sorted(known) or 'none'}")
            bad = [k for k, v in spec.items() if isinstance(v, bool) or not isinstance(v, (int, float))]
            if bad:
                raise ValueError(f"rewards.{name}.{bad[0]}: expected a number, got {spec[bad[0]]!r}")
            params = {k: float(v) for k, v in spec.items() if k != "weight"}
            self.terms.append((name, TERMS[name], float(spec["weight"]), params))
        self.dt = dt
        self.episode_sums = {name: np.zeros(num_envs) for name, *_ in self.terms}

    def compute(self, s: StepData) -> np.ndarray:
        total = 0.0
        for name, fn, w, params in self.terms:
            if w == 0.0:  # a term switched off adds nothing and logs 0; it may need inputs this step lacks
                continue
            r = w * fn(s, **params) * self.dt
            self.episode_sums[name] += r
            total = total + r
        return total

    def pop_episode_sums(self, ids: np.ndarray, episode_s: np.ndarray) -> dict[str, float]:
        """Mean per-second reward of each term over the finished episodes; their sums restart."""
        out = {}
        for name, sums in self.episode_sums.items():
            out[f"Episode_Reward/{name}"] = float(np.mean(sums[ids] / np.maximum(episode_s, 1e-9)))
            sums[ids] = 0.0
        return out
