"""Inputs that go quiet while a publisher still offers them are named in the node's log
(``node_utils.InputSilence``) and subscribed to again (``node_utils.WatchedInputs``): the
case the fault harness met after a SIGKILLed perception node came back and received nothing, with
the bridge still publishing (docs/faults.md)."""

import pytest
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from anymal_prior_sim import robot as R
from anymal_prior_sim.node_utils import InputSilence
from anymal_prior_sim.ros_msgs import stamp
from ros_helpers import Probe, Process, unique_domain_id
from test_bridge_ros import DISCOVERY


def _lines(s: InputSilence, publishers: dict) -> list[str]:
    return [line for _, line in s.overdue(publishers)]


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


BRIDGE = {"bridge"}  # publisher identities (WatchedInputs passes endpoint GIDs)


def test_silent_names_only_quiet_topics_that_have_publishers():
    clock = Clock()
    s = InputSilence(["/a", "/b", "/c"], 2.0, clock)
    assert _lines(s, {"/a": BRIDGE, "/b": BRIDGE}) == []  # first seen offered now; /c: nobody offers it yet
    clock.t += 1.9
    assert _lines(s, {"/a": BRIDGE, "/b": BRIDGE}) == []
    clock.t += 0.2
    s.heard("/b")
    lines = _lines(s, {"/a": BRIDGE, "/b": BRIDGE, "/c": BRIDGE})
    assert len(lines) == 1 and lines[0].startswith("no /a for over 2 s (never, since it was offered) while 1 publisher(s)")
    clock.t += 1.9  # /c: its silence counts from the check that first found it offered
    assert [l.split()[1] for l in _lines(s, {"/a": BRIDGE, "/b": BRIDGE, "/c": BRIDGE})] == ["/a"]
    clock.t += 0.2
    lines = _lines(s, {"/a": BRIDGE, "/b": BRIDGE, "/c": BRIDGE})
    assert [l.split()[1] for l in lines] == ["/a", "/b", "/c"]
    assert "since its last message" in lines[1]


def test_a_restarted_publisher_gets_its_own_wait_before_its_silence_counts():
    """The fault harness's perception kills (docs/faults.md): the killed node's publisher stays
    offered until its lease ends and the restarted one appears beside it or in its place. The
    policy, counting from the dead one's last message, subscribed again just as the new one came."""
    clock = Clock()
    s = InputSilence(["/scan"], 2.0, clock)
    old, new = {"perception-1"}, {"perception-2"}
    assert _lines(s, {"/scan": old}) == []
    s.heard("/scan")
    clock.t += 1.5  # killed 1.5 s ago; the restarted node's publisher appears beside the dead one
    assert _lines(s, {"/scan": old | new}) == []
    clock.t += 1.5  # 3 s since the last message, 1.5 s since the new publisher came: waited for
    assert _lines(s, {"/scan": old | new}) == []
    clock.t += 0.6
    (line,) = _lines(s, {"/scan": old | new})
    assert "while 2 publisher(s) offer it" in line and "since its last message" in line
    s.restart("/scan")
    clock.t += 1.5  # the dead one's lease ended: the same count as at the start, another publisher
    assert _lines(s, {"/scan": new}) == []
    clock.t += 1.9
    assert _lines(s, {"/scan": new}) == []
    clock.t += 0.2
    assert len(_lines(s, {"/scan": new})) == 1


def test_restart_counts_a_topics_silence_afresh_without_calling_it_heard():
    clock = Clock()
    s = InputSilence(["/a", "/b"], 2.0, clock)
    assert s.overdue({"/a": BRIDGE, "/b": BRIDGE}) == []
    clock.t += 2.5
    assert [t for t, _ in s.overdue({"/a": BRIDGE, "/b": BRIDGE})] == ["/a", "/b"]
    s.restart("/a")  # its subscription was made again
    clock.t += 1.0
    assert [t for t, _ in s.overdue({"/a": BRIDGE, "/b": BRIDGE})] == ["/b"]
    clock.t += 1.0
    (topic, line), _ = s.overdue({"/a": BRIDGE, "/b": BRIDGE})
    assert topic == "/a" and "(never, since it was offered)" in line  # still never heard


