"""Recording the bridge into rosbag2 bags (mcap and sqlite3) and replaying them."""

import numpy as np
import pytest
from rclpy.duration import Duration
from rosbags.rosbag2 import Reader
from sensor_msgs.msg import JointState

from anymal_prior_sim import robot as R
from anymal_prior_sim.bag_io import typestore_for
from ros_helpers import Probe, Process, bridge_args, unique_domain_id


# the bridge's run: long enough that the recorder finds its topics while it runs, also on a machine
# just out of bootstrap (a 2 s run left one sqlite3 bag in a fresh-clone CI with /clock alone)
RUN_S = 6.0


@pytest.fixture(scope="module", params=["mcap", "sqlite3"])
def recorded(request, tmp_path_factory):
    domain = unique_domain_id()
    bag = tmp_path_factory.mktemp("bags") / f"run_{request.param}"
    rec = Process("anymal_prior_sim", "record_bag",
                  [str(bag), "--until-gone", "--storage", request.param, "--discovery-timeout", "30"], domain)
    bridge = Process("anymal_prior_sim", "bridge",
                     bridge_args(mode="realtime", terrain="boxes", duration_s=RUN_S), domain)
    assert bridge.wait(60) == 0, bridge.output()
    assert rec.wait(60) == 0, rec.output()
    return bag


def test_bag_holds_every_topic_and_deserialises(recorded):
    with Reader(recorded) as reader:
        by_topic = {c.topic: c for c in reader.connections}
        assert {"/clock", "/joint_states", "/imu/data", "/odom", "/lidar/points", "/elevation_map",
                "/foot_contacts"} <= set(by_topic)
        store = typestore_for([c.msgtype for c in reader.connections])
        # 50 joint states a second at 50 Hz; those before the recorder's discovery of the bridge
        # (seconds on a loaded machine) go by unrecorded, but from the first recorded one on none
        # is missing, up to the bridge's last
        stamps = []
        for conn, _, raw in reader.messages(connections=[by_topic["/joint_states"]]):
            js = store.deserialize_cdr(raw, conn.msgtype)
            assert list(js.name) == list(R.JOINT_NAMES)
            stamps.append(js.header.stamp.sec + 1e-9 * js.header.stamp.nanosec)
        assert len(stamps) >= 5, stamps
        np.testing.assert_allclose(np.diff(stamps), 0.02, atol=1e-6)
        assert stamps[-1] == pytest.approx(RUN_S, abs=0.021)
        for conn, _, raw in reader.messages(connections=[by_topic["/elevation_map"]]):
            em = store.deserialize_cdr(raw, conn.msgtype)
            assert em.heights.shape == (em.size_x * em.size_y,) and np.isfinite(em.heights).all()
        assert "reliable" not in str(by_topic["/lidar/points"].ext.offered_qos_profiles[0].reliability).lower()


def test_replay_publishes_what_was_recorded(recorded):
    with Reader(recorded) as reader:
        n = next(c.msgcount for c in reader.connections if c.topic == "/joint_states")
    domain = unique_domain_id()
    probe = Probe(domain)
    try:
        got = probe.collect(JointState, "/joint_states")
        player = Process("anymal_prior_sim", "play_bag",
                         [str(recorded), "--topics", "/joint_states", "--rate", "4", "--wait-subscribers", "20"], domain)
        probe.spin_until(lambda: len(got) >= n, 30.0, f"{n} replayed /joint_states")
        assert player.wait(30) == 0
        assert list(got[0].name) == list(R.JOINT_NAMES)
    finally:
        probe.close()


def test_ctrl_c_keeps_every_message_received(tmp_path):
    """A user stops `record_bag` with Ctrl-C right after the last message: the bag holds them all."""
    domain = unique_domain_id()
    bag = tmp_path / "ctrl_c"
    probe = Probe(domain)
    rec = None
    try:
        pub = probe.node.create_publisher(JointState, "/joint_states", 1000)  # reliable; keeps all 200 until acked
        rec = Process("anymal_prior_sim", "record_bag", [str(bag), "--topics", "/joint_states"], domain)
        probe.spin_until(lambda: pub.get_subscription_count() > 0, 30.0, "the recorder's subscription")
        for i in range(200):
            msg = JointState(name=list(R.JOINT_NAMES), position=[float(i)] * 12)
            msg.header.stamp.sec = i
            pub.publish(msg)
        assert pub.wait_for_all_acked(Duration(seconds=30.0)), "the recorder never acknowledged all 200"
        out = rec.stop()  # SIGINT with all 200 delivered, not necessarily yet taken by the recorder
        assert rec.returncode == 0, out
    finally:
        probe.close()
    with Reader(bag) as reader:
        [conn] = reader.connections
        store = typestore_for([conn.msgtype])
        secs = [store.deserialize_cdr(raw, conn.msgtype).header.stamp.sec for _, _, raw in reader.messages()]
    assert secs == list(range(200)), out


def test_stop_takes_every_message_already_delivered():
    """Stopping with a backlog (all 200 delivered, none taken): ``drain`` takes them all, not one
    callback per spin for a fixed number of spins."""
    import time

    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from anymal_prior_sim.bag_record import drain

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=unique_domain_id())
    try:
        rec = rclpy.create_node("drain_rec", context=ctx)
        src = rclpy.create_node("drain_src", context=ctx)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        counts = {"/t": 0}
        rec.create_subscription(JointState, "/t", lambda _: counts.update({"/t": counts["/t"] + 1}), qos, raw=True)
        pub = src.create_publisher(JointState, "/t", qos)
        deadline = time.monotonic() + 30.0
        while pub.get_subscription_count() == 0:
            assert time.monotonic() < deadline, "no discovery in 30 s"
            time.sleep(0.01)  # polling discovery, which runs on DDS threads
        for i in range(200):
            pub.publish(JointState(name=["a"], position=[float(i)]))
        assert pub.wait_for_all_acked(Duration(seconds=30.0))
        executor = rclpy.executors.SingleThreadedExecutor(context=ctx)
        executor.add_node(rec)
        drain(rec, counts, executor=executor)
        assert counts["/t"] == 200
    finally:
        rclpy.shutdown(context=ctx)
