"""Found by the fault harness: the bridge failed to start about 1 time in 35 with "slot 'stamp11':
field 'transforms.11.header.stamp.nanosec' is not 4 contiguous bytes after the last". Its message
templates find each field's bytes as those carrying marks; the serialiser leaves alignment padding
uncleared, and padding can carry a mark too. A field's bytes are now marked again until they alone
carry the marks."""

import numpy as np
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from anymal_prior_sim import ros_msgs
from anymal_prior_sim.ros_msgs import SerializedTemplate, stamp


def test_a_mark_in_padding_on_one_marking_does_not_stop_the_template(monkeypatch):
    real = ros_msgs.serialize_message
    calls = {"n": 0}

    def leaky(msg):
        """The first marking of the first field: the byte before the marked ones carries the mark
        too, as uncleared padding may."""
        calls["n"] += 1
        data = bytearray(real(msg))
        if calls["n"] in (2, 3):
            b = np.frombuffer(bytes(data), np.uint8)
            i = int(np.flatnonzero(np.isin(b, ros_msgs._MARKS))[0])
            data[i - 1] = data[i]
        return bytes(data)

    monkeypatch.setattr(ros_msgs, "serialize_message", leaky)
    js = SerializedTemplate(JointState(name=["a", "b"], position=[0.0, 0.0]),
                            {"stamp": (("header.stamp.sec", "header.stamp.nanosec"), "i4"), "position": (("position",), "f8")})
    monkeypatch.setattr(ros_msgs, "serialize_message", real)
    js.set_stamp(stamp(12.34))
    js["position"] = [1.5, -2.0]
    out = deserialize_message(js.serialized(), JointState)
    assert (out.header.stamp.sec, out.header.stamp.nanosec) == (12, 340000000)
    assert list(out.position) == [1.5, -2.0] and list(out.name) == ["a", "b"]
