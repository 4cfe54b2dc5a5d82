"""Record topics into a rosbag2 bag (mcap or sqlite3): the `ros2 bag record` we can run here.

Subscribes with ``raw=True`` (CDR bytes as received, byte-identical to what rosbags writes) and
matches each topic's offered reliability, so nothing a reliable publisher sends is dropped.
Subscribes to each requested topic as soon as it has a publisher (as `ros2 bag record` does).
Stops on Ctrl-C/SIGTERM, after --duration, or (--until-gone) when every recorded topic lost its
publishers.

Crash safety: every ``--flush-interval`` seconds (default 0.5) all messages received so far are put
in the file as complete records (``bag_io.flush``). A recorder killed outright (SIGKILL, power to
the process gone) therefore loses at most the last flush interval of messages, and
``reindex_bag`` turns what it left into a readable bag.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time

import rclpy
from rclpy.executors import Executor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosbags.rosbag2 import StoragePlugin, Writer

from .bag_io import bag_qos, flush, import_msg_type, typestore_for

DEFAULT_TOPICS = ["/clock", "/joint_states", "/imu/data", "/odom", "/lidar/points", "/elevation_map",
                  "/foot_contacts", "/joint_targets", "/perception/foot_scan", "/perception/sparse_lidar",
                  "/perception/elevation_map", "/policy/state", "/goal_pose", "/cmd_vel", "/policy/motion",
                  "/tf", "/tf_static", "/robot_description", "/perception/markers", "/perception/map_points",
                  "/policy/markers"]


def drain(node: Node, counts: dict[str, int], quiet_s: float = 0.1, limit_s: float = 5.0,
          executor: Executor | None = None) -> None:
    """Take what was already delivered before closing: spin_once runs one callback a call, so spin
    until ``quiet_s`` passes without a message (or ``limit_s``, against a publisher that never stops)."""
    end = time.monotonic() + limit_s
    last, quiet_since = sum(counts.values()), time.monotonic()
    while time.monotonic() < end and time.monotonic() - quiet_since < quiet_s:
        rclpy.spin_once(node, executor=executor, timeout_sec=quiet_s / 4)
        n = sum(counts.values())
        if n != last:
            last, quiet_since = n, time.monotonic()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("output", help="bag directory to create (must not exist)")
    ap.add_argument("--topics", nargs="+", default=DEFAULT_TOPICS)
    ap.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")
    ap.add_argument("--discovery-timeout", type=float, default=10.0, help="[s] give up if no topic appears")
    ap.add_argument("--duration", type=float, default=0.0, help="[s] wall time to record; 0 = until stopped")
    ap.add_argument("--flush-interval", type=float, default=0.5,
                    help="[s] most a crash can lose: everything older is in the file (0 < value <= 60)")
    ap.add_argument("--until-gone", action="store_true", help="stop once all recorded publishers are gone")
    args = ap.parse_args(argv)
    if not 0.0 < args.flush_interval <= 60.0:
        ap.error(f"--flush-interval: expected seconds in (0, 60], got {args.flush_interval}")

    # Ctrl-C and SIGTERM end the loop, which then closes the bag; rclpy's own handler would shut the
    # context down under a spin and lose the messages still queued.
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = Node("bag_recorder")
    stop = {"flag": False}
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.update(flag=True))
    plugin = StoragePlugin.MCAP if args.storage == "mcap" else StoragePlugin.SQLITE3
    writer = Writer(args.output, version=9, storage_plugin=plugin)
    writer.open()
    counts: dict[str, int] = {}
    subs = []

    def subscribe(topic: str, msgtype: str) -> None:
        infos = node.get_publishers_info_by_topic(topic)
        if not infos:  # counted but not yet described (the graph fills in): their QoS decides ours, so next poll
            return
        reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
        # as rosbag2 does: durable when every publisher is, so their kept history (what they published
        # before this recorder discovered them) is recorded too
        durable = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
        conn = writer.add_connection(topic, msgtype, typestore=typestore_for([msgtype]),
                                     offered_qos_profiles=[bag_qos(reliable, transient_local=durable)])

        def cb(data: bytes) -> None:
            writer.write(conn, time.time_ns(), data)
            counts[topic] += 1

        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL if durable else DurabilityPolicy.VOLATILE)
        subs.append(node.create_subscription(import_msg_type(msgtype), topic, cb, qos, raw=True))
        counts[topic] = 0
        node.get_logger().info(f"recording {topic} ({msgtype}, {'reliable' if reliable else 'best effort'}"
                               f"{', transient local' if durable else ''})")

    # Like `ros2 bag record`: poll the graph and subscribe to each requested topic once it has a publisher.
    t0 = time.monotonic()
    next_poll = 0.0
    next_flush = t0 + args.flush_interval
    try:
        while rclpy.ok() and not stop["flag"]:
            now = time.monotonic()
            if now >= next_flush:
                flush(writer)
                next_flush = now + args.flush_interval
            if now >= next_poll and len(counts) < len(args.topics):
                next_poll = now + 0.05
                for name, types in node.get_topic_names_and_types():
                    if name in args.topics and name not in counts and node.count_publishers(name):
                        subscribe(name, types[0])
            if not counts and now - t0 > args.discovery_timeout:
                node.get_logger().error(f"none of {args.topics} has a publisher after {args.discovery_timeout} s")
                return 1
            rclpy.spin_once(node, timeout_sec=0.02)
            if args.duration and now - t0 > args.duration:
                break
            if args.until_gone and counts and not any(node.count_publishers(t) for t in counts):
                break
        drain(node, counts)
    finally:
        writer.close()
        node.get_logger().info(f"wrote {args.output}: " + ", ".join(f"{t}: {n}" for t, n in sorted(counts.items())))
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
