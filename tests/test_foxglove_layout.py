"""The shipped Foxglove layout: installed, and every topic and frame it shows is one the stack
publishes and record_bag records by default."""

import json
import pathlib
import re

from ament_index_python.packages import get_package_share_directory

from anymal_prior_sim.bag_record import DEFAULT_TOPICS
from anymal_prior_sim.params import load_ros_params

ROOT = pathlib.Path(__file__).resolve().parents[1]
LAYOUT = ROOT / "src" / "anymal_prior_sim" / "foxglove" / "anymal_prior.json"


def _topics(layout: dict) -> set[str]:
    """Every topic a panel reads or writes: 3D topics, message paths ('/topic.field'), publish targets."""
    out = set()
    for panel_id, cfg in layout["configById"].items():
        out |= set(cfg.get("topics", {}))
        for p in cfg.get("paths", []):
            out.add(re.match(r"(/[\w/]+)", p["value"]).group(1))
        if "topicPath" in cfg:
            out.add(re.match(r"(/[\w/]+)", cfg["topicPath"]).group(1))
        if "publish" in cfg:
            out.add(cfg["publish"]["poseTopic"])
    return out


def _panels(node) -> set[str]:
    return {node} if isinstance(node, str) else _panels(node["first"]) | _panels(node["second"])


def test_layout_is_installed_and_consistent():
    layout = json.loads(LAYOUT.read_text())
    installed = pathlib.Path(get_package_share_directory("anymal_prior_sim")) / "foxglove" / LAYOUT.name
    assert installed.read_text() == LAYOUT.read_text()
    assert _panels(layout["layout"]) == set(layout["configById"])  # every configured panel is placed, and only those
    topics = _topics(layout)
    assert {"/robot_description", "/lidar/points", "/perception/map_points", "/perception/markers",
            "/policy/markers", "/goal_pose"} <= topics
    missing = topics - set(DEFAULT_TOPICS)
    assert not missing, f"the layout shows topics a default recording lacks: {sorted(missing)}"
    bridge = load_ros_params(ROOT / "src" / "anymal_prior_sim" / "config" / "bridge.yaml", "anymal_prior_sim_bridge")
    view = layout["configById"]["3D!anymal"]
    assert view["followTf"] == bridge["base_frame"]
    assert view["layers"]["grid"]["frameId"] == bridge["odom_frame"]
    assert view["publish"]["poseTopic"] == "/goal_pose"  # the policy node's goal topic
