"""Pairing messages with the odometry of their own time, without ROS.

A busy executor can deliver two joint states before the odometry between them; pairing each with
the nearest odometry at hand then gives the previous pose (a silent 1e-4 m error that CI caught in
the perception node). So items wait, in order, until an odometry at or after their stamp has
arrived; an item that has waited until a newer one is ``max_age`` ahead, or beyond ``max_pending``
items, goes with the nearest odometry there is, and the caller's age check decides. Both the
perception node and the policy node use this one queue.
"""

from __future__ import annotations

from collections import deque
from typing import Any, Callable, Generic, Iterator, TypeVar

T = TypeVar("T")
R = TypeVar("R")


class References(Generic[R]):
    """The last ``keep`` references (odometry) by stamp [s], arriving in any order."""

    def __init__(self, keep: int = 20):
        self.items: deque[tuple[float, R]] = deque(maxlen=keep)

    def add(self, stamp: float, ref: R) -> None:
        self.items.append((stamp, ref))

    @property
    def newest(self) -> float:
        return max((t for t, _ in self.items), default=float("-inf"))

    def nearest(self, stamp: float) -> tuple[float, R] | None:
        return min(self.items, key=lambda tr: abs(tr[0] - stamp), default=None)

    def clear(self) -> None:
        self.items.clear()


class PairingQueue(Generic[T]):
    """Items stamped [s] that wait for a reference of their own time; released in arrival order."""

    def __init__(self, refs: References, max_pending: int = 20):
        self.refs, self.max_pending = refs, max_pending
        self.pending: deque[tuple[float, T]] = deque()

    def push(self, stamp: float, item: T) -> None:
        self.pending.append((stamp, item))

    def ready(self, release_before: float = float("-inf")) -> Iterator[tuple[float, T, tuple[float, Any] | None]]:
        """(stamp, item, nearest reference or None) of every item the references have caught up with,
        or older than ``release_before``, or beyond ``max_pending``; in order."""
        newest = self.refs.newest + 1e-9
        while self.pending and (self.pending[0][0] <= newest or self.pending[0][0] < release_before
                                or len(self.pending) > self.max_pending):
            t, item = self.pending.popleft()
            yield t, item, self.refs.nearest(t)

    def drain(self, handle: Callable[[float, T, tuple[float, Any] | None], None], release_before: float = float("-inf")) -> None:
        for t, item, ref in self.ready(release_before):
            handle(t, item, ref)

    def __len__(self) -> int:
        return len(self.pending)
