"""Validation of joint position commands and the hold-default-on-timeout rule.

ROS-free so that the rules are unit-tested without a graph: the bridge hands every received
command to ``CommandGate.submit`` and asks ``target`` before each control period.
"""

from __future__ import annotations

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


class CommandGate:
    """Keeps the last valid target; falls back to the default stance after ``timeout`` seconds."""

    def __init__(self, timeout: float):
        self.timeout = float(timeout)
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

    def target(self, now: float) -> np.ndarray:
        return R.DEFAULT_Q.copy() if self.timed_out(now) else self._target.copy()

    def reset(self) -> None:
        self._target, self._stamp = R.DEFAULT_Q.copy(), None
