"""ros_msgs.SerializedTemplate / CloudSerializer: bytes written in place must deserialise to the very
message rclpy would have built from the same values, whatever the strings' lengths do to the padding."""

import numpy as np
import pytest
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState, PointCloud2

from anymal_prior_msgs.msg import ElevationMap, FootContacts
from anymal_prior_sim.ros_msgs import CloudSerializer, SerializedTemplate, make_cloud, stamp, to_seconds

STAMP = (("header.stamp.sec", "header.stamp.nanosec"), "i4")


@pytest.mark.parametrize("frame", ["", "o", "odom", "a_much_longer_frame_name"])
def test_odometry_slots_deserialise_to_the_values_written(frame):
    od = Odometry()
    od.header.frame_id, od.child_frame_id = frame, frame + "_base"
    tpl = SerializedTemplate(od, {"stamp": STAMP,
                                  "position": (tuple(f"pose.pose.position.{c}" for c in "xyz"), "f8"),
                                  "quat": (tuple(f"pose.pose.orientation.{c}" for c in "xyzw"), "f8"),
                                  "ang": (tuple(f"twist.twist.angular.{c}" for c in "xyz"), "f8")})
    rng = np.random.default_rng(1)
    for t in (0.0, 1.25, 123.456789):
        p, q, w = rng.normal(size=3), rng.normal(size=4), rng.normal(size=3)
        tpl.set_stamp(t)
        tpl["position"], tpl["quat"], tpl["ang"] = p, q, w
        m = deserialize_message(tpl.serialized(), Odometry)
        assert (m.header.stamp.sec, m.header.stamp.nanosec) == (stamp(t).sec, stamp(t).nanosec)
        assert (m.header.frame_id, m.child_frame_id) == (frame, frame + "_base")
        pp, qq, ww = m.pose.pose.position, m.pose.pose.orientation, m.twist.twist.angular
        np.testing.assert_array_equal([pp.x, pp.y, pp.z], p)
        np.testing.assert_array_equal([qq.x, qq.y, qq.z, qq.w], q)
        np.testing.assert_array_equal([ww.x, ww.y, ww.z], w)
        assert m.twist.twist.linear.x == 0.0 and list(m.pose.covariance) == [0.0] * 36


def test_sequences_bools_and_float32_keep_their_lengths_and_values():
    names = [f"j{i}" * (i + 1) for i in range(12)]  # strings of every length: every padding
    js = SerializedTemplate(JointState(name=names, position=[0.0] * 12, velocity=[0.0] * 12, effort=[0.0] * 12),
                            {"stamp": STAMP, "position": (("position",), "f8"), "effort": (("effort",), "f8")})
    q, tau = np.linspace(-1, 1, 12), np.arange(12.0)
    js["position"], js["effort"] = q, tau
    m = deserialize_message(js.serialized(), JointState)
    assert list(m.name) == names
    np.testing.assert_array_equal(m.position, q)
    np.testing.assert_array_equal(m.velocity, np.zeros(12))
    np.testing.assert_array_equal(m.effort, tau)
    fc = SerializedTemplate(FootContacts(foot_names=["LF_FOOT", "RF"], in_contact=[False] * 2, normal_force=[0.0] * 2),
                            {"stamp": STAMP, "in_contact": (("in_contact",), "?"), "normal_force": (("normal_force",), "f4")})
    fc["in_contact"], fc["normal_force"] = [True, False], [12.5, 0.0]
    m = deserialize_message(fc.serialized(), FootContacts)
    assert list(m.in_contact) == [True, False] and list(m.normal_force) == [12.5, 0.0]
    em = SerializedTemplate(ElevationMap(resolution=0.1, size_x=3, size_y=3, heights=[0.0] * 9),
                            {"stamp": STAMP, "center": (("center.x", "center.y"), "f8"), "heights": (("heights",), "f4")})
    h = np.arange(9, dtype=np.float32) - 4.5
    em["center"], em["heights"] = (1.5, -2.0), h
    m = deserialize_message(em.serialized(), ElevationMap)
    assert (m.center.x, m.center.y, m.center.z, m.resolution, m.size_x) == (1.5, -2.0, 0.0, 0.1, 3)
    np.testing.assert_array_equal(m.heights, h)


def test_a_slot_out_of_field_order_is_refused():
    # geometry_msgs/Quaternion is x, y, z, w: a w-first slot is not one run of bytes
    with pytest.raises(RuntimeError, match="orientation.x"):
        SerializedTemplate(Odometry(), {"q": (tuple(f"pose.pose.orientation.{c}" for c in "wxyz"), "f8")})


@pytest.mark.parametrize("frame", ["", "lidar", "velodyne_top"])
def test_cloud_bytes_equal_make_cloud(frame):
    ser = CloudSerializer(frame)
    rng = np.random.default_rng(2)
    for n in (0, 1, 1000, 3, 28800, 5):  # growing and shrinking: nothing left over from a longer scan
        pts = rng.normal(size=(n, 3)).astype(np.float32)
        rings = rng.integers(0, 16, n).astype(np.uint16)
        t = 0.1 * n
        got = ser.serialize(pts, rings, t)
        want = make_cloud(pts, rings, frame, t)
        m = deserialize_message(got, PointCloud2)
        assert _same_cloud(m, want) and to_seconds(m.header.stamp) == pytest.approx(t, abs=1e-9)


def _same_cloud(a: PointCloud2, b: PointCloud2) -> bool:
    return (a.header.frame_id == b.header.frame_id and a.header.stamp == b.header.stamp
            and (a.height, a.width, a.point_step, a.row_step, a.is_dense, a.is_bigendian)
            == (b.height, b.width, b.point_step, b.row_step, b.is_dense, b.is_bigendian)
            and list(a.fields) == list(b.fields) and bytes(a.data) == bytes(b.data))
