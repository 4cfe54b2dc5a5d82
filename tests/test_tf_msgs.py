"""tf2_msgs: the stand-in package (src/tf2_msgs) defines exactly Jazzy's TFMessage, and steps aside
where another tf2_msgs is installed."""

import json
import os
import pathlib
import shutil
import subprocess

import pytest
from ament_index_python.packages import get_package_share_directory
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from ros_helpers import Probe, unique_domain_id

ROOT = pathlib.Path(__file__).resolve().parents[1]
# The published hash of Jazzy's tf2_msgs/msg/TFMessage: what `ros2 topic info -v /tf` prints for a
# stock robot_state_publisher (and what Jazzy's generated TFMessage.json records).
JAZZY_TFMESSAGE_RIHS01 = "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"
NESTED = ["builtin_interfaces/msg/Time", "std_msgs/msg/Header", "geometry_msgs/msg/Vector3",
          "geometry_msgs/msg/Quaternion", "geometry_msgs/msg/Transform", "geometry_msgs/msg/TransformStamped"]


def _hash_from_msg_text(tf_msg_text: str) -> str:
    """RIHS01 computed by rosbags from .msg texts alone (an empty type store, so none of rosbags'
    own stored definitions take part): TFMessage's, and those of the types it nests."""
    store = get_typestore(Stores.EMPTY)
    types = {}
    for name in NESTED:
        pkg, _, typ = name.split("/")
        types.update(get_types_from_msg(pathlib.Path(get_package_share_directory(pkg), "msg", f"{typ}.msg").read_text(), name))
    types.update(get_types_from_msg(tf_msg_text, "tf2_msgs/msg/TFMessage"))
    store.register(types)
    return store.hash_rihs01("tf2_msgs/msg/TFMessage")


def test_definition_hashes_to_jazzys_published_hash():
    text = (ROOT / "src" / "tf2_msgs" / "msg" / "TFMessage.msg").read_text()
    assert _hash_from_msg_text(text) == JAZZY_TFMESSAGE_RIHS01
    # and the check can fail: another field name is another type
    assert _hash_from_msg_text(text.replace("transforms", "transform")) != JAZZY_TFMESSAGE_RIHS01
    assert get_typestore(Stores.ROS2_JAZZY).hash_rihs01("tf2_msgs/msg/TFMessage") == JAZZY_TFMESSAGE_RIHS01


def test_rosidl_generated_the_same_hash():
    desc = json.loads(pathlib.Path(get_package_share_directory("tf2_msgs"), "msg", "TFMessage.json").read_text())
    hashes = {h["type_name"]: h["hash_string"] for h in desc["type_hashes"]}
    assert hashes["tf2_msgs/msg/TFMessage"] == JAZZY_TFMESSAGE_RIHS01


def test_the_graph_announces_the_same_hash():
    """What a subscriber on another machine (RViz, Foxglove's bridge, tf2) matches against."""
    from tf2_msgs.msg import TFMessage

    probe = Probe(unique_domain_id(), "tf_hash_probe")
    try:
        probe.node.create_publisher(TFMessage, "/tf", 10)
        infos = []
        probe.spin_until(lambda: infos.extend(probe.node.get_publishers_info_by_topic("/tf")) or infos, 10.0,
                         "the /tf publisher in the graph")
        assert str(infos[0].topic_type_hash) == JAZZY_TFMESSAGE_RIHS01
    finally:
        probe.close()


def _configure(tmp_path: pathlib.Path, extra_prefix: pathlib.Path | None) -> str:
    env = dict(os.environ)
    if extra_prefix is not None:
        env["AMENT_PREFIX_PATH"] = f"{extra_prefix}:{env['AMENT_PREFIX_PATH']}"
    build = tmp_path / ("build_other" if extra_prefix else "build_none")
    r = subprocess.run(["cmake", "-S", str(ROOT / "src" / "tf2_msgs"), "-B", str(build),
                        f"-DCMAKE_INSTALL_PREFIX={tmp_path / 'install'}", "-DBUILD_TESTING=OFF",
                        "-DPython3_FIND_VIRTUALENV=FIRST"], env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    return r.stdout


@pytest.mark.skipif(shutil.which("cmake") is None, reason="needs cmake")
def test_steps_aside_where_another_tf2_msgs_is_installed(tmp_path):
    other = tmp_path / "opt_ros_jazzy"
    (other / "share" / "ament_index" / "resource_index" / "packages").mkdir(parents=True)
    (other / "share" / "ament_index" / "resource_index" / "packages" / "tf2_msgs").touch()
    (other / "share" / "tf2_msgs" / "msg").mkdir(parents=True)
    (other / "share" / "tf2_msgs" / "msg" / "TFMessage.msg").write_text("geometry_msgs/TransformStamped[] transforms\n")
    out = _configure(tmp_path, other)
    assert "tf2_msgs stand-in: not generated" in out and str(other) in out
    # nothing to install: the real package stays the only tf2_msgs in the index
    r = subprocess.run(["cmake", "--install", str(tmp_path / "build_other")], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert not (tmp_path / "install").exists() or not any((tmp_path / "install").rglob("*"))


@pytest.mark.skipif(shutil.which("cmake") is None, reason="needs cmake")
def test_generates_where_none_is_installed(tmp_path):
    # the venv's prefixes have no tf2_msgs; this workspace's own install of the stand-in does not count
    # (it is this package: configuring it again must not skip because of its last build)
    env_prefixes = [p for p in os.environ["AMENT_PREFIX_PATH"].split(":")
                    if p and (pathlib.Path(p) / "share/ament_index/resource_index/packages/tf2_msgs").exists()]
    own = pathlib.Path(get_package_share_directory("tf2_msgs")).parents[1]
    assert all(pathlib.Path(p).resolve() == own.resolve() for p in env_prefixes), env_prefixes
    out = _configure_with_own_install(tmp_path, own)
    assert "generating tf2_msgs/msg/TFMessage" in out


def _configure_with_own_install(tmp_path: pathlib.Path, own: pathlib.Path) -> str:
    r = subprocess.run(["cmake", "-S", str(ROOT / "src" / "tf2_msgs"), "-B", str(tmp_path / "b"),
                        f"-DCMAKE_INSTALL_PREFIX={own}", "-DBUILD_TESTING=OFF", "-DPython3_FIND_VIRTUALENV=FIRST"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    return r.stdout
