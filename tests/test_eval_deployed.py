"""The paper's table through the running nodes (scripts/eval_deployed.py): the tile the bridge builds
is the training evaluation's, the fall rule and the outcome of a trial, and the whole deployed
path (bridge in lock-step, perception, policy in goal control) on a tiny student, end to end."""

import inspect
import json
import math
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from anymal_prior_sim.simulator import BODY_CONTACT_NAMES, SimConfig, Simulator
from anymal_prior_sim.terrain import TerrainParams, generate, tile_geometry
from ros_helpers import Probe, Process, bridge_args, ros_env, unique_domain_id

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
import eval_deployed as ED  # noqa: E402


def test_protocol_is_eval_highlevels_and_the_bridge_builds_its_tile():
    from anymal_prior_training.envs.highlevel_env import terrain_params

    from anymal_prior_training import config as cfgmod
    from anymal_prior_training import eval_highlevel as E
    from anymal_prior_training import student as S

    d = ED.protocol_defaults()  # the paper's conditions: eval_highlevel's protocol
    sig = inspect.signature(E.evaluate).parameters
    assert (d["difficulty"], d["terrain_seed"], d["tile_size"]) == \
        (sig["difficulty"].default, sig["terrain_seed"].default, sig["tile_size"].default) == (1.0, 1000, 12.0), d
    assert (d["distance"], d["seconds"], d["radius"], d["terrains"]) == (5.0, 20.0, 0.5, list(E.TERRAINS)), d
    ts = ED.training_trials("boxes_obstacles", 3, 1.0, 1000, d["tile_size"], d["distance"], d["seconds"], d["radius"])
    assert len(ts.trials) == 3 and ts.obstacle_count == terrain_params(12.0).obstacle_count != TerrainParams().obstacle_count
    for t in ts.trials:  # at the tile's centre, the goal the protocol's distance away, on the tile
        assert t.start_xy == pytest.approx(ts.terrain.tiles[0].center, abs=1e-9)
        assert math.dist(t.start_xy, t.goal_xy) == pytest.approx(d["distance"], abs=1e-6)
        x0, x1, y0, y1 = ts.terrain.tiles[0].bounds
        assert x0 <= t.goal_xy[0] <= x1 and y0 <= t.goal_xy[1] <= y1
    assert len({t.yaw for t in ts.trials}) == 3
    env = S.load_config(cfgmod.CONFIG_DIR / "student.yaml")["teacher"]["env"]
    assert (ts.fall.min_base_height, ts.fall.max_tilt) == (env["min_base_height"], env["max_tilt"])
    # what /sim/set_terrain builds from the request's tile size and obstacle count is that tile
    sim = Simulator(SimConfig(terrain="flat"))
    sim.set_terrain("boxes_obstacles", 1.0, 1000, tile_geometry(ts.tile_size, ts.obstacle_count))
    assert sim.config.terrain_params == terrain_params(12.0)
    assert np.array_equal(sim.terrain.cells, ts.terrain.cells) and np.array_equal(sim.terrain.boxes, ts.terrain.boxes)
    assert len(sim.body_contacts()) == len(BODY_CONTACT_NAMES) and not sim.body_contacts().any()


@pytest.mark.parametrize("size, count, key", [(7.05, (), "tile_size"), (10.1, (), "tile_size"), (1.0, (), "tile_size"),
                                              (math.nan, (), "tile_size"),
                                              (12.0, (3,), "obstacle_count"), (12.0, (5, 2), "obstacle_count")])
def test_tile_geometry_refuses_bad_requests_naming_the_field(size, count, key):
    with pytest.raises(ValueError, match="^" + key):
        tile_geometry(size, count)


def test_tile_geometry_defaults():
    assert tile_geometry() == TerrainParams()
    assert tile_geometry(0.0, (1, 2)).obstacle_count == (1, 2)
    assert generate("stairs_up", 1.0, 0, tile_geometry(12.0)).extent == (-6.0, 6.0, -6.0, 6.0)