def test_zero_turns_it_off_and_negative_is_an_error():
    clock = Clock()
    s = InputSilence(["/a"], 0.0, clock)
    clock.t += 1e6
    assert _lines(s, {"/a": BRIDGE}) == []
    with pytest.raises(ValueError, match="after_s"):
        InputSilence(["/a"], -1.0)


def test_perception_node_logs_an_offered_input_that_sends_nothing_and_subscribes_to_it_again():
    domain = unique_domain_id()
    proc = Process("anymal_prior_policy", "perception", ["--ros-args", "-p", "input_silence_s:=0.5"], domain)
    probe = Probe(domain)
    try:
        js_pub = probe.node.create_publisher(JointState, "/joint_states", 10)
        odom_pub = probe.node.create_publisher(Odometry, "/odom", 10)  # offered, never sent
        probe.spin_until(lambda: js_pub.get_subscription_count() and odom_pub.get_subscription_count(), DISCOVERY,
                         "perception discovery")
        js = JointState(name=list(R.JOINT_NAMES), position=R.DEFAULT_Q.tolist())
        js.header.stamp = stamp(1.0)

        def send_joints(seconds: float) -> None:  # /joint_states keeps coming: it must not be named
            for _ in range(int(seconds / 0.05)):
                js_pub.publish(js)
                probe.spin_for(0.05)

        send_joints(1.0)  # past the start, when both were offered and neither had sent yet
        flowing = len(proc.output())

        def warned_again() -> bool:
            send_joints(0.1)
            return "no /odom for over 0.5 s" in proc.output()[flowing:]

        probe.spin_until(warned_again, 20.0, "the node's warning about /odom")
        probe.spin_until(lambda: warned_again() and "subscribed to it again (2 time(s)" in proc.output(), 20.0,
                         "a second renewal of /odom (every input_silence_s while it stays silent)")
        late = proc.output()[flowing:]

        def send_both(seconds: float) -> None:  # /odom comes now: the renewed subscription must hear it
            for _ in range(int(seconds / 0.05)):
                js_pub.publish(js)
                odom_pub.publish(Odometry())
                probe.spin_for(0.05)

        send_both(1.0)  # a warning already on its way may still be logged
        heard_from = len(proc.output())
        send_both(2.0)  # four times input_silence_s
        after = proc.output()[heard_from:]
    finally:
        probe.close()
        out = proc.stop()
    assert "no /odom for over 0.5 s (never, since it was offered) while 1 publisher(s) offer it" in out, out
    assert "subscribed to it again (1 time(s) so far)" in out, out
    assert "no /joint_states" not in late and "no /elevation_map" not in out, out  # heard / nobody offers it
    assert "no /odom" not in after, after  # the subscription made again receives
    assert "exit code 0" in out, out


def test_policy_node_subscribes_again_to_an_offered_sensor_input_that_sends_nothing():
    from anymal_prior_msgs.msg import FootHeightScan

    domain = unique_domain_id()
    proc = Process("anymal_prior_policy", "policy", ["--ros-args", "-p", "input_silence_s:=0.5"], domain)
    probe = Probe(domain)
    try:
        scan_pub = probe.node.create_publisher(FootHeightScan, "/perception/foot_scan", 10)  # offered, never sent
        probe.spin_until(lambda: scan_pub.get_subscription_count(), DISCOVERY, "policy discovery")
        probe.spin_until(lambda: "subscribed to it again (2 time(s)" in proc.output(), 20.0,
                         "two renewals of /perception/foot_scan")
        # the node subscribes again, it does not just drop the subscription (spin_until raises if not)
        probe.spin_until(lambda: scan_pub.get_subscription_count() == 1, DISCOVERY, "the renewed subscription")
    finally:
        probe.close()
        out = proc.stop()
    assert "no /perception/foot_scan for over 0.5 s (never, since it was offered) while 1 publisher(s) offer it" in out, out
    assert "subscribed to it again (1 time(s) so far)" in out, out
    assert "no /joint_states" not in out and "no /odom" not in out, out  # nobody offers them
    assert "exit code 0" in out, out
