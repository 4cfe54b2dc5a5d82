"""MuJoCo Warp behind PhysicsBackend, checked against mujoco.batch on this CPU (Warp runs there too).

Same model, initial states, friction, payload and joint-target sequence through both backends.
Measured here (README): on flat ground they agree to ~1e-6 m / 1e-5 rad over 1 s (float32 vs float64);
on stairs the box-edge contacts make the solvers part after a few control steps (1e-2..6e-2 rad over
0.5 s), so there the first step is held tight and the rest to a loose bound.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco_warp")

from anymal_prior_sim import robot as R  # noqa: E402
from anymal_prior_sim.mjcf import build_model  # noqa: E402
from anymal_prior_sim.terrain import generate  # noqa: E402
from anymal_prior_training.envs.backend import MujocoBatchBackend  # noqa: E402
from anymal_prior_training.envs.warp_backend import MujocoWarpBackend  # noqa: E402


def _run(terrain: str, steps: int, n: int = 4) -> list[dict]:
    tr = generate(terrain, 0.5, 0)
    model = build_model(tr, R.Timing(), R.Actuation())
    backends = MujocoWarpBackend(model, n, device="cpu"), MujocoBatchBackend(model, n, 1)
    qpos, qvel = np.zeros((n, model.nq)), np.zeros((n, model.nv))
    x, y = tr.spawn
    qpos[:, 0], qpos[:, 1], qpos[:, 3] = x + 0.3 * np.arange(n), y, 1.0
    qpos[:, 2] = tr.height_at(np.array([[x, y]]))[0] + R.DEFAULT_BASE_HEIGHT + 0.02
    qpos[:, backends[1].qadr] = R.DEFAULT_Q
    for b in backends:
        b.set_state(np.arange(n), qpos, qvel)
        b.set_friction(np.arange(n), np.array([0.5, 0.8, 1.0, 1.2]))
        b.set_payload(np.arange(n), np.array([0.0, 2.0, -1.0, 5.0]))
    rng = np.random.default_rng(0)
    out = []
    for _ in range(steps):
        target = R.DEFAULT_Q + 0.15 * rng.standard_normal((n, 12))
        for b in backends:
            b.step(target, R.Timing().decimation)
        w, c = (b.read() for b in backends)
        for s in (w, c):
            assert all(np.isfinite(v).all() for v in s.values())
        e = {k: np.abs(w[k] - c[k]).max() for k in ("joint_pos", "foot_pos", "foot_force", "torque", "torque_demand")}
        e["base_pos"] = np.abs(w["qpos"][:, :3] - c["qpos"][:, :3]).max()
        out.append(e)
    return out


def test_flat_trajectories_agree():
    err = _run("flat", 50)  # 1 s
    worst = {k: max(e[k] for e in err) for k in err[0]}
    assert worst["base_pos"] < 1e-4 and worst["joint_pos"] < 1e-4 and worst["foot_pos"] < 1e-4, worst
    assert worst["foot_force"] < 0.5, worst  # N, against ~130 N a foot
    assert worst["torque"] < 0.05 and worst["torque_demand"] < 0.05, worst


def test_stairs_agree_at_first_and_stay_close():
    err = _run("stairs_up", 25)  # 0.5 s
    assert err[0]["base_pos"] < 1e-4 and err[0]["joint_pos"] < 1e-4, err[0]
    assert max(e["joint_pos"] for e in err) < 0.2 and max(e["base_pos"] for e in err) < 0.05, err[-1]


def test_the_environment_runs_on_the_warp_backend(tiny_exports):
    import torch

    from anymal_prior_training import config as cfgmod
    from anymal_prior_training.envs.lowlevel_env import LowLevelEnv
    from anymal_prior_training.envs.motion_library import MotionLibrary
    from anymal_prior_training.lowlevel import load_config

    cfg = load_config(cfgmod.CONFIG_DIR / "lowlevel_run.yaml", num_envs=3, overrides=["env.backend=warp", "env.warp_device=cpu"])
    from anymal_prior_training.lowlevel import make_env
    env = make_env(cfg, tiny_exports["fld"], str(tiny_exports["data"]))
    assert type(env.backend).__name__ == "MujocoWarpBackend"
    obs = env.get_observations()
    for _ in range(5):
        obs, rew, done, extras = env.step(torch.zeros(3, 12))
    assert torch.isfinite(obs["policy"]).all() and torch.isfinite(rew).all()
    assert isinstance(env, LowLevelEnv) and MotionLibrary is not None