def test_bridge_takes_the_tile_geometry_and_publishes_body_contacts():
    from anymal_prior_msgs.msg import BodyContacts
    from anymal_prior_msgs.srv import SetTerrain

    domain = unique_domain_id()
    bridge = Process("anymal_prior_sim", "bridge", bridge_args(mode="lockstep", terrain="flat", lidar_enabled=False), domain)
    probe = Probe(domain)
    try:
        contacts = probe.collect(BodyContacts, "/sim/body_contacts")
        for size, count, key in ((7.05, [], "tile_size"), (12.0, [5, 2], "obstacle_count")):
            res = probe.call(SetTerrain, "/sim/set_terrain", SetTerrain.Request(name="obstacles", difficulty=1.0, seed=1000,
                                                                                tile_size=size, obstacle_count=count), 30.0)
            assert not res.success and key in res.message, res.message
        res = probe.call(SetTerrain, "/sim/set_terrain", SetTerrain.Request(name="obstacles", difficulty=1.0, seed=1000,
                                                                            tile_size=12.0, obstacle_count=[6, 17]))
        assert res.success and "12 m tiles, 6-17 obstacles" in res.message, res.message
        probe.spin_until(lambda: contacts, 20.0, "/sim/body_contacts")  # the state the new terrain's reset publishes
        assert list(contacts[-1].body_names) == list(BODY_CONTACT_NAMES) and not any(contacts[-1].in_contact)
        assert contacts[-1].header.stamp.sec >= 0 and contacts[-1].header.frame_id == "base"
    finally:
        probe.close()
        out = bridge.stop()
    assert "/sim/set_terrain refused: tile_size" in out and "exit code 0" in out, out


def test_body_contacts_see_the_base_on_the_ground():
    import mujoco

    sim = Simulator(SimConfig(terrain="flat"))
    assert not sim.body_contacts().any()  # standing
    sim.data.qpos[2], sim.data.qpos[3:7] = 0.1, (0.0, 1.0, 0.0, 0.0)  # upside down, the base into the ground
    mujoco.mj_forward(sim.model, sim.data)
    assert list(sim.body_contacts()) == [True] + [False] * 8, dict(zip(BODY_CONTACT_NAMES, sim.body_contacts()))
    sim.reset()
    sim.data.qpos[2] = 0.1  # upright, too low: thighs and shanks on the ground, not the base
    mujoco.mj_forward(sim.model, sim.data)
    assert list(sim.body_contacts()) == [False] + [True] * 8, dict(zip(BODY_CONTACT_NAMES, sim.body_contacts()))


def test_judge_fall_causes_and_outcome():
    terrain = generate("flat", 0.0, 0, TerrainParams())
    rule = ED.FallRule(0.25, 0.7)
    trial = ED.Trial("flat", 0, (0.0, 0.0), 0.0, (2.01, 0.0))
    up = np.array([1.0, 0.0, 0.0, 0.0])
    walk = [(0.02 * k, np.array([0.02 * k, 0.0, 0.6]), up) for k in range(1, 101)]  # 2 m in 2 s
    r = ED.judge(trial, 0.0, 2.0, 0.5, rule, terrain, walk, [(t, False) for t, _, _ in walk])
    assert r["reached"] and not r["fell"] and r["final_distance_m"] == pytest.approx(0.01, abs=1e-9)
    assert r["time_to_goal_s"] == pytest.approx(1.52) and r["simulated_s"] == pytest.approx(2.0)
    short = ED.judge(trial, 0.0, 3.0, 0.5, rule, terrain, walk, [])  # the window not run to its end: not a success
    assert not short["reached"] and not short["fell"]
    low = walk[:50] + [(1.02, np.array([1.0, 0.0, 0.2]), up)] + walk[51:]
    r = ED.judge(trial, 0.0, 2.0, 0.5, rule, terrain, low, [])
    assert r["fell"] and r["fall_cause"] == "low" and r["fall_time_s"] == pytest.approx(1.02) and not r["reached"]
    roll = np.array([math.cos(0.4), math.sin(0.4), 0.0, 0.0])  # 0.8 rad about x: |g_xy| = 0.72 > 0.7
    assert rule.causes(terrain, np.array([0.0, 0.0, 0.6]), roll) == ["tilt"]
    assert rule.causes(terrain, np.array([0.0, 0.0, 0.6]), np.array([math.cos(0.38), math.sin(0.38), 0.0, 0.0])) == []
    r = ED.judge(trial, 0.0, 2.0, 0.5, rule, terrain, walk, [(0.5, False), (0.52, True)])
    assert r["fell"] and r["fall_cause"] == "base_contact" and r["fall_time_s"] == pytest.approx(0.52)
    # before the goal was held nothing counts
    r = ED.judge(trial, 1.0, 1.0, 0.5, rule, terrain, walk, [(0.52, True)])
    assert not r["fell"] and r["reached"] and r["simulated_s"] == pytest.approx(1.0)


