"""Re-keying a prior to another FLD: the teacher sees the old FLD's latent of the same frame, and
cloning closes the gap between the student's actions and the teacher's."""

import numpy as np
import torch

from anymal_prior_training import config as cfgmod
from anymal_prior_training.fld.train import SCHEMA as FLD_SCHEMA
from anymal_prior_training.fld.train import train as train_fld
from anymal_prior_training.lowlevel import make_env, make_library
from anymal_prior_training.motion import clip as C
from anymal_prior_training.rekey import rekey, teacher_observation


def _other_fld(tiny_exports, root):
    """A second FLD on the same clips: another seed and segment length, so other latents."""
    clips = [C.load(p) for p in sorted(tiny_exports["data"].glob("*.npz"))]
    fcfg = cfgmod.load(cfgmod.CONFIG_DIR / "fld.yaml", FLD_SCHEMA,
                       {"epochs": 1, "propagation_horizon": 2, "hidden_channels": 8, "window_stride": 16,
                        "num_mini_batches": 1, "holdout_fraction": 0.0, "segment_length": 41, "seed": 7})
    train_fld(fcfg, clips, root, progress=False)
    return root


def test_teacher_sees_the_old_latent_of_the_same_frame(tiny_exports, tmp_path):
    new = _other_fld(tiny_exports, tmp_path / "fld2")
    env = make_env(dict(tiny_exports["config"]), new, str(tiny_exports["data"]))
    old_lib = make_library(tiny_exports["fld"], str(tiny_exports["data"]))
    obs = env.get_observations()
    t = teacher_observation(obs, env, old_lib)
    sl = env.policy_layout.slices()["latent"]
    want = old_lib.latent_obs(env.clip, env.frame)
    np.testing.assert_allclose(t["policy"][:, sl].numpy(), want, rtol=1e-6, atol=1e-6)
    assert not np.allclose(obs["policy"][:, sl].numpy(), want, atol=1e-3)  # the two FLDs do differ
    rest = np.ones(obs["policy"].shape[1], bool)
    rest[sl] = False
    assert torch.equal(t["policy"][:, rest], obs["policy"][:, rest])
    # the critic's latent too (PPO after re-keying starts from the cloned critic)
    np.testing.assert_allclose(t["critic"][:, env.critic_layout.slices()["latent"]].numpy(), want, rtol=1e-6, atol=1e-6)


def test_rekey_closes_the_action_gap_and_saves_a_resumable_checkpoint(tiny_exports, tmp_path):
    new = _other_fld(tiny_exports, tmp_path / "fld2")
    cfg = dict(tiny_exports["config"])
    cfg["env"] = dict(cfg["env"], num_envs=8)
    log = rekey(cfg, tiny_exports["lowlevel"] / "checkpoint.pt", tiny_exports["fld"], new, str(tiny_exports["data"]),
                tmp_path / "out", iterations=10, steps=8, teacher_iterations=2, epochs=20, lr=3e-3)
    assert log[-1]["action_gap"] < 0.5 * log[0]["action_gap"]
    ck = torch.load(tmp_path / "out" / "rekeyed.pt", weights_only=False)
    assert {"actor_state_dict", "critic_state_dict"} <= set(ck) and ck["infos"]["rekey"]["iterations"] == 10
