"""Validation of joint position commands, the hold-default-on-timeout rule and the safe stop's target.

ROS-free so that the rules are unit-tested without a graph: the bridge hands every received
command to ``CommandGate.submit`` and asks ``target`` before each control period. ``stop_target`` is
the one definition of what a safe stop commands; the bridge's gate (no controller) and the policy
core (stale or invalid inputs) both call it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from . import robot as R


class CommandError(ValueError):
    """A command that was refused; the message says why."""


@dataclass
class Accepted:
    target: np.ndarray   # [12] JOINT_NAMES order, clamped to the joint limits
    clamped: list[str]   # joints whose value was outside the limits (clamped, reported)


def validate(names: Sequence[str], positions: Sequence[float], velocities: Sequence[float] = (),
             efforts: Sequence[float] = ()) -> Accepted:
    """Map a by-name position command to JOINT_NAMES order or raise CommandError.

    Refused: lengths that disagree, duplicate/unknown/missing names, non-finite values, and any
    velocity or effort entries (this interface is position-only; ignoring them would be silent).
    """
    names, pos = list(names), np.asarray(positions, dtype=np.float64)
    if len(velocities) or len(efforts):
        raise CommandError("velocity/effort fields must be empty: only position targets are accepted")
    if len(names) != pos.shape[0]:
        raise CommandError(f"{len(names)} names but {pos.shape[0]} positions")
    try:
        target = R.reorder(pos, names, R.JOINT_NAMES)
    except ValueError as e:
        raise CommandError(str(e)) from None
    bad = [n for n, v in zip(R.JOINT_NAMES, target) if not np.isfinite(v)]
    if bad:
        raise CommandError(f"non-finite position for {bad}")
    clamped_target = np.clip(target, R.LOWER_Q, R.UPPER_Q)
    clamped = [n for n, a, b in zip(R.JOINT_NAMES, target, clamped_target) if a != b]
    return Accepted(clamped_target, clamped)


def level_stance(gravity: np.ndarray | None) -> np.ndarray:
    """The default stance with every leg turned to hang along gravity [12]: HFE by minus the base's
    pitch, HAA by minus its roll (every HAA axis is the base's x, every HFE the y), so that on a
    slope the feet stand under the hips as on flat ground and the support polygon stays under the
    centre of mass. ``gravity`` is the projected gravity in the base frame (the IMU's; (0, 0, -1)
    level); None or non-finite gives the default stance."""
    target = R.DEFAULT_Q.copy()
    if gravity is None:
        return target
    g = np.asarray(gravity, dtype=np.float64)
    if g.shape != (3,) or not np.isfinite(g).all() or g[2] >= 0.0:  # upside down: no level to turn to
        return target
    pitch, roll = math.atan2(g[0], -g[2]), math.atan2(-g[1], -g[2])
    for i, name in enumerate(R.JOINT_NAMES):
        if name.endswith("_HFE"):
            target[i] -= pitch
        elif name.endswith("_HAA"):
            target[i] -= roll
    return target


def stop_target(joint_velocity: np.ndarray | None = None, damping: float = 0.0,
                gravity: np.ndarray | None = None) -> np.ndarray:
    """The safe stop's joint targets [12]: the default stance, with ``damping`` [N m s/rad] of joint
    damping added through the position target (q* = default - damping / kp * qd, so the PD gives
    kp (default - q) - (kd + damping) qd).

    Why: the actuators' own kd (2 N m s/rad) barely damps the walk's momentum, and a robot snapped to
    the default stance mid-gait rocks over its planted feet until it rolls over (5-8 of 80 stops on
    flat ground with the shipped prior, 2 of 80 with 5 N m s/rad; a ramp from the last target or the
    measured pose did no better than the snap). ``joint_velocity`` must be the measured one of this
    control period: damping from velocities a few periods old makes it worse. None or non-finite
    velocities give the plain default stance. ``gravity`` (the base-frame projected gravity) turns
    the stance level (``level_stance``).
    """
    target = level_stance(gravity)
    if damping > 0.0 and joint_velocity is not None:
        qd = np.asarray(joint_velocity, dtype=np.float64)
        if qd.shape == target.shape and np.isfinite(qd).all():
            target -= damping / R.Actuation().kp * qd
    return np.clip(target, R.LOWER_Q, R.UPPER_Q)


class GravityMean:
    """The base's projected gravity averaged over the last ``time_s`` (an exponential mean in
    time): the slope a robot walks on, without the rocking of its gait. A safe stop levels its
    stance by it (``level_stance``); levelling by each period's gravity instead rocked the base to
    0.31 rad on flat ground, against 0.11 for the plain stance (docs/faults.md)."""

    def __init__(self, time_s: float):
        self.time_s = float(time_s)
        self._mean: np.ndarray | None = None
        self._at: float | None = None

    def update(self, now: float, gravity: np.ndarray | None) -> None:
        """Take this period's gravity (base frame); None, non-finite or malformed ones are skipped."""
        if self.time_s <= 0.0 or gravity is None:
            return
        g = np.asarray(gravity, dtype=np.float64)
        if g.shape != (3,) or not np.isfinite(g).all():
            return
        if self._mean is None or self._at is None:
            self._mean = g.copy()
        else:
            a = 1.0 - math.exp(-max(now - self._at, 0.0) / self.time_s)
            self._mean = (1.0 - a) * self._mean + a * g
        self._at = now

    def value(self) -> np.ndarray | None:
        """The mean (None: off, with ``time_s`` 0, or nothing taken yet)."""
        return None if self.time_s <= 0.0 or self._mean is None else self._mean.copy()

    def reset(self) -> None:
        self._mean = self._at = None


class CommandGate:
    """Keeps the last valid target; falls back to the safe stop's target (``stop_target``, with
    ``stop_damping``) after ``timeout`` seconds. Given the base's gravity each period, it levels
    that stance by the gravity's mean over the last ``level_time_s`` of control (``GravityMean``),
    frozen while the stop lasts; 0 is the plain default stance."""

    def __init__(self, timeout: float, stop_damping: float = 0.0, level_time_s: float = 0.0):
        self.timeout = float(timeout)
        self.stop_damping = float(stop_damping)
        self.gravity = GravityMean(level_time_s)
        self._target = R.DEFAULT_Q.copy()
        self._stamp: float | None = None
        self.accepted = 0
        self.rejected = 0

    def submit(self, now: float, names: Sequence[str], positions: Sequence[float],
               velocities: Sequence[float] = (), efforts: Sequence[float] = ()) -> Accepted:
        try:
            acc = validate(names, positions, velocities, efforts)
        except CommandError:
            self.rejected += 1
            raise
        self._target, self._stamp = acc.target, now
        self.accepted += 1
        return acc

    def timed_out(self, now: float) -> bool:
        return self._stamp is None or now - self._stamp > self.timeout

    def target(self, now: float, joint_velocity: np.ndarray | None = None,
               gravity: np.ndarray | None = None) -> np.ndarray:
        """The target for the period starting at ``now``; ``joint_velocity`` (measured now) damps a
        stop, ``gravity`` (base frame, measured now) feeds the mean that levels it."""
        if self.timed_out(now):
            return stop_target(joint_velocity, self.stop_damping, self.gravity.value())
        self.gravity.update(now, gravity)
        return self._target.copy()

    def level_gravity(self) -> np.ndarray | None:
        """The gravity a stop now would level its stance by (None: levelling off or no mean yet)."""
        return self.gravity.value()

    def reset(self) -> None:
        self._target, self._stamp = R.DEFAULT_Q.copy(), None
        self.gravity.reset()
