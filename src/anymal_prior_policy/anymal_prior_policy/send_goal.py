"""Send one goal to the policy node, for machines without the ``ros2`` CLI.

  ros2 run anymal_prior_policy send_goal X Y [YAW] [--frame odom|base] [--timeout 5]

Publishes a ``geometry_msgs/PoseStamped`` on /goal_pose once a subscriber is there (the policy
node), the same message RViz's goal tool sends. On a stock install the equivalent is
``ros2 topic pub --once /goal_pose geometry_msgs/msg/PoseStamped "{header: {frame_id: odom}, pose: {position: {x: 5.0, y: 0.0}}}"``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import rclpy
from geometry_msgs.msg import PoseStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy


def goal_message(x: float, y: float, yaw: float, frame: str) -> PoseStamped:
    msg = PoseStamped()
    msg.header.frame_id = frame
    msg.pose.position.x, msg.pose.position.y = float(x), float(y)
    msg.pose.orientation.z, msg.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    return msg


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("x", type=float)
    ap.add_argument("y", type=float)
    ap.add_argument("yaw", type=float, nargs="?", default=0.0)
    ap.add_argument("--frame", choices=("odom", "base"), default="odom")
    ap.add_argument("--timeout", type=float, default=5.0, help="wait this long for the policy node [s]")
    args, ros_args = ap.parse_known_args(argv)
    if not all(math.isfinite(v) for v in (args.x, args.y, args.yaw)):
        print("send_goal: x, y and yaw must be finite", file=sys.stderr)
        return 2
    rclpy.init(args=[sys.argv[0], *ros_args])
    node = rclpy.create_node("send_goal")
    pub = node.create_publisher(PoseStamped, "/goal_pose", QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
    deadline = time.monotonic() + args.timeout
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    if pub.get_subscription_count() == 0:
        print(f"send_goal: no subscriber on /goal_pose within {args.timeout:g} s (is the policy node running?)", file=sys.stderr)
        node.destroy_node()
        rclpy.try_shutdown()
        return 1
    msg = goal_message(args.x, args.y, args.yaw, args.frame)
    msg.header.stamp = node.get_clock().now().to_msg()
    pub.publish(msg)
    # let the reliable transport deliver it before the process exits
    end = time.monotonic() + 0.3
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    print(f"goal ({args.x:g}, {args.y:g}, yaw {args.yaw:g}) sent in frame {args.frame}")
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