def test_deployed_evaluation_of_a_tiny_student_runs_end_to_end(tiny_exports, tmp_path):
    seconds, domain = 2.0, unique_domain_id()
    cmd = [sys.executable, str(ROOT / "scripts" / "eval_deployed.py"), "--student", str(tiny_exports["student"]),
           "--lowlevel", str(tiny_exports["lowlevel"]), "--terrains", "slope_up", "--trials", "1", "--seconds", str(seconds),
           "--no-training-eval", "--domain-id", str(domain), "--out", str(tmp_path / "out"), "--discovery-timeout", "40"]
    run = subprocess.run(cmd, env=ros_env(domain), capture_output=True, text=True, timeout=240)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    m = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert m["control"] == "goal" and m["error"] == "" and m["protocol"]["difficulty"] == 1.0
    (row,), (t,) = m["terrains"], m["trials"]
    assert row["terrain"] == t["terrain"] == "slope_up" and row["trials"] == 1
    assert row["success"] == int(t["reached"]) and row["falls"] == int(t["fell"]) and row["completed"] == 1
    assert t["goal_received"] and t["command_count"] >= 1 and t["t_goal_s"] > 0
    assert math.dist(t["start_xy"], t["goal_xy"]) == pytest.approx(5.0, abs=1e-6)
    assert t["reached"] == (not t["fell"] and t["final_distance_m"] < 0.5)
    # the trial ran its simulated time (or up to the fall), every period seen on /odom and /sim/body_contacts
    ran = t["fall_time_s"] if t["fell"] else seconds
    assert t["simulated_s"] == pytest.approx(ran, abs=0.03)
    if t["fell"]:
        assert t["fall_cause"] in ("low", "tilt", "base_contact") and 0 < t["fall_time_s"] <= seconds
    expected = round(t["simulated_s"] / ED.PERIOD)
    assert abs(t["odom_samples"] - expected) <= 1 and abs(t["contact_samples"] - expected) <= 2, t
    assert t["policy_states"] >= expected - 2 and 2 in t["modes"], t  # ticked each period, walking (MODE_WALKING)
    table = (tmp_path / "out" / "table.md").read_text()
    assert "| slope_up | " + f"{row['success']}/1 | {row['falls']} |" in table and "| - | - | 90 |" in table  # no training env; the paper's
    assert "12 m tiles, 6-17 obstacles a tile" in run.stdout  # the bridge built eval_highlevel's tile


def test_training_metrics_of_another_protocol_are_named_as_such(tmp_path, capsys):
    import argparse

    args = argparse.Namespace(student="", no_training_eval=False, trials=4, distance=5.0, seconds=20.0, radius=0.5,
                              terrain_seed=1000, tile_size=12.0, difficulty=1.0)
    rows = [{"terrain": "boxes", "difficulty": 1.0, "trials": 4, "success": 1, "falls": 2},
            {"terrain": "boxes", "difficulty": 0.5, "trials": 4, "success": 3, "falls": 0}]
    same = dict(vars(args), difficulty=[1.0])
    for protocol, differ in ((same, ""), (dict(same, distance=4.5, trials=32), "distance, trials")):
        path = tmp_path / "metrics.json"
        path.write_text(json.dumps({"protocol": protocol, "terrains": rows}))
        got, source = ED.training_rows(argparse.Namespace(**vars(args), training_metrics=str(path)), tmp_path)
        assert got == {"boxes": rows[0]}  # the row of this difficulty
        assert source.endswith(f"(differs in {differ})" if differ else str(path)), source
    assert "another protocol (distance 4.5, trials 32)" in capsys.readouterr().out
