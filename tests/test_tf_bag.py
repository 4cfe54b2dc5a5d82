"""/tf, /tf_static and /robot_description from the bridge, recorded by record_bag's defaults: the
frames agree with /odom and /joint_states, and the mcap carries every schema (read with the mcap
package, independently of rosbags)."""

import re
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.rosbag2 import Reader

from anymal_prior_sim import robot as R
from anymal_prior_sim.bag_io import typestore_for
from anymal_prior_sim.urdf import urdf_xml
from ros_helpers import Process, bridge_args, unique_domain_id

PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32",
              "int64", "uint64", "string", "wstring"}


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    domain = unique_domain_id()
    out = tmp_path_factory.mktemp("tfbag") / "run"
    rec = Process("anymal_prior_sim", "record_bag", [str(out), "--until-gone", "--discovery-timeout", "30"], domain)
    bridge = Process("anymal_prior_sim", "bridge", bridge_args(mode="realtime", terrain="stairs_up", duration_s=2.0), domain)
    assert bridge.wait(90) == 0, bridge.output()
    assert rec.wait(60) == 0, rec.output()
    return out


def _stamp(h) -> float:
    return h.stamp.sec + 1e-9 * h.stamp.nanosec


def _read(bag):
    with Reader(bag) as reader:
        conns = {c.topic: c for c in reader.connections}
        store = typestore_for([c.msgtype for c in reader.connections])
        msgs = {t: [store.deserialize_cdr(raw, c.msgtype) for c, _, raw in reader.messages(connections=[c])]
                for t, c in conns.items()}
    return conns, msgs


def test_frames_and_model_are_recorded_by_default(bag):
    conns, msgs = _read(bag)
    assert conns["/tf"].msgtype == "tf2_msgs/msg/TFMessage"
    assert conns["/tf_static"].msgtype == "tf2_msgs/msg/TFMessage"
    assert conns["/robot_description"].msgtype == "std_msgs/msg/String"
    for latched in ("/tf_static", "/robot_description"):  # recorded although published before discovery
        assert "transient_local" in str(conns[latched].ext.offered_qos_profiles[0].durability).lower()
        assert len(msgs[latched]) == 1, latched
    assert msgs["/robot_description"][0].data == urdf_xml()
    static = {(t.header.frame_id, t.child_frame_id): t.transform for t in msgs["/tf_static"][0].transforms}
    assert set(static) == ({(f"{leg}_SHANK", f"{leg}_FOOT") for leg in R.LEG_NAMES} | {("base", "lidar"), ("base", "imu")})
    lidar = static[("base", "lidar")].translation
    np.testing.assert_allclose([lidar.x, lidar.y, lidar.z], R.LIDAR_IN_BASE)
    # every frame of the tree has a parent on /tf or /tf_static, and the URDF names the same links
    dynamic = {(t.header.frame_id, t.child_frame_id) for t in msgs["/tf"][0].transforms}
    children = {c for _, c in dynamic | set(static)}
    links = {link.get("name") for link in ET.fromstring(msgs["/robot_description"][0].data).findall("link")}
    assert children == (links - {"base"}) | {"base"} and ("odom", "base") in dynamic


def _tree(tf_msg, static_msg) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Every frame in odom, composed from the transforms (parents resolved by name)."""
    edges = {t.child_frame_id: t for t in list(tf_msg.transforms) + list(static_msg.transforms)}
    out = {"odom": (np.zeros(3), np.eye(3))}

    def pose(frame):
        if frame not in out:
            t = edges[frame]
            pp, pr = pose(t.header.frame_id)
            tr, q = t.transform.translation, t.transform.rotation
            rot = R.quat_wxyz_to_matrix(np.array([q.w, q.x, q.y, q.z]))
            out[frame] = (pp + pr @ np.array([tr.x, tr.y, tr.z]), pr @ rot)
        return out[frame]

    for f in edges:
        pose(f)
    return out


def test_tf_agrees_with_odom_and_joint_states(bag):
    _, msgs = _read(bag)
    odom = {_stamp(o.header): o for o in msgs["/odom"]}
    joints = {_stamp(j.header): j for j in msgs["/joint_states"]}
    matched = 0
    for tf in msgs["/tf"]:
        stamps = {_stamp(t.header) for t in tf.transforms}
        assert len(stamps) == 1  # one state, one stamp
        t = stamps.pop()
        if t not in odom or t not in joints:
            continue
        matched += 1
        od, js = odom[t], joints[t]
        pos = np.array([od.pose.pose.position.x, od.pose.pose.position.y, od.pose.pose.position.z])
        o = od.pose.pose.orientation
        quat = np.array([o.w, o.x, o.y, o.z])
        q = R.reorder(np.asarray(js.position), list(js.name))
        frames = _tree(tf, msgs["/tf_static"][0])
        np.testing.assert_allclose(frames["base"][0], pos, atol=1e-12)
        np.testing.assert_allclose(frames["base"][1], R.quat_wxyz_to_matrix(quat), atol=1e-12)
        np.testing.assert_allclose(np.stack([frames[f][0] for f in R.FOOT_NAMES]),
                                   R.foot_positions_world(pos, quat, q), atol=1e-9)
        lidar = pos + R.quat_wxyz_to_matrix(quat) @ R.LIDAR_IN_BASE
        np.testing.assert_allclose(frames["lidar"][0], lidar, atol=1e-12)
    assert matched >= 5, f"only {matched} /tf messages matched an /odom and /joint_states of their stamp"
    # the robot walked nothing, but it moved: the joint transforms are not constant
    assert len({tuple(np.round([t.transform.rotation.y for t in tf.transforms[1:]], 6)) for tf in msgs["/tf"]}) > 1


def _referenced(section: str, pkg: str) -> set[str]:
    """Complex types a .msg section's fields use, as 'pkg/Name'."""
    out = set()
    for line in section.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line or "=" in line.split()[1 if len(line.split()) > 1 else 0]:
            continue
        typ = re.sub(r"\[.*\]$", "", line.split()[0])
        typ = re.sub(r"<=\d+$", "", typ)
        if typ in PRIMITIVES:
            continue
        if typ == "Header":
            typ = "std_msgs/Header"
        out.add(typ if "/" in typ else f"{pkg}/{typ}")
    return out


def test_mcap_carries_every_schema(bag):
    [path] = bag.glob("*.mcap")
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        counts = {c.topic: 0 for c in summary.channels.values()}
        for _, channel, _ in reader.iter_messages():
            counts[channel.topic] += 1
    topics = {c.topic for c in summary.channels.values()}
    assert {"/tf", "/tf_static", "/robot_description", "/odom", "/joint_states", "/lidar/points",
            "/elevation_map"} <= topics
    for ch in summary.channels.values():
        assert counts[ch.topic] > 0, ch.topic
        assert ch.message_encoding == "cdr"
        schema = summary.schemas[ch.schema_id]
        assert schema.encoding == "ros2msg" and schema.data, ch.topic
        text = schema.data.decode()
        sections = re.split(r"^=+\s*$", text, flags=re.M)
        top = schema.name.replace("/msg/", "/")
        defined, needed = {top}, _referenced(sections[0], top.split("/")[0])
        for s in sections[1:]:
            m = re.match(r"\s*MSG: (\S+)\n(.*)", s, flags=re.S)
            assert m, f"{ch.topic}: a section without its 'MSG:' line"
            defined.add(m.group(1))
            needed |= _referenced(m.group(2), m.group(1).split("/")[0])
        assert needed <= defined, f"{ch.topic} ({schema.name}): no definition for {sorted(needed - defined)}"
