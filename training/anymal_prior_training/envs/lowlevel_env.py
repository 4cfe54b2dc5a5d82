"""The low-level imitation environment: flat ground, reference clips commanded by FLD latents.

Implements rsl-rl-lib's VecEnv: observation groups ``policy`` and ``critic`` (TensorDict), auto-reset
of finished environments with reference state initialisation (a random clip and frame), time-outs
in ``extras["time_outs"]`` and per-term reward logs in ``extras["log"]``. All per-environment math
is numpy over the batch; stepping is ``backend.PhysicsBackend``. Same robot model, joint order and
actuator model as the simulation bridge (``anymal_prior_sim``).
"""

from __future__ import annotations

import numpy as np
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from anymal_prior_sim import robot as R
from anymal_prior_sim.mjcf import build_model
from anymal_prior_sim.terrain import generate

from ..motion.clip import quat_mul
from .backend import MujocoBatchBackend, PhysicsBackend
from .motion_library import MotionLibrary
from .observations import lowlevel_critic, lowlevel_policy
from .rewards import RewardTable, StepData


class LowLevelEnv(VecEnv):
    def __init__(self, cfg: dict, library: MotionLibrary, backend: PhysicsBackend | None = None, seed: int = 0):
        self.cfg = cfg
        e = cfg["env"]
        self.num_envs = n = e["num_envs"]
        self.num_actions = 12
        self.device = "cpu"
        self.timing = R.Timing(e["physics_dt"], e["decimation"])
        self.dt = self.timing.control_dt
        self.max_episode_length = int(round(e["episode_length_s"] / self.dt))
        self.episode_length_buf = torch.zeros(n, dtype=torch.long)
        self.lib = library
        self.rng = np.random.default_rng(seed)
        model = build_model(generate("flat"), self.timing, R.Actuation(e["kp"], e["kd"]))
        self.backend = backend or MujocoBatchBackend(model, n, e["nthread"])
        self.rewards = RewardTable(cfg["rewards"], self.dt, n)
        self.policy_layout = lowlevel_policy(library.channels)
        self.critic_layout = lowlevel_critic(library.channels)
        self.clip = np.zeros(n, dtype=np.int64)
        self.frame = np.zeros(n, dtype=np.int64)
        self.action = np.zeros((n, 12))
        self.last_action = np.zeros((n, 12))
        self.friction = np.ones(n)
        self.payload = np.zeros(n)
        self.state = self.backend.read()
        self.last_joint_vel = np.zeros((n, 12))
        self.last_foot_pos = self.state["foot_pos"].copy()
        self.last_foot_vel = np.zeros((n, 4, 3))
        self.reset_envs(np.arange(n))
        self._obs = self._observations()

    # --- VecEnv ------------------------------------------------------------------------------
    def get_observations(self) -> TensorDict:
        return self._obs

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        e = self.cfg["env"]
        a = np.clip(actions.detach().cpu().numpy().astype(np.float64), -e["clip_actions"], e["clip_actions"])
        self.last_action, self.action = self.action, a
        self.backend.step(R.DEFAULT_Q + e["action_scale"] * a, self.timing.decimation)
        self.state = s = self.backend.read()
        self.frame += 1
        self.episode_length_buf += 1
        base = self._base(s)
        foot_vel = (s["foot_pos"] - self.last_foot_pos) / self.dt
        ref = self.lib.reference(self.clip, self.frame)
        data = StepData(base["lin_vel"], base["ang_vel"], base["gravity"], s["joint_pos"],
                        (s["joint_vel"] - self.last_joint_vel) / self.dt, s["torque"], self.action, self.last_action,
                        foot_vel, self.last_foot_vel, s["foot_force"], s["thigh_contact"], s["shank_contact"],
                        ref, e.get("effort_limit", R.EFFORT_LIMIT))
        reward = self.rewards.compute(data)
        # tilted beyond asin(max_tilt) from upright, upside down included
        tilted = -base["gravity"][:, 2] < np.sqrt(1.0 - e["max_tilt"] ** 2)
        fell = (s["qpos"][:, 2] < e["min_base_height"]) | tilted | s["base_contact"]
        time_out = self.episode_length_buf.numpy() >= self.max_episode_length
        done = fell | time_out
        self.last_joint_vel, self.last_foot_pos, self.last_foot_vel = s["joint_vel"].copy(), s["foot_pos"].copy(), foot_vel
        extras: dict = {"time_outs": torch.from_numpy(time_out), "log": {}}
        ids = np.flatnonzero(done)
        if len(ids):
            ep_s = self.episode_length_buf.numpy()[ids] * self.dt
            extras["log"].update(self.rewards.pop_episode_sums(ids, ep_s))
            extras["log"]["Episode/fall_rate"] = float(fell[ids].mean())
            self.reset_envs(ids)
        self._push()
        self._obs = self._observations()
        return self._obs, torch.from_numpy(reward.astype(np.float32)), torch.from_numpy(done), extras

    # --- internals ---------------------------------------------------------------------------
    def _base(self, s: dict) -> dict:
        rot = R.quat_wxyz_to_matrix(s["qpos"][:, 3:7])
        return {"rot": rot, "lin_vel": np.einsum("nji,nj->ni", rot, s["qvel"][:, :3]), "ang_vel": s["qvel"][:, 3:6],
                "gravity": -rot[:, 2, :]}  # R^T (0, 0, -1)

    def reset_envs(self, ids: np.ndarray) -> None:
        """Reference state initialisation: a random clip and frame, the robot in that pose and motion."""
        self.clip[ids] = self.rng.integers(0, len(self.lib), len(ids))
        self.frame[ids] = self.rng.integers(0, self.lib.period[self.clip[ids]])
        self.reset_envs_to(ids)

    def reset_envs_to(self, ids: np.ndarray) -> None:
        """Put the robots of ``ids`` on their current reference (clip, frame)."""
        e = self.cfg["env"]
        k = len(ids)
        ref = self.lib.reference(self.clip[ids], self.frame[ids])
        yaw = self.rng.uniform(-e["reset_yaw_range"], e["reset_yaw_range"], k)
        qz = np.stack([np.cos(yaw / 2), np.zeros(k), np.zeros(k), np.sin(yaw / 2)], -1)
        quat = quat_mul(qz, ref["quat"])
        rot = R.quat_wxyz_to_matrix(quat)
        qpos = np.zeros((k, self.backend.model.nq))
        qvel = np.zeros((k, self.backend.model.nv))
        qpos[:, 2] = ref["height"] + 0.01
        qpos[:, 3:7] = quat
        qpos[:, self.backend.qadr] = ref["joint_pos"]
        qvel[:, :3] = np.einsum("nij,nj->ni", rot, ref["lin_vel"])
        qvel[:, 3:6] = ref["ang_vel"]
        qvel[:, self.backend.vadr] = ref["joint_vel"]
        self.backend.set_state(ids, qpos, qvel)
        self.friction[ids] = self.rng.uniform(*e["friction_range"], k)
        self.payload[ids] = self.rng.uniform(*e["payload_range"], k)
        self.backend.set_friction(ids, self.friction[ids])
        self.backend.set_payload(ids, self.payload[ids])
        s = self.backend.read()
        self.state = {key: v.copy() for key, v in s.items()}
        self.action[ids] = self.last_action[ids] = 0.0
        self.last_joint_vel[ids] = s["joint_vel"][ids]
        self.last_foot_pos[ids] = s["foot_pos"][ids]
        self.last_foot_vel[ids] = 0.0
        self.episode_length_buf[torch.from_numpy(ids)] = 0

    def set_reference(self, ids: np.ndarray, clip: np.ndarray, frame: np.ndarray) -> None:
        """Command other motions without resetting the robot (evaluation of transitions)."""
        self.clip[ids], self.frame[ids] = clip, frame
        self._obs = self._observations()

    def _push(self) -> None:
        e = self.cfg["env"]
        every = int(round(e["push_interval_s"] / self.dt))
        if every <= 0 or e["push_max_vel"] <= 0:
            return
        ids = np.flatnonzero((self.episode_length_buf.numpy() % every == 0) & (self.episode_length_buf.numpy() > 0))
        if len(ids):
            qpos, qvel = self.backend.qpos[ids].copy(), self.backend.qvel[ids].copy()
            qvel[:, :2] += self.rng.uniform(-e["push_max_vel"], e["push_max_vel"], (len(ids), 2))
            self.backend.set_state(ids, qpos, qvel)

    def _observations(self) -> TensorDict:
        s = self.state
        base = self._base(s)
        latent = self.lib.latent_obs(self.clip, self.frame)
        values = {"base_lin_vel": base["lin_vel"], "base_ang_vel": base["ang_vel"], "projected_gravity": base["gravity"],
                  "joint_pos": s["joint_pos"] - R.DEFAULT_Q, "joint_vel": s["joint_vel"], "last_action": self.action,
                  "latent": latent}
        policy = self.policy_layout.build(values)
        ref = self.lib.reference(self.clip, self.frame)
        values.update(ref_joint_pos=ref["joint_pos"] - R.DEFAULT_Q, friction=self.friction, payload=self.payload,
                      foot_force=s["foot_force"])
        critic = self.critic_layout.build(values)
        return TensorDict({"policy": torch.from_numpy(policy), "critic": torch.from_numpy(critic)},
                          batch_size=[self.num_envs])
