"""MuJoCo Warp behind PhysicsBackend, checked against mujoco.batch on this CPU (Warp runs there too).

Same model, initial states, friction, payload and joint-target sequence through both backends.
Measured here (README): on flat ground they agree to ~1e-6 m / 1e-5 rad over 1 s (float32 vs float64);
on stairs the box-edge contacts make the solvers part after a few control steps (1e-2..6e-2 rad over
0.5 s), so there the first step is held tight and the rest to a loose bound.
"""

from __future__ import annotations

import pytest

pytest.importorskip("mujoco_warp")

from anymal_prior_training.envs.warp_backend import compare_with_batch  # noqa: E402
from tiny_exports import NO_FOCUS  # noqa: E402


def test_flat_trajectories_agree():
    err = compare_with_batch("flat", 50)  # 1 s
    worst = {k: max(e[k] for e in err) for k in err[0]}
    assert worst["base_pos"] < 1e-4 and worst["joint_pos"] < 1e-4 and worst["foot_pos"] < 1e-4, worst
    assert worst["foot_force"] < 0.5, worst  # N, against ~130 N a foot
    assert worst["torque"] < 0.05 and worst["torque_demand"] < 0.05, worst


def test_stairs_agree_at_first_and_stay_close():
    err = compare_with_batch("stairs_up", 25)  # 0.5 s
    assert err[0]["base_pos"] < 1e-4 and err[0]["joint_pos"] < 1e-4, err[0]
    assert max(e["joint_pos"] for e in err) < 0.2 and max(e["base_pos"] for e in err) < 0.05, err[-1]


def test_the_environment_runs_on_the_warp_backend(tiny_exports):
    import torch

    from anymal_prior_training import config as cfgmod
    from anymal_prior_training.envs.lowlevel_env import LowLevelEnv
    from anymal_prior_training.envs.motion_library import MotionLibrary
    from anymal_prior_training.lowlevel import load_config

    cfg = load_config(cfgmod.CONFIG_DIR / "lowlevel_run.yaml", num_envs=3,
                      overrides=["env.backend=warp", "env.warp_device=cpu", NO_FOCUS])
    from anymal_prior_training.lowlevel import make_env
    env = make_env(cfg, tiny_exports["fld"], str(tiny_exports["data"]))
    assert type(env.backend).__name__ == "MujocoWarpBackend"
    obs = env.get_observations()
    for _ in range(5):
        obs, rew, done, extras = env.step(torch.zeros(3, 12))
    assert torch.isfinite(obs["policy"]).all() and torch.isfinite(rew).all()
    assert isinstance(env, LowLevelEnv) and MotionLibrary is not None
