"""Found by the fault harness: a Ctrl-C that reached the bridge while it published a period stopped
it there, after /clock and before the rest of that period's state (no bag could hold a joint state
the bridge never sent). The period in progress is now finished first."""

import signal

import rclpy

from anymal_prior_sim import bridge_node
from ros_helpers import bridge_args, unique_domain_id


def test_a_sigint_during_a_period_lets_the_period_go_out_whole():
    rclpy.init(args=bridge_args(mode="fast", terrain="flat", lidar_enabled=False, elevation_map_enabled=False),
               domain_id=unique_domain_id(), signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    old = {s: signal.signal(s, bridge_node._interrupt) for s in (signal.SIGINT, signal.SIGTERM)}
    stop = getattr(bridge_node, "STOP", None)  # (the code before the fix had none: the test then shows the torn period)
    if stop is not None:
        stop.clear()
    node = bridge_node.SimBridge()
    executor = rclpy.executors.SingleThreadedExecutor()
    executor.add_node(node)
    counts = {}

    def counting(name, pub, then=None):
        publish = pub.publish
        counts[name] = 0

        def wrapped(msg):
            publish(msg)
            counts[name] += 1
            if then:
                then()
        pub.publish = wrapped

    # the signal arrives right after the 20th odometry went out: in the middle of a period
    counting("clock", node.pub_clock)
    counting("joints", node.pub_joints)
    counting("odom", node.pub_odom, lambda: counts["odom"] == 20 and signal.raise_signal(signal.SIGINT))
    counting("imu", node.pub_imu)
    counting("contacts", node.pub_contacts)
    interrupted = False
    try:
        node.run(executor)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        executor.shutdown(timeout_sec=5.0)
        node.spinner.join(timeout=5.0)
        node.destroy_node()
        rclpy.try_shutdown()
        for s, h in old.items():
            signal.signal(s, h)
        if stop is not None:
            stop.clear()
    assert counts["odom"] >= 20, counts
    assert len(set(counts.values())) == 1, f"a period published in part: {counts}"
    assert not interrupted, "the first signal should end the loop, not raise inside it"
