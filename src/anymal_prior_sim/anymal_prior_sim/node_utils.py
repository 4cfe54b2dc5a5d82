"""Shared by our nodes and their monitors: parameters declared from the package YAML and validated,
throttled logging, input silence and subscriptions made again, service calls that survive a lost
response."""

from __future__ import annotations

import array
import os
import time
from typing import Any, Callable, Collection, Hashable, Mapping

from ament_index_python.packages import get_package_share_directory
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from .params import ConfigError, Spec, load_ros_params, validate


def declare_validated(node: Node, package: str, filename: str, schema: Mapping[str, Spec]) -> dict[str, Any]:
    """Defaults come from share/<package>/config/<filename>; overrides from --ros-args win.

    Raises ConfigError naming the key and expected type/range; the node should log it and exit.
    """
    path = os.path.join(get_package_share_directory(package), "config", filename)
    defaults = load_ros_params(path, node.get_name())
    validate(defaults, schema, where=path)  # the shipped file itself must be valid
    values = {}
    for key, default in defaults.items():
        desc = ParameterDescriptor(description=schema[key].doc or schema[key].describe(), dynamic_typing=True)
        value = node.declare_parameter(key, default, desc).value
        values[key] = list(value) if isinstance(value, array.array) else value
    return validate(values, schema, where=f"node '{node.get_name()}'")


class ThrottledLog:
    """Throttle per distinct message, so that one repeated fault does not hide another."""

    def __init__(self, node: Node, period: float = 1.0):
        self.node, self.period = node, period
        self._last: dict[str, float] = {}

    def __call__(self, level: str, text: str) -> None:
        now = time.monotonic()
        if now - self._last.get(text, -1e9) >= self.period:
            self._last[text] = now
            # one call site per severity: rclpy raises "Logger severity cannot be changed between
            # calls" when one line logs at two severities (found by the fuzz test: it killed the
            # bridge's executor thread)
            log = self.node.get_logger()
            if level == "error":
                log.error(text)
            elif level == "warning":
                log.warning(text)
            elif level == "info":
                log.info(text)
            else:
                raise ValueError(f"ThrottledLog: level {level!r}, expected 'error', 'warning' or 'info'")


class InputSilence:
    """Subscribed topics that went quiet while a publisher still offers them. On a real network, and
    after a peer was SIGKILLed (Fast DDS shared memory, docs/faults.md), a node can sit with matched
    publishers and receive nothing; its stale-input stops alone would not say which input is missing
    or that the publisher is still there. Times are steady seconds; ``clock`` is injectable for tests."""

    def __init__(self, topics: list[str], after_s: float, clock: Callable[[], float] = time.monotonic):
        if after_s < 0:
            raise ValueError(f"InputSilence: after_s must be >= 0 (0: off), got {after_s}")
        self.after_s, self.clock = after_s, clock
        self._last: dict[str, float] = {}
        self._ever: dict[str, bool] = {}
        self._offered: dict[str, frozenset] = {}
        for t in topics:
            self.watch(t)

    def watch(self, topic: str) -> None:
        """Watch ``topic`` too; never heard yet, its silence counts from now (the node's start)."""
        self._last[topic], self._ever[topic], self._offered[topic] = self.clock(), False, frozenset()

    @property
    def topics(self) -> list[str]:
        return list(self._last)

    def heard(self, topic: str) -> None:
        self._last[topic] = self.clock()
        self._ever[topic] = True

    def overdue(self, publishers: Mapping[str, Collection[Hashable]]) -> list[tuple[str, str]]:
        """(topic, line) for each topic that ``publishers`` (topic -> the identities of the
        publishers that offer it) says someone offers and that has been silent for ``after_s`` or
        more while the same publishers offered it; [] when off. Silence counts from the last
        message, or from when this set of publishers was first seen here: a publisher that starts
        (a restarted node's) gets ``after_s`` to be matched and to send before its silence counts,
        so a node restarted beside this one is waited for, not subscribed to again as it arrives."""
        if self.after_s <= 0:
            return []
        now, out = self.clock(), []
        for topic in self._last:
            who = frozenset(publishers.get(topic, ()))
            if who != self._offered[topic]:
                self._offered[topic], self._last[topic] = who, now  # nobody, or someone new: count afresh
            elif who and now - self._last[topic] >= self.after_s:
                since = "since its last message" if self._ever[topic] else "never, since it was offered"
                out.append((topic, f"no {topic} for over {self.after_s:g} s ({since}) while {len(who)} publisher(s) offer it: "
                                   f"a transport that delivers nothing (docs/faults.md), or a publisher that stopped"))
        return out

    def restart(self, topic: str) -> None:
        """Count ``topic``'s silence from now (its subscription was made again), without calling it heard."""
        self._last[topic] = self.clock()


