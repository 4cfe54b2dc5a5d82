"""The teacher evaluation's measures: falls counted under every leg contact of the second before
them (front shank, hind shank, thigh) or under "none", the approach speed, and actions drawn from the
teacher's noise (``--stochastic``) as in training."""

import pathlib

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
    assert r["success"] == 4
    # every robot covered at least the 1.5 m to the goal's radius in at most the time it took; none walks 3 m/s
    assert 1.5 / r["time_to_goal_s"] * 0.5 < r["approach_speed_m_s"] < 3.0
    assert r["approach_speed_m_s"] >= 1.5 / 4.0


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
