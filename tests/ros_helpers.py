"""Helpers for tests that talk ROS: unique domains, ament-index resolution, a probe node that waits."""

from __future__ import annotations

import itertools
import os
import pathlib
import signal
import subprocess
import tempfile
import time
from typing import Any, Callable

import rclpy
from anymal_prior_sim import node_utils
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy

_ids = itertools.count()


def unique_domain_id() -> int:
    """A ROS_DOMAIN_ID in 1..100 unlikely to be shared with a parallel run (ids above 232 crash)."""
    return 1 + (os.getpid() * 13 + next(_ids)) % 100


def ros2_run_path(package: str, executable: str) -> str:
    """Where `ros2 run` looks (``node_utils.ros2_run_path``), asserted to be an executable."""
    path = node_utils.ros2_run_path(package, executable)
    assert os.path.isfile(path) and os.access(path, os.X_OK), f"{path} is not an executable"
    return path


def ros_env(domain_id: int) -> dict[str, str]:
    """The environment of a test's nodes: its own domain, discovery on this host only. Kept on
    LOCALHOST rather than the stack's profile (``demo.stack_env``): these nodes send no full-size
    clouds to a subscriber that stops reading, the case the profile's 8 MiB segment is for, and
    LOCALHOST keeps a test's discovery off the network; the tests of the profile itself
    (test_fault_dds_profile.py, test_fault_trial.py) start their processes with ``demo.stack_env``."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return env


class Process:
    """A node started as `ros2 run` would, output captured to a file; stopped with SIGINT."""

    def __init__(self, package: str, executable: str, args: list[str], domain_id: int):
        self.log = tempfile.NamedTemporaryFile("w+", suffix=f".{executable}.log", delete=False)
        self.proc = subprocess.Popen([ros2_run_path(package, executable), *args], env=ros_env(domain_id),
                                     stdout=self.log, stderr=subprocess.STDOUT, text=True)

    def output(self) -> str:
        return pathlib.Path(self.log.name).read_text()

    def wait(self, timeout: float) -> int:
        return self.proc.wait(timeout=timeout)

    def stop(self, timeout: float = 15.0) -> str:
        """SIGINT, as Ctrl-C would; the output ends with a harness line giving the exit code."""
        note = ""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
                note = f" (no exit within {timeout:g} s of SIGINT: killed)"
        return self.output() + f"\n[harness] exit code {self.proc.returncode}{note}\n"

    @property
    def returncode(self) -> int | None:
        return self.proc.poll()


def bridge_args(**params: Any) -> list[str]:
    out = ["--ros-args"]
    for k, v in params.items():
        out += ["-p", f"{k}:={str(v).lower() if isinstance(v, bool) else v}"]
    return out


class Probe:
    """An in-process node on its own context and domain; every wait has a timeout."""

    def __init__(self, domain_id: int, name: str = "test_probe"):
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.ctx)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)

    def collect(self, msg_type: type, topic: str, reliable: bool = True, depth: int = 1000) -> list:
        box: list = []
        qos = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT)
        self.node.create_subscription(msg_type, topic, box.append, qos)
        return box

    def spin_until(self, predicate: Callable[[], bool], timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out after {timeout} s waiting for {what}")
            self.executor.spin_once(timeout_sec=0.02)

    def spin_for(self, seconds: float) -> None:
        """Keep processing callbacks for a while (observing, not waiting for an event)."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.02)

    def call(self, srv_type: type, name: str, request: Any, timeout: float = 10.0, resend_s: float = 3.0) -> Any:
        """The service's response, the request sent again every ``resend_s`` until one comes (for
        the idempotent services of our nodes; node_utils.call_resending says why)."""
        client = self.node.create_client(srv_type, name)
        try:
            return node_utils.call_resending(client, request, lambda: self.executor.spin_once(timeout_sec=0.02),
                                             timeout, resend_s, f"service {name}")
        except node_utils.ServiceTimeout as e:
            raise AssertionError(str(e)) from None

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)
