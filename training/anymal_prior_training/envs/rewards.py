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


TERMS: dict[str, Callable[..., np.ndarray]] = {f.__name__: f for f in (
    lin_vel_tracking, ang_vel_tracking, joint_pos_tracking, joint_pos_fine, gravity_tracking, action_rate, collision,
    torque_limits, torques, joint_acc, feet_acc, contact_forces)}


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
