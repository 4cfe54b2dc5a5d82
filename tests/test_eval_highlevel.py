"""The teacher evaluation's measures: falls counted under every leg contact of the second before
them (front shank, hind shank, thigh) or under "none", the approach speed, and actions drawn from the
teacher's noise (``--stochastic``) as in training; every fall has at least one of the termination's
causes and each cause counts only falls; a robot that never moves stands short of its goal, one at
the goal does not; on flat ground no loaded foot stands on an edge (envs/foot_edges.py: tests/test_foot_edges.py)."""

import pathlib

import numpy as np
import torch

from anymal_prior_training import eval_highlevel as E

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_falls_after_contact_accounts_for_every_fall():
    r = E.evaluate(ROOT / "training" / "artifacts" / "teacher" / "checkpoint.pt", ROOT / "training" / "configs" / "highlevel_run.yaml",
                   "stairs_up", 4, 5.0, 3.0, 0.5, difficulty=0.35)
    c = r["falls_after_contact"]
    assert set(c) == {"front_shank", "hind_shank", "thigh", "none"}
    touched = [c["front_shank"], c["hind_shank"], c["thigh"]]
    # a fall with no contact counts once, under "none"; one with contacts once per kind
    assert c["none"] + max(touched) <= r["falls"] <= c["none"] + sum(touched), (r["falls"], c)


def test_approach_speed_is_the_walk_toward_the_goal():
    r = E.evaluate(ROOT / "training" / "artifacts" / "teacher" / "checkpoint.pt", ROOT / "training" / "configs" / "highlevel_run.yaml",
                   "flat", 4, 2.0, 4.0, 0.5, difficulty=0.0)
    assert r["success"] == 4 and r["standing_short"] == 0 and r["standing_short_heading_error_deg"] is None
    # every robot covered at least the 1.5 m to the goal's radius in at most the time it took; none walks 3 m/s
    assert 1.5 / r["time_to_goal_s"] * 0.5 < r["approach_speed_m_s"] < 3.0
    assert r["approach_speed_m_s"] >= 1.5 / 4.0
    assert r["loaded_feet_on_edge"] == {"front": 0.0, "hind": 0.0}


def test_stochastic_actions_are_drawn_around_the_mean_action():
    ckpt, cfg = ROOT / "training" / "artifacts" / "teacher" / "checkpoint.pt", ROOT / "training" / "configs" / "highlevel_run.yaml"
    settings = E.protocol("flat", 0.0, 1000, 12.0, 2.0, 1.0)
    env, mean_act = E.policy_in_env(ckpt, cfg, 2, settings)
    obs = env.get_observations()
    _, draw = E.policy_in_env(ckpt, cfg, 2, settings, stochastic=True)
    mean, a, b = mean_act(obs), draw(obs), draw(obs)
    assert torch.equal(mean, mean_act(obs)) and not torch.equal(a, b)
    # the residual entries' noise: the checkpoint's std (about 1 unit) around the mean
    assert 0.3 < (a - mean)[:, 16:].std().item() < 3.0


def test_fall_causes_account_for_every_fall():
    r = E.evaluate(ROOT / "training" / "artifacts" / "teacher" / "checkpoint.pt", ROOT / "training" / "configs" / "highlevel_run.yaml",
                   "stairs_up", 4, 5.0, 3.0, 0.5, difficulty=1.0)
    c = r["fall_causes"]
    assert set(c) == {"low", "tilt", "base_contact"}
    assert r["falls"] > 0  # 0.25 m steps: the shipped teacher falls
    assert max(c.values()) <= r["falls"] <= sum(c.values()), (r["falls"], c)
    assert r["standing_short"] + r["falls"] + r["success"] <= r["trials"]
    assert set(r["loaded_feet_on_edge"]) == {"front", "hind"}
    assert all(0.0 <= v <= 1.0 for v in r["loaded_feet_on_edge"].values())


def test_standing_short_is_a_robot_that_stopped_before_the_goal(monkeypatch):
    """A robot that never moves stands short of its goal, at the goal's distance, with the heading error
    its start gives."""
    settings = E.protocol("flat", 0.0, 1000, 12.0, 4.0, 6.0)
    env, _ = E.protocol_env(ROOT / "training" / "configs" / "highlevel_run.yaml", 2, settings)

    def standing_env(*args, **kwargs):  # physics that never moves the robot: it stands where it spawned
        env.backend.step = lambda q_target, substeps: None
        return env, lambda obs: torch.zeros(2, 28)

    monkeypatch.setattr(E, "policy_in_env", standing_env)
    r = E.evaluate(pathlib.Path("unused"), pathlib.Path("unused"), "flat", 2, 4.0, 6.0, 0.5, difficulty=0.0)
    assert r["falls"] == 0 and r["success"] == 0 and r["standing_short"] == 2
    assert abs(r["standing_short_distance_m"] - 4.0) < 0.05
    yaw = E.R.yaw_from_quat_wxyz(env.state["qpos"][:, 3:7])
    d = env.goal - env.state["qpos"][:, :2]
    expected = np.abs(np.degrees(np.angle(np.exp(1j * (np.arctan2(d[:, 1], d[:, 0]) - yaw)))))
    assert abs(r["standing_short_heading_error_deg"] - expected.mean()) < 1e-6
