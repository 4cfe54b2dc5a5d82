"""Found by the fault harness: a bag recorder that fell behind for more than 10 control periods (CPU
starved on a loaded machine, here frozen with SIGSTOP) lost every state topic's messages of those
periods (lost on the way, with the clouds filling its socket buffer, and gone from the bridge's
history of 10 when asked for again). The bridge keeps 2 s of them now."""

import os
import re
import signal

from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState

from anymal_prior_sim import robot as R
from ros_helpers import Probe, Process, bridge_args, unique_domain_id

PERIOD = R.Timing().control_dt


def test_a_recorder_frozen_for_half_a_second_loses_nothing(tmp_path):
    domain = unique_domain_id()
    bag = tmp_path / "bag"
    rec = Process("anymal_prior_sim", "record_bag", [str(bag), "--until-gone", "--discovery-timeout", "30",
                                                     "--topics", "/clock", "/joint_states", "/odom", "/lidar/points"], domain)
    # the clouds (460 kB, 10 Hz) overflow the frozen recorder's socket buffer: state messages are lost
    # on the way and asked for again once it runs, from what the bridge still keeps
    bridge = Process("anymal_prior_sim", "bridge", bridge_args(mode="realtime", terrain="flat", elevation_map_enabled=False), domain)
    probe = Probe(domain)
    try:
        js = probe.collect(JointState, "/joint_states")
        probe.spin_until(lambda: probe.node.count_subscribers("/joint_states") >= 2 and len(js) > 25, 60.0,
                         "the recorder on /joint_states")
        probe.spin_for(0.5)  # recording for a while
        os.kill(rec.proc.pid, signal.SIGSTOP)
        try:
            t0 = len(js)
            probe.spin_until(lambda: len(js) >= t0 + 50, 10.0, "50 periods while the recorder is frozen")
        finally:
            os.kill(rec.proc.pid, signal.SIGCONT)
        t1 = len(js)
        probe.spin_until(lambda: len(js) >= t1 + 25, 10.0, "25 periods more")
    finally:
        probe.close()
        out = bridge.stop()
    assert rec.wait(60) == 0, rec.output()
    last = float(re.findall(r"stopped at sim time ([0-9.]+) s", out)[-1])
    with AnyReader([bag]) as r:
        for topic in ("/clock", "/joint_states", "/odom"):
            conns = [c for c in r.connections if c.topic == topic]
            ks = set()
            for c, _, raw in r.messages(connections=conns):
                m = r.deserialize(raw, c.msgtype)
                s = m.clock if topic == "/clock" else m.header.stamp
                ks.add(round((s.sec + s.nanosec * 1e-9) / PERIOD))
            missing = sorted(set(range(min(ks), round(last / PERIOD) + 1)) - ks)
            assert not missing, f"{topic}: {len(missing)} periods missing: {missing[:20]}"
