"""Found by the fault harness: a node spun by ``node_utils.spin_node`` (policy, perception) that got
Ctrl-C while rclpy converted an incoming message exited 1 with "RuntimeError: Unable to convert call
argument '0' to Python object" (the KeyboardInterrupt, raised inside pybind11's conversion in
take_message), 3 policy stops in about 15. Ctrl-C now only asks the spin loop to end: whatever the
executor is in (a callback, a message's conversion) finishes, then the node shuts down and exits 0."""

import subprocess
import sys
import textwrap

from ros_helpers import ros_env, unique_domain_id

NODE = textwrap.dedent("""
    import signal, sys
    from rclpy.node import Node
    from anymal_prior_sim.node_utils import spin_node

    class Node1(Node):
        def __init__(self):
            super().__init__("sigint_probe")
            self.create_timer(0.05, self.tick)

        def tick(self):
            signal.raise_signal(signal.{sig})  # as if Ctrl-C came in the middle of the executor's work
            print("the callback ran to its end", flush=True)

    sys.exit(spin_node(Node1, "sigint_probe"))
""")


def _run(sig: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", NODE.format(sig=sig)], env=ros_env(unique_domain_id()),
                          capture_output=True, text=True, timeout=60)


def test_ctrl_c_inside_the_executors_work_lets_it_finish_and_exits_0():
    out = _run("SIGINT")
    assert out.returncode == 0, out.stdout + out.stderr
    assert "the callback ran to its end" in out.stdout, out.stdout + out.stderr
    assert "Traceback" not in out.stderr, out.stderr


def test_sigterm_likewise():
    out = _run("SIGTERM")
    assert out.returncode == 0 and "the callback ran to its end" in out.stdout, out.stdout + out.stderr
