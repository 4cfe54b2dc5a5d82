"""Observation layouts: the one place their order, sizes and scales are defined.

The environment writes observations through these, the exported manifest records them, and the
policy node rebuilds the same vector from ROS messages.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Term:
    name: str
    size: int
    scale: float
    doc: str


@dataclass(frozen=True)
class Layout:
    terms: tuple[Term, ...]

    @property
    def size(self) -> int:
        return sum(t.size for t in self.terms)

    def slices(self) -> dict[str, slice]:
        out, k = {}, 0
        for t in self.terms:
            out[t.name] = slice(k, k + t.size)
            k += t.size
        return out

    def build(self, values: dict[str, np.ndarray]) -> np.ndarray:
        """Concatenate scaled terms [N, size]; a missing or mis-sized term is an error."""
        parts = []
        for t in self.terms:
            v = np.asarray(values[t.name], dtype=np.float32).reshape(len(values[t.name]), -1)
            if v.shape[1] != t.size:
                raise ValueError(f"observation term '{t.name}': {v.shape[1]} values, expected {t.size}")
            parts.append(v * t.scale)
        return np.concatenate(parts, 1)

    def manifest(self) -> list[dict]:
        return [{"name": t.name, "size": t.size, "scale": t.scale, "doc": t.doc} for t in self.terms]


# Proprioception as both policies see it (the paper: o_p^h is identical to the low-level's).
PROPRIO: tuple[Term, ...] = (
    Term("base_lin_vel", 3, 2.0, "base linear velocity, base frame [m/s]"),
    Term("base_ang_vel", 3, 0.25, "base angular velocity, base frame [rad/s]"),
    Term("projected_gravity", 3, 1.0, "gravity unit vector in the base frame"),
    Term("joint_pos", 12, 1.0, "joint positions minus the default stance, JOINT_NAMES order [rad]"),
    Term("joint_vel", 12, 0.05, "joint velocities, JOINT_NAMES order [rad/s]"),
)


def lowlevel_policy(latent_channels: int) -> Layout:
    """Low-level actor: the paper's proprioception + latent encoding, plus joint velocities and the
    last action (standard for PD-target policies: without them the policy cannot damp its own
    motion or know its current target)."""
    return Layout(PROPRIO + (
        Term("last_action", 12, 1.0, "previous action"),
        Term("latent", 5 * latent_channels, 1.0, "FLD latent per channel: sin, cos of phase; f, a, b standardised"),
    ))


def lowlevel_critic(latent_channels: int) -> Layout:
    return Layout(lowlevel_policy(latent_channels).terms + (
        Term("ref_joint_pos", 12, 1.0, "reference joint positions minus the default stance [rad]"),
        Term("friction", 1, 1.0, "foot friction coefficient"),
        Term("payload", 1, 0.1, "added base mass [kg]"),
        Term("foot_force", 4, 0.01, "foot contact normal forces [N]"),
    ))


# The high-level policy's action: the latent command of the prior, then joint residuals.
HIGHLEVEL_ACTION: tuple[tuple[str, int], ...] = (("latent_command", 16), ("joint_residual", 12))


def student_policy(scan_points: int = 208, cone_bins: int = 288, latent_channels: int = 4) -> Layout:
    """The deployable high-level (the distilled student): proprioception as the low-level sees it,
    the goal, the exteroception the perception node publishes, and the latent command it ran last
    step (its own output, as ``last_action`` is: the student outputs absolute latent commands, and a
    phase that goes round at f is read off the last one far more easily than carried in a GRU).
    No privileged terms."""
    return Layout(PROPRIO + (
        Term("last_action", 12, 1.0, "previous joint action (low-level action + residual)"),
        Term("goal", 2, 0.2, "goal position in the yaw-aligned base frame [m]"),
        Term("velocity_command", 1, 1.0, "v_cmd: coarse forward-speed limit toward the goal [m/s]"),
        Term("foot_scan", scan_points, 1.0, "terrain heights around each foot relative to the foot [m], clipped to +-1"),
        Term("sparse_lidar", cone_bins, 0.1, "sparse LiDAR cone ranges [m] (empty bin = max range)"),
        Term("latent", 5 * latent_channels, 1.0, "the latent fed to the prior last step (as the prior sees it)"),
    ))


def teacher_policy(scan_points: int = 208, cone_bins: int = 288, latent_channels: int = 4) -> Layout:
    """The high-level teacher (PPO, simulation only): the student's terms without noise, then the
    paper's privileged states (contacts, friction, the push). The student's terms come first, so
    the student's observation is the head of the teacher's plus noise."""
    return Layout(student_policy(scan_points, cone_bins, latent_channels).terms + (
        Term("foot_force", 4, 0.01, "foot contact normal forces [N]"),
        Term("leg_contact", 8, 1.0, "thigh then shank contact per leg (1: touching)"),
        Term("friction", 1, 1.0, "foot friction coefficient"),
        Term("payload", 1, 0.1, "added base mass [kg]"),
        Term("push", 2, 1.0, "planar velocity of the last push [m/s]"),
    ))
