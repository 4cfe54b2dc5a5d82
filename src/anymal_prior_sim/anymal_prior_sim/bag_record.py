"""Record topics into a rosbag2 bag (mcap or sqlite3): the `ros2 bag record` we can run here.

Subscribes with ``raw=True`` (CDR bytes as received, byte-identical to what rosbags writes) and
matches each topic's offered reliability, so nothing a reliable publisher sends is dropped.
Stops on Ctrl-C, after --duration, or (--until-gone) when every recorded topic lost its publishers.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time

import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosbags.rosbag2 import StoragePlugin, Writer

from .bag_io import bag_qos, import_msg_type, typestore_for

DEFAULT_TOPICS = ["/clock", "/joint_states", "/imu/data", "/odom", "/lidar/points", "/elevation_map",
                  "/foot_contacts", "/joint_targets"]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("output", help="bag directory to create (must not exist)")
    ap.add_argument("--topics", nargs="+", default=DEFAULT_TOPICS)
    ap.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")
    ap.add_argument("--discovery-timeout", type=float, default=10.0, help="[s] wait for at least one topic")
    ap.add_argument("--duration", type=float, default=0.0, help="[s] wall time to record; 0 = until stopped")
    ap.add_argument("--until-gone", action="store_true", help="stop once all recorded publishers are gone")
    args = ap.parse_args(argv)

    rclpy.init()
    node = Node("bag_recorder")
    stop = {"flag": False}
    signal.signal(signal.SIGTERM, lambda *_: stop.update(flag=True))
    deadline = time.monotonic() + args.discovery_timeout
    found: dict[str, str] = {}
    while time.monotonic() < deadline and len(found) < len(args.topics):
        rclpy.spin_once(node, timeout_sec=0.1)
        for name, types in node.get_topic_names_and_types():
            if name in args.topics and node.get_publishers_info_by_topic(name):
                found[name] = types[0]
        if found and time.monotonic() > deadline - args.discovery_timeout + 2.0:
            break  # give stragglers two seconds once something is there
    if not found:
        node.get_logger().error(f"none of {args.topics} has a publisher after {args.discovery_timeout} s")
        return 1
    missing = sorted(set(args.topics) - set(found))
    if missing:
        node.get_logger().warning(f"not recording topics without publishers: {missing}")

    store = typestore_for(list(found.values()))
    plugin = StoragePlugin.MCAP if args.storage == "mcap" else StoragePlugin.SQLITE3
    writer = Writer(args.output, version=9, storage_plugin=plugin)
    writer.open()
    counts = {t: 0 for t in found}
    subs = []
    for topic, msgtype in found.items():
        reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE
                       for i in node.get_publishers_info_by_topic(topic))
        conn = writer.add_connection(topic, msgtype, typestore=store, offered_qos_profiles=[bag_qos(reliable)])

        def cb(data: bytes, conn=conn, topic=topic) -> None:
            writer.write(conn, time.time_ns(), data)
            counts[topic] += 1

        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT)
        subs.append(node.create_subscription(import_msg_type(msgtype), topic, cb, qos, raw=True))
    node.get_logger().info(f"recording {sorted(found)} to {args.output} ({args.storage})")
    t0 = time.monotonic()
    try:
        while rclpy.ok() and not stop["flag"]:
            rclpy.spin_once(node, timeout_sec=0.1)
            if args.duration and time.monotonic() - t0 > args.duration:
                break
            if args.until_gone and not any(node.count_publishers(t) for t in found):
                for _ in range(20):  # drain what is already delivered
                    rclpy.spin_once(node, timeout_sec=0.01)
                break
    except KeyboardInterrupt:
        pass
    finally:
        writer.close()
        node.get_logger().info("recorded " + ", ".join(f"{t}: {n}" for t, n in sorted(counts.items())))
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
