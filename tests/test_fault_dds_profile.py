"""The stack's DDS transports take effect. Found by the fault harness: with Fast DDS's shared-memory
segment of 512 KiB (each process sends everything through its own), a full-size LiDAR cloud fills
most of the bridge's; once a subscriber stopped reading (frozen, or killed and restarted) the clouds
reached no subscriber any more. The stack runs on the shipped profile (an 8 MiB segment); this checks,
in a process started with the stack's environment (``demo.stack_env``), that its segment is that size,
and that under ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (what the stack ran on before) rmw_fastrtps
puts in its own 512 KiB segment whatever FASTDDS_BUILTIN_TRANSPORTS says."""

import json
import pathlib
import subprocess
import sys

from ros_helpers import unique_domain_id

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "scripts"))
import demo  # noqa: E402

MIB = 1 << 20
# a node, then the sizes of the shared-memory segments it maps (Fast DDS names them fastrtps_<16 hex>;
# fastrtps_port<N> are the ports), and whether it hears itself on a topic
CHILD = r"""
import json, os, re, time
import rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node("dds_profile_probe")
got = []
node.create_subscription(String, "/dds_profile_probe", got.append, 10)
pub = node.create_publisher(String, "/dds_profile_probe", 10)
end = time.monotonic() + 10.0
while not got and time.monotonic() < end:
    pub.publish(String(data="x"))
    rclpy.spin_once(node, timeout_sec=0.1)
maps = {line.split()[-1] for line in open("/proc/self/maps") if "/dev/shm/fastrtps_" in line}
segments = sorted(os.path.getsize(m) for m in maps if re.fullmatch(r"/dev/shm/fastrtps_[0-9a-f]{16}", m))
print(json.dumps({"segments": segments, "heard": bool(got)}))
node.destroy_node()
rclpy.shutdown()
"""


def _probe(transports: str, **extra: str) -> dict:
    env = dict(demo.stack_env(unique_domain_id(), transports), **extra)
    out = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_the_stack_sends_through_the_profiles_8_mib_segment():
    r = _probe("profile")
    assert r["heard"], r
    assert len(r["segments"]) == 1 and r["segments"][0] >= 8 * MIB, r  # one transport, the profile's


def test_under_localhost_discovery_rmw_fastrtps_puts_in_its_own_512_kib_segment():
    r = _probe("localhost", FASTDDS_BUILTIN_TRANSPORTS="UDPv4")
    assert r["heard"], r
    assert r["segments"] and max(r["segments"]) < MIB, r


def test_fastdds_builtin_transports_takes_effect_outside_localhost_discovery():
    r = _probe("UDPv4")
    assert r["heard"], r
    assert r["segments"] == [], r  # UDP alone: no shared memory
