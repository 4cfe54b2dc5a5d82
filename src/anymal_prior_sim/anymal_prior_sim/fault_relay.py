"""A relay between nodes that injects network faults: drops, delays, out-of-order and duplicate
messages, and a topic that stops. For fault-injection runs (tests/benchmarks/fault_harness.py).

  fault_relay --topics /joint_states /odom ... [--prefix /relay] [--seed 0]

Each topic ``T`` is subscribed (raw CDR bytes, type and reliability from the graph, as the bag
recorder does) and republished on ``<prefix>T``; a consumer is pointed at the relayed names by ROS
remapping (``--ros-args -r /joint_states:=/relay/joint_states``). Messages pass unchanged until a
fault is commanded on ``/fault_relay/command`` (std_msgs/String, JSON), e.g.

  {"topics": ["/joint_states", "/odom"], "drop": 0.1, "delay": [0.05, 0.2], "burst": 0, "duration_s": 5}

``topics`` omitted: every relayed topic. ``drop``: the share dropped, exactly (``DropPattern``);
1.0 stops the topic. ``delay``: [min, max] seconds, drawn per message, order kept. ``burst``: the
next N messages go out of order and duplicated. After ``duration_s`` (steady time; 0 = until the
next command) the topic passes unchanged again. Counters are published on ``/fault_relay/status``
(JSON) every 0.5 s and on each command.

The logic is ``TopicFault`` / ``Relay`` (no ROS); ``main`` is the thin node over it.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import zlib
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Iterable

import numpy as np

BLOCK = 20  # messages per block of the drop pattern: every full block drops its exact share


class DropPattern:
    """Which messages to drop: of every ``BLOCK`` consecutive ones, exactly the share asked for
    (carried over between blocks when ``share * BLOCK`` is not whole), at seeded random places."""

    def __init__(self, share: float, rng: np.random.Generator):
        if not 0.0 <= share <= 1.0:
            raise ValueError(f"drop share: expected 0..1, got {share}")
        self.share, self.rng = float(share), rng
        self.seen = 0
        self.block: list[bool] = []

    def _next_block(self) -> None:
        b = self.seen // BLOCK
        n = int(np.floor(self.share * (b + 1) * BLOCK + 1e-9) - np.floor(self.share * b * BLOCK + 1e-9))
        mask = np.zeros(BLOCK, dtype=bool)
        mask[self.rng.choice(BLOCK, size=n, replace=False)] = True
        self.block = mask.tolist()

    def drop(self) -> bool:
        if self.seen % BLOCK == 0:
            self._next_block()
        d = self.block[self.seen % BLOCK]
        self.seen += 1
        return d


@dataclass
class Fault:
    drop: float = 0.0
    delay: tuple[float, float] = (0.0, 0.0)
    burst: int = 0
    until: float = float("inf")  # steady time the fault ends

    @property
    def passthrough(self) -> bool:
        return self.drop == 0.0 and self.delay == (0.0, 0.0) and self.burst == 0


@dataclass
class Counts:
    received: int = 0
    dropped: int = 0
    forwarded: int = 0
    duplicated: int = 0
    reordered: int = 0

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


class TopicFault:
    """One topic's messages through the fault in force: ``push`` what arrives, ``due`` what is to be
    sent now. Messages are opaque (bytes or objects)."""

    def __init__(self, seed: int = 0):
        self.rng = np.random.default_rng(seed)
        self.fault = Fault()
        self.pattern = DropPattern(0.0, self.rng)
        self.queue: deque[tuple[float, Any]] = deque()  # (release time, message), release times ascending
        self.held: Any = None  # burst: the message waiting to go after the next one
        self.burst_left = 0
        self.counts = Counts()  # since the last configure
        self.total = Counts()

    def configure(self, fault: Fault) -> None:
        lo, hi = fault.delay
        if not (0.0 <= lo <= hi <= 10.0):
            raise ValueError(f"delay: expected 0 <= min <= max <= 10 s, got {fault.delay}")
        if fault.burst < 0:
            raise ValueError(f"burst: expected >= 0 messages, got {fault.burst}")
        self.fault = fault
        self.pattern = DropPattern(fault.drop, self.rng)  # raises on a bad share
        self.burst_left = int(fault.burst)
        self.counts = Counts()

    def _count(self, name: str, k: int = 1) -> None:
        setattr(self.counts, name, getattr(self.counts, name) + k)
        setattr(self.total, name, getattr(self.total, name) + k)

    def push(self, now: float, msg: Any) -> None:
        if now >= self.fault.until:
            self.configure(Fault())
        self._count("received")
        if self.fault.drop and self.pattern.drop():
            self._count("dropped")
            return
        out = [msg]
        if self.burst_left > 0:
            self.burst_left -= 1
            if self.held is None:  # hold this one, send it after the next (out of order), twice
                self.held, out = msg, []
            else:
                out = [msg, self.held, msg]  # k+1, k (older: out of order), k+1 again (a duplicate)
                self.held = None
                self._count("reordered")
                self._count("duplicated")
        elif self.held is not None:  # a burst that ended on a held message: let it go
            out, self.held = [self.held, msg], None
        lo, hi = self.fault.delay
        for m in out:
            release = now + (self.rng.uniform(lo, hi) if hi > 0 else 0.0)
            if self.queue:
                release = max(release, self.queue[-1][0])  # delayed, not reordered
            self.queue.append((release, m))

    def due(self, now: float) -> list[Any]:
        out = []
        while self.queue and self.queue[0][0] <= now:
            out.append(self.queue.popleft()[1])
        self._count("forwarded", len(out))
        return out

    @property
    def next_due(self) -> float:
        return self.queue[0][0] if self.queue else float("inf")


def parse_command(text: str, topics: Iterable[str], now: float) -> tuple[list[str], Fault]:
    """A JSON command (module docstring) as (topics, fault); ValueError says what is wrong."""
    try:
        cmd = json.loads(text)
    except json.JSONDecodeError as e:
        raise ValueError(f"not JSON: {e}") from None
    if not isinstance(cmd, dict):
        raise ValueError(f"expected a JSON object, got {type(cmd).__name__}")
    unknown = set(cmd) - {"topics", "drop", "delay", "burst", "duration_s"}
    if unknown:
        raise ValueError(f"unknown keys {sorted(unknown)}")
    known = list(topics)
    chosen = cmd.get("topics", known)
    if not isinstance(chosen, list) or any(t not in known for t in chosen):
        raise ValueError(f"topics: expected a list of {known}, got {chosen!r}")
    delay = cmd.get("delay", [0.0, 0.0])
    if not (isinstance(delay, list) and len(delay) == 2):
        raise ValueError(f"delay: expected [min, max] seconds, got {delay!r}")
    duration = float(cmd.get("duration_s", 0.0))
    fault = Fault(drop=float(cmd.get("drop", 0.0)), delay=(float(delay[0]), float(delay[1])), burst=int(cmd.get("burst", 0)),
                  until=now + duration if duration > 0 else float("inf"))
    if not 0.0 <= fault.drop <= 1.0:
        raise ValueError(f"drop: expected a share in 0..1, got {fault.drop}")
    return chosen, fault


@dataclass
class Relay:
    """Every relayed topic's ``TopicFault``, seeded apart (independent drop patterns)."""

    topics: list[str]
    seed: int = 0
    faults: dict[str, TopicFault] = field(init=False)

    def __post_init__(self) -> None:
        self.faults = {t: TopicFault(self.seed * 1_000_003 + zlib.crc32(t.encode())) for t in self.topics}

    def command(self, text: str, now: float) -> list[str]:
        chosen, fault = parse_command(text, self.topics, now)
        for t in chosen:
            self.faults[t].configure(fault)
        return chosen

    def status(self) -> dict[str, Any]:
        return {t: {"fault": {"drop": f.fault.drop, "delay": list(f.fault.delay), "burst": f.fault.burst,
                              "active": not f.fault.passthrough},
                    "counts": f.counts.as_dict(), "total": f.total.as_dict()} for t, f in self.faults.items()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--topics", nargs="+", required=True, help="topics to relay")
    ap.add_argument("--prefix", default="/relay", help="relayed names: <prefix><topic>")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--discovery-timeout", type=float, default=30.0)
    args, ros_args = ap.parse_known_args(argv)

    import signal

    import rclpy
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from std_msgs.msg import String

    from .bag_io import import_msg_type

    rclpy.init(args=ros_args, signal_handler_options=SignalHandlerOptions.NO)
    node = Node("fault_relay")
    stop = {"flag": False}
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.update(flag=True))
    relay = Relay(list(args.topics), args.seed)
    pubs: dict[str, Any] = {}
    subs = []
    status_pub = node.create_publisher(String, "/fault_relay/status", 10)

    def publish_status() -> None:
        status_pub.publish(String(data=json.dumps(relay.status())))

    def on_command(msg: String) -> None:
        try:
            chosen = relay.command(msg.data, time.monotonic())
            node.get_logger().info(f"fault on {chosen}: {msg.data}")
        except ValueError as e:
            node.get_logger().error(f"command refused: {e}")
        publish_status()

    node.create_subscription(String, "/fault_relay/command", on_command, QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))

    def send_due(topic: str, now: float) -> None:
        for data in relay.faults[topic].due(now):
            pubs[topic].publish(data)

    def subscribe(topic: str, msgtype: str) -> None:
        infos = node.get_publishers_info_by_topic(topic)
        if not infos:
            return
        reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT)
        cls = import_msg_type(msgtype)
        pubs[topic] = node.create_publisher(cls, args.prefix + topic, qos)

        def cb(data: bytes) -> None:
            now = time.monotonic()
            relay.faults[topic].push(now, data)
            send_due(topic, now)

        subs.append(node.create_subscription(cls, topic, cb, qos, raw=True))
        node.get_logger().info(f"relaying {topic} -> {args.prefix + topic} ({msgtype})")

    t0 = time.monotonic()
    next_poll = next_status = 0.0
    code = 0
    try:
        while rclpy.ok() and not stop["flag"]:
            now = time.monotonic()
            if now >= next_poll and len(pubs) < len(relay.topics):
                next_poll = now + 0.05
                for name, types in node.get_topic_names_and_types():
                    if name in relay.topics and name not in pubs and node.count_publishers(name):
                        subscribe(name, types[0])
                if not pubs and now - t0 > args.discovery_timeout:
                    node.get_logger().error(f"none of {relay.topics} has a publisher after {args.discovery_timeout} s")
                    code = 1
                    break
            for topic in pubs:
                send_due(topic, now)
            if now >= next_status:
                publish_status()
                next_status = now + 0.5
            soonest = min((relay.faults[t].next_due for t in pubs), default=float("inf"))
            rclpy.spin_once(node, timeout_sec=min(0.02, max(0.0, soonest - time.monotonic())))
    finally:
        node.get_logger().info("relayed: " + json.dumps({t: f.total.as_dict() for t, f in relay.faults.items()}))
        node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
