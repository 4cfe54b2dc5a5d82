"""Found by the fault harness: with the policy SIGKILLed mid-walk on flat ground, the bridge held its
last walking target for command_timeout_s (0.5 s) before the default stance, and the robot tipped
over as the stance came (1 of 3 trials). The shipped command_timeout_s is 5 control periods now."""

import numpy as np
from sensor_msgs.msg import JointState

from anymal_prior_sim import robot as R
from anymal_prior_sim.ros_msgs import stamp, to_seconds
from ros_helpers import Probe, Process, bridge_args, unique_domain_id


def test_the_default_stance_comes_within_a_few_periods_of_the_last_target():
    domain = unique_domain_id()
    bridge = Process("anymal_prior_sim", "bridge", bridge_args(mode="realtime", terrain="flat", lidar_enabled=False,
                                                               elevation_map_enabled=False), domain)
    probe = Probe(domain)
    knees = [i for i, n in enumerate(R.JOINT_NAMES) if n.endswith("KFE")]
    crouch = R.DEFAULT_Q.copy()
    crouch[knees] *= 1.3
    try:
        js = probe.collect(JointState, "/joint_states")
        pub = probe.node.create_publisher(JointState, "/joint_targets", 10)
        probe.spin_until(lambda: pub.get_subscription_count() > 0 and len(js) > 5, 60.0, "the bridge")
        # answer every state with the crouch for 1 s of simulation, then fall silent
        t0, answered = to_seconds(js[-1].header.stamp), set()
        while to_seconds(js[-1].header.stamp) < t0 + 1.0:
            t = round(to_seconds(js[-1].header.stamp), 6)
            if t not in answered:
                m = JointState(name=list(R.JOINT_NAMES), position=[float(x) for x in crouch])
                m.header.stamp = stamp(t)
                pub.publish(m)
                answered.add(t)
            probe.executor.spin_once(timeout_sec=0.005)
        t_last = max(answered)
        probe.spin_until(lambda: to_seconds(js[-1].header.stamp) > t_last + 1.0, 30.0, "1 s of silence")
    finally:
        probe.close()
        print(bridge.stop())
    q = {round(to_seconds(m.header.stamp), 6): R.reorder(np.asarray(m.position), m.name)[knees] for m in js}
    q_last = q[min(q, key=lambda s: abs(s - t_last))]
    assert np.abs(q_last - R.DEFAULT_Q[knees]).max() > 0.1, "the knees did not follow the crouch"
    # the knees head back to the default stance: when they have come 0.05 rad back
    back = min(s for s, v in q.items() if s > t_last and np.abs(v - q_last).max() > 0.05)
    assert back - t_last < 0.25, f"the default stance came {back - t_last:.2f} s after the last target"