class WatchedInputs:
    """A node's input subscriptions, watched for silence and made again when one stays silent.

    A restarted node can sit with matched publishers and receive nothing (Fast DDS shared memory after
    a SIGKILL, docs/faults.md); which side is stuck is not known. So a watched input that has had no
    message for ``after_s`` while a publisher offers it (``InputSilence``) is named in a warning and
    its subscription made again: a new reader that the publishers match afresh, the one remedy open to
    the node itself, at no cost when the topic is merely quiet (its silence then counts afresh, so
    one new subscription every ``after_s``). Each message marks its topic heard before the node's
    callback runs; ``after_s`` 0 watches nothing."""

    def __init__(self, node: Node, after_s: float, warn: Callable[[str, str], None]):
        self.node, self.warn = node, warn
        self.silence = InputSilence([], after_s)
        self._made: dict[str, tuple[Any, Callable, Any, Any]] = {}
        self.renewed: dict[str, int] = {}
        if after_s > 0:
            node.create_timer(max(0.1, after_s / 2), self.check, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def create(self, msg_type: Any, topic: str, callback: Callable, qos: Any, watched: bool = True) -> Any:
        """``node.create_subscription``, the topic watched unless ``watched`` is False."""
        if watched:
            self.silence.watch(topic)
            heard, inner = self.silence.heard, callback

            def callback(msg: Any) -> None:
                heard(topic)
                inner(msg)
        sub = self.node.create_subscription(msg_type, topic, callback, qos)
        self._made[topic], self.renewed[topic] = (msg_type, callback, qos, sub), 0
        return sub

    def renew(self, topic: str) -> Any:
        msg_type, callback, qos, old = self._made[topic]
        self.node.destroy_subscription(old)
        sub = self.node.create_subscription(msg_type, topic, callback, qos)
        self._made[topic] = (msg_type, callback, qos, sub)
        self.renewed[topic] += 1
        return sub

    def publishers(self, topic: str) -> set[tuple[int, ...]]:
        """The endpoint GIDs of ``topic``'s publishers: a restarted publisher is a new one, even where
        the count stays the same (its dead predecessor still offered until its lease ends). The names
        are the subscription's own, after remapping (``--ros-args -r``)."""
        resolved = self._made[topic][3].topic_name
        return {tuple(info.endpoint_gid) for info in self.node.get_publishers_info_by_topic(resolved)}

    def check(self) -> None:
        for topic, line in self.silence.overdue({t: self.publishers(t) for t in self.silence.topics}):
            self.renew(topic)
            self.silence.restart(topic)
            self.warn("warning", f"{line}; subscribed to it again ({self.renewed[topic]} time(s) so far)")


class ServiceTimeout(RuntimeError):
    """No response to any of the requests sent within the timeout."""


def call_resending(client: Any, request: Any, spin: Callable[[], None], timeout: float = 10.0,
                   resend_s: float = 3.0, what: str = "the service") -> Any:
    """The response of an idempotent service.

    A client that has just found a service can lose the response: the server's response writer may
    not have matched the client's response reader yet when it answers, and rmw_fastrtps then drops it
    (ros2/ros2#1253; seen in CI on a loaded machine as a 30 s timeout). So the request goes again every
    ``resend_s`` until a response to any of them comes. ``spin`` processes callbacks for a moment
    (an executor's ``spin_once``, with whatever checks the caller makes between spins)."""
    deadline = time.monotonic() + timeout
    while not client.service_is_ready():
        if time.monotonic() > deadline:
            raise ServiceTimeout(f"timed out after {timeout:g} s waiting for {what} to be offered")
        spin()
    futures: list[Any] = []
    while time.monotonic() < deadline:
        futures.append(client.call_async(request))
        resend = min(deadline, time.monotonic() + resend_s)
        while time.monotonic() < resend:
            done = next((f for f in futures if f.done()), None)
            if done is not None:
                return done.result()
            spin()
    raise ServiceTimeout(f"timed out after {timeout:g} s waiting for the response of {what} "
                         f"({len(futures)} requests sent)")


def ros2_run_path(package: str, executable: str) -> str:
    """Exactly where `ros2 run <package> <executable>` looks: <prefix>/lib/<package>/<executable>."""
    from ament_index_python.packages import get_package_prefix

    return os.path.join(get_package_prefix(package), "lib", package, executable)


def spin_node(make: Callable[[], Node], name: str, fatal: tuple[type[Exception], ...] = (ConfigError,),
              args: list[str] | None = None) -> int:
    """The main of a node spun on the main thread: a construction error in ``fatal`` is logged and
    gives exit code 2; Ctrl-C, SIGTERM and an external shutdown end it cleanly (0).

    Ctrl-C / SIGTERM only ask the spin loop to end (a second one stops at once): raised as
    KeyboardInterrupt wherever the main thread was, it came inside rclpy's conversion of a message
    (take_message) as "RuntimeError: Unable to convert call argument '0'", exit 1 (the fault harness:
    3 policy stops in about 15)."""
    import signal
    import threading

    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    stop = threading.Event()

    def _request_stop(signum: int, frame) -> None:
        if stop.is_set():
            raise KeyboardInterrupt(signal.Signals(signum).name)
        stop.set()

    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _request_stop)
    try:
        node = make()
    except fatal as e:
        kind = "configuration" if isinstance(e, ConfigError) else "load"
        rclpy.logging.get_logger(name).fatal(f"{kind} error: {e}")
        rclpy.try_shutdown()
        return 2
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while rclpy.ok() and not stop.is_set():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown(timeout_sec=5.0)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


__all__ = ["declare_validated", "ConfigError", "InputSilence", "ThrottledLog", "ros2_run_path", "spin_node"]
