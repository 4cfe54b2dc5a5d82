"""`ros2 run anymal_prior_policy policy` with no parameters: the shipped prior installed in the
package's share is found and run (no ANYMAL_PRIOR_ARTIFACTS, no lowlevel_path)."""

import json
import pathlib

from ament_index_python.packages import get_package_share_directory

from anymal_prior_policy.manifest import load_manifest
from ros_helpers import Probe, Process, unique_domain_id
from test_policy_ros import M, FakeRobot

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_the_shipped_exports_are_installed_whole():
    share = pathlib.Path(get_package_share_directory("anymal_prior_policy")) / "artifacts"
    for name in ("lowlevel", "student_wip"):
        installed = share / name
        m = load_manifest(installed, json.loads((installed / "manifest.json").read_text())["format"])  # sha256 of each file
        shipped = json.loads((ROOT / "training" / "artifacts" / name / "manifest.json").read_text())
        assert {k: v["sha256"] for k, v in m["files"].items()} == {k: v["sha256"] for k, v in shipped["files"].items()}


def test_policy_starts_with_no_parameters(monkeypatch):
    monkeypatch.delenv("ANYMAL_PRIOR_ARTIFACTS", raising=False)
    domain = unique_domain_id()
    proc = Process("anymal_prior_policy", "policy", [], domain)
    probe = Probe(domain)
    try:
        robot = FakeRobot(probe)  # waits for the node's subscriptions and its /policy/state publisher
        state = robot.tick(with_scan=False)
        assert state.mode == M.MODE_STANDING and state.control == "motion", state.status
        assert len(robot.target.position) == 12
    finally:
        probe.close()
        out = proc.stop()
    installed = str(pathlib.Path(get_package_share_directory("anymal_prior_policy")) / "artifacts" / "lowlevel")
    assert f"prior {installed} (" in out, out
    assert "exit code 0" in out, out
