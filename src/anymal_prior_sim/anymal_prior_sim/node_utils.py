"""Shared by our nodes: parameters declared from the package YAML and validated, throttled logging."""

from __future__ import annotations

import array
import os
import time
from typing import Any, Callable, Mapping

from ament_index_python.packages import get_package_share_directory
from rcl_interfaces.msg import ParameterDescriptor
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


__all__ = ["declare_validated", "ConfigError", "ThrottledLog", "ros2_run_path", "spin_node"]
