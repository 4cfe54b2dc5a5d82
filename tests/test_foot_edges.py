"""Feet on edges (envs/foot_edges.py): one definition for the evaluation's share and the ``feet_edge``
reward term. A foot over a step's edge stands on an edge, one on a tread or a 10 deg slope does not; an
unloaded foot is never counted; the term counts the flagged feet, refuses a state without flags, and the
environment charges it on step-like tiles only and only where the table asks."""

import pathlib

import numpy as np
import pytest
from anymal_prior_sim.terrain import SMOOTH, generate

from anymal_prior_training import highlevel as H
from anymal_prior_training.envs import foot_edges as FE
from anymal_prior_training.envs import rewards as RW
from anymal_prior_training.envs.swing_fold import UNLOADED_N

ROOT = pathlib.Path(__file__).resolve().parents[1]
STEP = lambda xy: np.where(xy[..., 0] > 0.0, 0.08, 0.0)  # noqa: E731 - an 8 cm step at x = 0
FEET = np.array([[[0.01, 0.0], [-0.02, 0.3], [0.1, 0.0], [-0.1, 1.0]]])  # [1, 4, 2]


def test_a_foot_over_a_step_edge_is_on_an_edge():
    slope = lambda xy: np.tan(np.radians(10.0)) * xy[..., 0]  # noqa: E731 - 1.1 cm under a foot's sphere
    assert FE.on_edge(STEP, FEET).tolist() == [[True, True, False, False]]
    assert not FE.on_edge(slope, FEET).any()
    # 24 deg spans 2.8 cm under a foot: why the slopes' tiles are left out
    assert FE.on_edge(lambda xy: 0.45 * xy[..., 0], FEET).all()
    assert {t.kind for t in generate("slope_up", 1.0, 1000).tiles} == {SMOOTH}
    assert not FE.step_like(generate("slope_up", 1.0, 1000).tiles).any()
    assert FE.step_like(generate("stairs_up", 1.0, 1000).tiles).all()


def test_only_loaded_feet_count():
    pos = np.concatenate([FEET, np.zeros((1, 4, 1))], -1)
    force = np.array([[UNLOADED_N - 0.5, 80.0, 80.0, 80.0]])  # the first foot is in the air over the edge
    assert FE.loaded_on_edge(STEP, pos, force).tolist() == [[False, True, False, False]]


def test_the_term_counts_flagged_feet_and_needs_the_flags():
    s = RW.StepData(*[None] * 17)
    with pytest.raises(ValueError, match="rewards.feet_edge: needs the feet-on-edge flags"):
        RW.feet_edge(s)
    s.feet_on_edge = np.array([[True, True, False, False], [False] * 4])
    np.testing.assert_allclose(RW.feet_edge(s), [2.0, 0.0])


def _env(weight: float, tiles: str):
    cfg = H.load_config(ROOT / "training" / "configs" / "highlevel_run.yaml", 4,
                        [f"rewards.feet_edge.weight={weight}", f"env.terrain={tiles}", "env.curriculum=false",
                         "env.difficulty=1.0", "env.nthread=1"])
    return H.make_env(cfg, seed=0)


def test_the_environment_flags_edges_only_where_charged_and_on_step_tiles():
    off = _env(0.0, "stairs_up")
    assert not off.count_edges
    stairs = _env(-1.0, "stairs_up")
    assert stairs.count_edges and stairs.step_like.all()
    s = {k: v.copy() for k, v in stairs.state.items()}
    s["foot_force"] = np.full((4, 4), 80.0)
    height_at = lambda xy: stairs.worlds.height_at(xy, stairs.tile_of)  # noqa: E731
    assert not stairs._feet_on_edge(s).any()  # standing on the tiles' flat platforms
    # robot 0's feet moved onto the first riser's edge on the way out of its platform along x
    x0, y0 = s["qpos"][0, :2]
    line = np.stack([x0 + np.arange(0.0, 4.0, 0.01), np.full(400, y0)], -1)
    h = stairs.worlds.height_at(line[None], stairs.tile_of[:1])[0]
    riser = int(np.flatnonzero(np.abs(np.diff(h)) > FE.EDGE_M)[0])
    s["foot_pos"][0, :, :2] = line[riser]
    flags = stairs._feet_on_edge(s)
    assert flags[0].all() and not flags[1:].any()
    assert np.array_equal(flags, FE.loaded_on_edge(height_at, s["foot_pos"], s["foot_force"]))
    slopes = _env(-1.0, "slope_up")
    s = {k: v.copy() for k, v in slopes.state.items()}
    s["foot_force"] = np.full((4, 4), 80.0)
    assert not slopes._feet_on_edge(s).any()  # smooth tiles are never charged


def test_a_term_switched_off_is_not_computed_and_logs_zero():
    """The run's table carries ``feet_edge`` at weight 0; a state without flags must still step."""
    table = RW.RewardTable({"feet_edge": {"weight": 0.0}, "collision": {"weight": -1.0}}, dt=0.02, num_envs=2)
    s = RW.StepData(*[None] * 17)
    s.thigh_contact, s.shank_contact = np.array([[True] + [False] * 3] * 2), np.zeros((2, 4), bool)
    np.testing.assert_allclose(table.compute(s), [-0.02, -0.02])
    assert table.pop_episode_sums(np.arange(2), np.ones(2))["Episode_Reward/feet_edge"] == 0.0
    charged = RW.RewardTable({"feet_edge": {"weight": -1.0}}, dt=0.02, num_envs=2)
    with pytest.raises(ValueError, match="feet_edge"):
        charged.compute(s)
