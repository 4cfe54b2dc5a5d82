"""The bridge's state messages, serialised once and refilled in their bytes every period: what goes
out at each publish must be that period's state, with nothing left over from the period before.

The publishers are wrapped to keep the bytes each publish hands over (a message object would be
serialised on the spot, as DDS does), so a field that was not refilled shows up as the previous
period's value."""

import numpy as np
import pytest
import rclpy
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Imu, JointState

from anymal_prior_msgs.msg import FootContacts
from anymal_prior_sim import bridge_node as B
from anymal_prior_sim import robot as R
from anymal_prior_sim.ros_msgs import to_seconds
from ros_helpers import unique_domain_id


def test_every_publish_carries_its_own_periods_state():
    # the default context (the bridge's), on a domain of its own; no other test here uses it
    rclpy.init(domain_id=unique_domain_id(),
               args=["--ros-args", "-p", "mode:=lockstep", "-p", "terrain:=boxes", "-p", "lidar_enabled:=false",
                     "-p", "elevation_map_enabled:=false"])
    node = None
    try:
        node = B.SimBridge()
        sent = {}
        for pub, kind in ((node.pub_joints, JointState), (node.pub_odom, Odometry), (node.pub_imu, Imu),
                          (node.pub_contacts, FootContacts)):
            sent[kind] = []
            pub.publish = lambda msg, k=kind: sent[k].append(msg if isinstance(msg, bytes) else serialize_message(msg))
        truth = []
        rng = np.random.default_rng(0)
        for _ in range(6):  # targets that move the robot, so every field changes between periods
            node.gate.submit(node.sim.time, list(R.JOINT_NAMES), (R.DEFAULT_Q + rng.uniform(-0.3, 0.3, 12)).tolist(), [], [])
            node.advance()
            sim = node.sim
            truth.append((sim.time, sim.joint_state(), sim.base_state(), sim.imu(), sim.foot_contacts()))
        js = [deserialize_message(b, JointState) for b in sent[JointState]][-6:]
        od = [deserialize_message(b, Odometry) for b in sent[Odometry]][-6:]
        imu = [deserialize_message(b, Imu) for b in sent[Imu]][-6:]
        fc = [deserialize_message(b, FootContacts) for b in sent[FootContacts]][-6:]
        for k, (t, (q, dq, tau), base, (quat, gyro, acc), (contact, force)) in enumerate(truth):
            for m in (js[k], od[k], imu[k], fc[k]):
                assert to_seconds(m.header.stamp) == pytest.approx(t, abs=1e-9)
            assert list(js[k].name) == list(R.JOINT_NAMES)
            np.testing.assert_array_equal(js[k].position, q)
            np.testing.assert_array_equal(js[k].velocity, dq)
            np.testing.assert_array_equal(js[k].effort, tau)
            p, o = od[k].pose.pose.position, od[k].pose.pose.orientation
            np.testing.assert_array_equal([p.x, p.y, p.z], base.position)
            np.testing.assert_array_equal([o.w, o.x, o.y, o.z], base.quat_wxyz)
            tw = od[k].twist.twist
            np.testing.assert_array_equal([tw.linear.x, tw.linear.y, tw.linear.z], base.lin_vel_body)
            np.testing.assert_array_equal([tw.angular.x, tw.angular.y, tw.angular.z], base.ang_vel_body)
            assert (od[k].header.frame_id, od[k].child_frame_id) == ("odom", "base")
            i = imu[k]
            np.testing.assert_array_equal([i.orientation.w, i.orientation.x, i.orientation.y, i.orientation.z], quat)
            np.testing.assert_array_equal([i.angular_velocity.x, i.angular_velocity.y, i.angular_velocity.z], gyro)
            np.testing.assert_array_equal([i.linear_acceleration.x, i.linear_acceleration.y, i.linear_acceleration.z], acc)
            assert list(fc[k].foot_names) == list(R.FOOT_NAMES)
            np.testing.assert_array_equal(fc[k].in_contact, contact)
            np.testing.assert_allclose(fc[k].normal_force, force, rtol=1e-6)  # float32 on the wire
        assert not np.array_equal(js[0].position, js[-1].position)  # the state did move
        assert od[0].pose.pose.position.x != od[-1].pose.pose.position.x
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.shutdown()
