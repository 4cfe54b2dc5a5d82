"""Replay a rosbag2 bag (mcap or sqlite3) with its original timing: the `ros2 bag play` we can run here."""

from __future__ import annotations

import argparse
import sys
import time

import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from .bag_io import BagError, bag_messages, import_msg_type, open_bag


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("bag")
    ap.add_argument("--topics", nargs="+", default=None, help="only these topics")
    ap.add_argument("--rate", type=float, default=1.0, help="playback speed factor (0: as fast as possible)")
    ap.add_argument("--wait-subscribers", type=float, default=0.0,
                    help="[s] wait up to this long for a subscriber on every played topic first")
    args = ap.parse_args(argv)

    try:
        reader = open_bag(args.bag)
    except BagError as e:
        print(f"play_bag: {e}", file=sys.stderr)
        return 1
    rclpy.init()
    node = Node("bag_player")
    n = 0
    try:
        conns = [c for c in reader.connections if args.topics is None or c.topic in args.topics]
        if not conns:
            node.get_logger().error(f"no matching topics in {args.bag}: {[c.topic for c in reader.connections]}")
            return 1
        pubs = {}
        for c in conns:
            qos = c.ext.offered_qos_profiles
            reliable = not qos or qos[0].reliability.name != "BEST_EFFORT"
            pubs[c.id] = node.create_publisher(import_msg_type(c.msgtype), c.topic, QoSProfile(
                depth=100, reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT))
        deadline = time.monotonic() + args.wait_subscribers
        while time.monotonic() < deadline and not all(p.get_subscription_count() for p in pubs.values()):
            rclpy.spin_once(node, timeout_sec=0.05)
        t_bag0, t_wall0, n = None, time.monotonic(), 0
        for conn, t, data in bag_messages(reader, conns, args.bag):
            if t_bag0 is None:
                t_bag0 = t
            if args.rate > 0:
                wait = (t - t_bag0) * 1e-9 / args.rate - (time.monotonic() - t_wall0)
                if wait > 0:
                    time.sleep(wait)  # pacing to the recorded timeline
            pubs[conn.id].publish(bytes(data))
            n += 1
        node.get_logger().info(f"played {n} messages from {args.bag}")
    except BagError as e:
        node.get_logger().error(str(e))
        return 1
    except KeyboardInterrupt:
        node.get_logger().info(f"interrupted after {n} messages")
        return 130
    finally:
        reader.close()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
