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
from rclpy.duration import Duration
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
    ap.add_argument("--node", default="anymal_prior_policy",
                    help="the node that must have the goal (other /goal_pose subscribers, a bag recorder say, do not count)")
    args, ros_args = ap.parse_known_args(argv)
    if not all(math.isfinite(v) for v in (args.x, args.y, args.yaw)):
        print("send_goal: x, y and yaw must be finite", file=sys.stderr)
        return 2
    rclpy.init(args=[sys.argv[0], *ros_args])
    node = rclpy.create_node("send_goal")
    pub = node.create_publisher(PoseStamped, "/goal_pose", QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
    def ready() -> bool:
        """The policy node subscribes, and this publisher is matched with every subscription the
        graph shows: a recorder that subscribed first made the count non-zero before the policy
        node was matched, and the goal was lost (seen in `make demo`)."""
        subs = node.get_subscriptions_info_by_topic("/goal_pose")
        return any(i.node_name == args.node for i in subs) and pub.get_subscription_count() >= len(subs)

    deadline = time.monotonic() + args.timeout
    while not ready() and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    if not ready():
        print(f"send_goal: node '{args.node}' does not subscribe /goal_pose within {args.timeout:g} s "
              "(is the policy node running?)", file=sys.stderr)
        node.destroy_node()
        rclpy.try_shutdown()
        return 1
    msg = goal_message(args.x, args.y, args.yaw, args.frame)
    msg.header.stamp = node.get_clock().now().to_msg()
    pub.publish(msg)
    # reliable: wait until every matched subscriber acknowledged it before the process exits
    if not pub.wait_for_all_acked(Duration(seconds=max(args.timeout, 1.0))):
        print("send_goal: the goal was published but not acknowledged by every subscriber", file=sys.stderr)
        node.destroy_node()
        rclpy.try_shutdown()
        return 1
    print(f"goal ({args.x:g}, {args.y:g}, yaw {args.yaw:g}) sent in frame {args.frame}")
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
