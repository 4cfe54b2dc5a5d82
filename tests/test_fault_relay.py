"""The fault relay's injectors (``anymal_prior_sim.fault_relay``): ROS-free, then the node between
two processes' topics."""

import json

import numpy as np
import pytest

from anymal_prior_sim.fault_relay import BLOCK, DropPattern, Fault, Relay, TopicFault, parse_command


@pytest.mark.parametrize("share", [0.0, 0.1, 0.3, 0.25, 0.5, 1.0, 0.07])
def test_drop_pattern_drops_exactly_the_share_of_every_block(share):
    pattern = DropPattern(share, np.random.default_rng(3))
    drops = np.array([pattern.drop() for _ in range(50 * BLOCK)])
    for n in range(BLOCK, len(drops) + 1, BLOCK):  # every whole number of blocks: the share, to one message
        assert abs(drops[:n].sum() - share * n) < 1.0, (n, drops[:n].sum())
    if share in (0.1, 0.3, 0.25, 0.5):  # whole messages a block: exactly that many in each block
        assert (drops.reshape(-1, BLOCK).sum(axis=1) == round(share * BLOCK)).all()


def test_drop_pattern_is_seeded_and_not_periodic():
    p1, p2, p3 = (DropPattern(0.1, np.random.default_rng(s)) for s in (7, 7, 8))
    s1, s2, s3 = ([p.drop() for _ in range(200)] for p in (p1, p2, p3))
    assert s1 == s2 and s1 != s3
    where = np.flatnonzero(s1)
    assert len(set(np.diff(where))) > 1, "dropped at a fixed period"


def test_drop_share_outside_0_1_is_refused():
    with pytest.raises(ValueError, match="drop share"):
        DropPattern(1.5, np.random.default_rng(0))


def test_topic_fault_passes_drops_and_recovers_after_its_duration():
    f = TopicFault(seed=1)
    f.push(0.0, "a")
    assert f.due(0.0) == ["a"]
    f.configure(Fault(drop=0.3, until=10.0))
    sent = []
    for k in range(200):
        f.push(0.01 * k, k)
        sent += f.due(0.01 * k)
    assert len(sent) == 140 and f.counts.dropped == 60 and sent == sorted(sent)
    f.push(10.0, "after")  # the fault's time is over: passes again
    assert f.due(10.0) == ["after"] and f.counts.dropped == 0 and f.total.dropped == 60


def test_topic_fault_delays_within_bounds_and_keeps_order():
    f = TopicFault(seed=2)
    f.configure(Fault(delay=(0.05, 0.2)))
    out: list[tuple[float, int]] = []
    t = 0.0
    for k in range(100):
        f.push(t, k)
        t += 0.02
    clock = 0.0
    while f.next_due < float("inf"):
        clock = f.next_due
        out += [(clock, k) for k in f.due(clock)]
    assert [k for _, k in out] == list(range(100))
    delays = np.array([tc - 0.02 * k for tc, k in out])
    assert delays.min() >= 0.05 - 1e-9 and delays.max() <= 0.2 + 1e-9  # order kept (waiting on the one before stays within)
    assert np.median(delays) > 0.1


def test_topic_fault_burst_sends_out_of_order_and_duplicates():
    f = TopicFault()
    f.configure(Fault(burst=4))
    out = []
    for k in range(8):
        f.push(0.0, k)
        out += f.due(0.0)
    assert out == [1, 0, 1, 3, 2, 3, 4, 5, 6, 7]
    assert f.counts.reordered == 2 and f.counts.duplicated == 2


def test_relay_commands_pick_topics_and_refuse_bad_ones():
    r = Relay(["/joint_states", "/odom", "/clock"], seed=0)
    assert r.command(json.dumps({"topics": ["/clock"], "drop": 1.0, "duration_s": 3}), now=5.0) == ["/clock"]
    assert r.faults["/clock"].fault.until == 8.0 and r.faults["/odom"].fault.passthrough
    assert r.command('{"drop": 0.1}', 0.0) == ["/joint_states", "/odom", "/clock"]
    for bad, why in [("[]", "JSON object"), ("{", "not JSON"), ('{"topics": ["/tf"]}', "topics"), ('{"drop": 2}', "drop"),
                     ('{"delay": [0.3, 0.1]}', "delay"), ('{"speed": 1}', "unknown keys")]:
        with pytest.raises(ValueError, match=why):
            r.command(bad, 0.0)
    # independent drop patterns per topic (a joint state and its odometry are not dropped together)
    a = [r.faults["/joint_states"].pattern.drop() for _ in range(100)]
    b = [r.faults["/odom"].pattern.drop() for _ in range(100)]
    assert sum(a) == sum(b) == 10 and a != b
    assert json.loads(json.dumps(r.status()))["/clock"]["fault"]["drop"] == 0.1


def test_parse_command_duration_zero_lasts_until_the_next():
    _, fault = parse_command('{"drop": 0.5}', ["/odom"], now=1.0)
    assert fault.until == float("inf")


def test_the_relay_node_passes_then_drops_exactly_the_share_asked_for():
    import time

    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    from anymal_prior_sim.ros_msgs import stamp, to_seconds
    from ros_helpers import Probe, Process, unique_domain_id

    domain = unique_domain_id()
    probe = Probe(domain)
    relay = None
    try:
        pub = probe.node.create_publisher(JointState, "/joint_states", QoSProfile(depth=500, reliability=ReliabilityPolicy.RELIABLE))
        got = probe.collect(JointState, "/relay/joint_states")
        status = probe.collect(String, "/fault_relay/status")
        cmd = probe.node.create_publisher(String, "/fault_relay/command", 10)
        relay = Process("anymal_prior_sim", "fault_relay", ["--topics", "/joint_states", "--seed", "4"], domain)
        k = 0

        def send(n: int) -> None:
            nonlocal k
            for _ in range(n):
                k += 1
                m = JointState()
                m.header.stamp = stamp(0.02 * k)
                pub.publish(m)
                probe.spin_for(0.002)

        # pass-through until the path is up (the relay subscribes once it sees this publisher)
        deadline = time.monotonic() + 30.0
        while not got:
            assert time.monotonic() < deadline, "nothing came through the relay in 30 s:\n" + relay.output()
            send(1)
            probe.spin_for(0.05)
        probe.spin_until(lambda: cmd.get_subscription_count() > 0, 30.0, "the relay's command subscription")
        cmd.publish(String(data='{"drop": 0.1}'))
        probe.spin_until(lambda: status and json.loads(status[-1].data)["/joint_states"]["fault"]["drop"] == 0.1, 10.0,
                         "the relay taking the command")
        first = k + 1
        send(200)
        relayed = lambda: [m for m in got if to_seconds(m.header.stamp) >= 0.02 * first - 1e-9]  # noqa: E731
        probe.spin_until(lambda: json.loads(status[-1].data)["/joint_states"]["counts"]["received"] >= 200, 10.0,
                         "the relay's count of the 200")
        probe.spin_until(lambda: len(relayed()) >= 180, 10.0, "180 of 200 relayed")
        probe.spin_for(0.3)  # none beyond the 180 comes
        stamps = [round(to_seconds(m.header.stamp) / 0.02) for m in relayed()]
        assert len(stamps) == len(set(stamps)) == 180 and stamps == sorted(stamps)
        counts = json.loads(status[-1].data)["/joint_states"]["counts"]
        assert counts["received"] == 200 and counts["dropped"] == 20 and counts["forwarded"] == 180, counts
    finally:
        probe.close()
        out = relay.stop() if relay else ""
    assert "exit code 0" in out, out
