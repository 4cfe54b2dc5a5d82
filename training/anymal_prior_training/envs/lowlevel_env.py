"""The low-level imitation environment: flat ground, reference clips commanded by FLD latents.

Implements rsl-rl-lib's VecEnv: observation groups ``policy`` and ``critic`` (TensorDict), auto-reset
of finished environments with reference state initialisation (a random clip and frame), time-outs
in ``extras["time_outs"]`` and per-term reward logs in ``extras["log"]``. All per-environment math
is numpy over the batch; stepping is ``backend.PhysicsBackend``. Same robot model, joint order and
actuator model (``robot.Actuation``, ``robot.Timing``) as the simulation bridge.

Two ways of forming the latent, per environment, because a runtime has only the second:
  - per frame: the encoder's latent of the reference window at the current frame (the paper's);
  - propagated (``anymal_prior_policy.latent.propagate``): encoded once at the start of a motion, then the phase
    advances by f dt with f, a, b held, plus noise. The reference is then the clip frame whose
    encoded phase matches the propagated one (``MotionLibrary.match_phase``): the latent, not the
    clip's clock, says which pose is asked for.
Motions also switch mid-episode (a new random clip and frame, no reset), so transitions are trained.
"""

from __future__ import annotations

import numpy as np
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from anymal_prior_sim import robot as R
from anymal_prior_sim.mjcf import build_model
from anymal_prior_sim.params import ConfigError
from anymal_prior_sim.terrain import generate

from anymal_prior_policy.latent import COMMAND_FIELDS, LatentParams, propagate
from ..motion.clip import quat_mul
from .backend import MujocoBatchBackend, PhysicsBackend, base_frame, push
from .motion_library import MotionLibrary
from anymal_prior_policy.observations import lowlevel_critic, lowlevel_policy
from .rewards import RewardTable, StepData


def make_backend(e: dict, model, actuation: R.Actuation) -> PhysicsBackend:
    """``env.backend``: ``batch`` (mujoco.batch, CPU threads) or ``warp`` (MuJoCo Warp on
    ``env.warp_device``)."""
    if e.get("backend", "batch") == "warp":
        from .warp_backend import MujocoWarpBackend
        return MujocoWarpBackend(model, e["num_envs"], actuation, device=e.get("warp_device", "cuda:0"))
    return MujocoBatchBackend(model, e["num_envs"], e["nthread"], actuation)


def focus_clips(library: MotionLibrary, names: list[str]) -> np.ndarray:
    """Indices of the clips whose names contain one of ``names``; a name that matches none is an
    error (a typo would otherwise train without the focus it asked for)."""
    found = [[k for k, c in enumerate(library.clips) if n in c.name] for n in names]
    missing = [n for n, ks in zip(names, found) if not ks]
    if missing:
        raise ConfigError(f"env.focus_clips: {missing} match no clip of the library "
                          f"(e.g. {[c.name for c in library.clips[:3]]})")
    return np.array(sorted({k for ks in found for k in ks}), dtype=np.int64)


class LowLevelEnv(VecEnv):
    def __init__(self, cfg: dict, library: MotionLibrary, backend: PhysicsBackend | None = None, seed: int = 0):
        self.cfg = cfg
        e = cfg["env"]
        self.num_envs = n = e["num_envs"]
        self.num_actions = 12
        self.device = "cpu"
        self.timing = R.Timing()
        self.actuation = R.Actuation()
        self.dt = self.timing.control_dt
        self.max_episode_length = int(round(e["episode_length_s"] / self.dt))
        self.episode_length_buf = torch.zeros(n, dtype=torch.long)
        self.lib = library
        self.rng = np.random.default_rng(seed)
        model = build_model(generate("flat"), self.timing, self.actuation)
        self.backend = backend or make_backend(e, model, self.actuation)
        self.rewards = RewardTable(cfg["rewards"], self.dt, n)
        self.policy_layout = lowlevel_policy(library.channels)
        self.critic_layout = lowlevel_critic(library.channels)
        self.clip = np.zeros(n, dtype=np.int64)
        self.frame = np.zeros(n, dtype=np.int64)
        self.action = np.zeros((n, 12))
        self.last_action = np.zeros((n, 12))
        self.friction = np.ones(n)
        self.payload = np.zeros(n)
        self.propagated = np.zeros(n, dtype=bool)
        self.latent_state = library.latent_at(self.clip, self.frame)
        self.next_switch = np.zeros(n, dtype=np.int64)
        # running velocity-tracking error per clip, and per environment over its current motion
        self.clip_error = np.ones(len(library))
        self.motion_error = np.zeros(n)
        self.motion_steps = np.zeros(n, dtype=np.int64)
        self.focus = focus_clips(library, e["focus_clips"])
        # the reference's heading and planar position, integrated from its velocities since the motion
        # started, for early termination on deviation (env.max_heading_error / max_position_error)
        self.track_yaw = np.zeros(n)
        self.track_pos = np.zeros((n, 2))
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
        self.backend.step(R.DEFAULT_Q + self.actuation.action_scale * a, self.timing.decimation)
        self.state = s = self.backend.read()
        self._advance_reference()
        self.episode_length_buf += 1
        base = base_frame(s)
        foot_vel = (s["foot_pos"] - self.last_foot_pos) / self.dt
        ref = self.lib.reference(self.clip, self.frame)
        data = StepData(base["lin_vel"], base["ang_vel"], base["gravity"], s["joint_pos"],
                        (s["joint_vel"] - self.last_joint_vel) / self.dt, s["torque"], self.action, self.last_action,
                        foot_vel, self.last_foot_vel, s["foot_force"], s["thigh_contact"], s["shank_contact"],
                        ref, self.actuation.effort_limit, s["torque_demand"])
        reward = self.rewards.compute(data)
        self.motion_error += np.sum((base["lin_vel"][:, :2] - ref["lin_vel"][:, :2]) ** 2, -1) + \
            (base["ang_vel"][:, 2] - ref["ang_vel"][:, 2]) ** 2
        self.motion_steps += 1
        # tilted beyond asin(max_tilt) from upright, upside down included
        tilted = -base["gravity"][:, 2] < np.sqrt(1.0 - e["max_tilt"] ** 2)
        fell = (s["qpos"][:, 2] < e["min_base_height"]) | tilted | s["base_contact"]
        deviated = self._deviated(s, ref)
        time_out = self.episode_length_buf.numpy() >= self.max_episode_length
        done = fell | deviated | time_out
        self.last_joint_vel, self.last_foot_pos, self.last_foot_vel = s["joint_vel"].copy(), s["foot_pos"].copy(), foot_vel
        extras: dict = {"time_outs": torch.from_numpy(time_out), "log": {}}
        ids = np.flatnonzero(done)
        if len(ids):
            ep_s = self.episode_length_buf.numpy()[ids] * self.dt
            extras["log"].update(self.rewards.pop_episode_sums(ids, ep_s))
            extras["log"]["Episode/fall_rate"] = float(fell[ids].mean())
            extras["log"]["Episode/deviation_rate"] = float((deviated & ~fell)[ids].mean())
            extras["log"]["Sampling/max_clip_share"] = float(self.clip_error.max() / self.clip_error.sum())
            self.reset_envs(ids)
        self._switch_motions()
        self._push()
        self._obs = self._observations()
        return self._obs, torch.from_numpy(reward.astype(np.float32)), torch.from_numpy(done), extras

    # --- internals ---------------------------------------------------------------------------
    def _deviated(self, s: dict, ref: dict) -> np.ndarray:
        """Early termination, as in DeepMimic: the robot's heading or planar position has left the
        reference's (integrated from its velocities since the motion started) by more than the limit.
        A robot that stands through a turn, a backward or a sideways motion ends its episode early
        instead of collecting most of the velocity and pose terms (the prior trained without this
        stood on every such clip). 0 disables a limit."""
        e = self.cfg["env"]
        yaw_lim, pos_lim = e["max_heading_error"], e["max_position_error"]
        c, si = np.cos(self.track_yaw), np.sin(self.track_yaw)
        v = ref["lin_vel"]
        self.track_pos += self.dt * np.stack([c * v[:, 0] - si * v[:, 1], si * v[:, 0] + c * v[:, 1]], -1)
        self.track_yaw += self.dt * ref["ang_vel"][:, 2]
        out = np.zeros(self.num_envs, dtype=bool)
        if yaw_lim > 0:
            err = R.yaw_from_quat_wxyz(s["qpos"][:, 3:7]) - self.track_yaw
            out |= np.abs((err + np.pi) % (2 * np.pi) - np.pi) > yaw_lim
        if pos_lim > 0:
            out |= np.linalg.norm(s["qpos"][:, :2] - self.track_pos, axis=-1) > pos_lim
        return out

    def reset_envs(self, ids: np.ndarray) -> None:
        """Reference state initialisation: a random clip and frame, the robot in that pose and motion."""
        self._sample_motion(ids)
        self.propagated[ids] = self.rng.random(len(ids)) < self.cfg["env"]["propagated_fraction"]
        self.reset_envs_to(ids)

    def _sample_motion(self, ids: np.ndarray) -> None:
        """A new clip: ``sampling_floor`` of the draws uniform, the rest in proportion to each clip's
        running velocity-tracking error (what the policy cannot do yet is practised more)."""
        done = ids[self.motion_steps[ids] >= 25]
        for c, err in zip(self.clip[done], self.motion_error[done] / self.motion_steps[done]):
            self.clip_error[c] = 0.95 * self.clip_error[c] + 0.05 * err
        self.motion_error[ids], self.motion_steps[ids] = 0.0, 0
        floor = self.cfg["env"]["sampling_floor"]
        p = floor / len(self.lib) + (1.0 - floor) * self.clip_error / self.clip_error.sum()
        self.clip[ids] = self.rng.choice(len(self.lib), len(ids), p=p / p.sum())
        if len(self.focus):  # env.focus_fraction of the draws: one of env.focus_clips, uniformly
            hit = self.rng.random(len(ids)) < self.cfg["env"]["focus_fraction"]
            self.clip[ids[hit]] = self.rng.choice(self.focus, int(hit.sum()))
        self.frame[ids] = self.rng.integers(0, self.lib.period[self.clip[ids]])

    def _start_latent(self, ids: np.ndarray) -> None:
        """The (new) motion's start latent at its current frame (``MotionLibrary.start_latent``); propagated
        envs hold f, a, b from here, with the noise of ``latent_noise_fab`` (in units of the dataset's
        std) drawn once."""
        lat = self.lib.start_latent(self.clip[ids], self.frame[ids])
        noise = self.cfg["env"]["latent_noise_fab"] * self.rng.standard_normal((3, len(ids), self.lib.channels))
        std = self.lib.fab_std  # [3, C]
        lat.frequency += noise[0] * std[0]
        lat.amplitude += noise[1] * std[1]
        lat.offset += noise[2] * std[2]
        for name in COMMAND_FIELDS:
            getattr(self.latent_state, name)[ids] = getattr(lat, name)
        qpos = self.state["qpos"][ids]
        self.track_yaw[ids] = R.yaw_from_quat_wxyz(qpos[:, 3:7])
        self.track_pos[ids] = qpos[:, :2]
        self._schedule_switch(ids)

    def _schedule_switch(self, ids: np.ndarray) -> None:
        lo, hi = self.cfg["env"]["switch_interval_s"]
        steps = self.rng.uniform(lo, hi, len(ids)) / self.dt if hi > 0 else np.full(len(ids), np.inf)
        self.next_switch[ids] = self.episode_length_buf.numpy()[ids] + np.minimum(steps, 1e9).astype(np.int64)

    def _advance_reference(self) -> None:
        """Per-frame envs step the clip's clock; propagated envs step the latent and take the frame
        whose phase it names."""
        self.frame += 1
        p = self.propagated
        if p.any():
            ls = self.latent_state
            ls.phase[:] = propagate(ls, self.dt, self.cfg["env"]["latent_noise_phase"], self.rng).phase
            ids = np.flatnonzero(p)
            self.frame[ids] = self.lib.match_phase(self.clip[ids], self.frame[ids], ls.phase[ids], ls.amplitude[ids])

    def _switch_motions(self) -> None:
        """Mid-episode motion switches: a new random clip and frame, the robot left as it is."""
        ids = np.flatnonzero(self.episode_length_buf.numpy() >= self.next_switch)
        if len(ids):
            self._sample_motion(ids)
            self._start_latent(ids)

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
        self._start_latent(ids)

    def set_reference(self, ids: np.ndarray, clip: np.ndarray, frame: np.ndarray,
                      propagated: bool | None = None) -> None:
        """Command other motions without resetting the robot (evaluation of transitions); a propagated
        latent restarts from the encoding of the new motion's frame."""
        self.clip[ids], self.frame[ids] = clip, frame
        if propagated is not None:
            self.propagated[ids] = propagated
        self._start_latent(ids)
        self.next_switch[ids] = np.iinfo(np.int64).max // 2  # evaluation decides when motions change
        self._obs = self._observations()

    def latent_params(self) -> LatentParams:
        """The latent each environment is commanded with now: per frame or propagated."""
        lat = self.lib.latent_at(self.clip, self.frame)
        p = self.propagated
        if p.any():
            for name in COMMAND_FIELDS:
                getattr(lat, name)[p] = getattr(self.latent_state, name)[p]
        return lat

    def latent_observation(self) -> np.ndarray:
        """The latent part of the policy observation: per frame or propagated, per environment."""
        return self.latent_params().observation(self.lib.fab_mean, self.lib.fab_std)

    def _push(self) -> None:
        e = self.cfg["env"]
        push(self.backend, self.rng, self.episode_length_buf.numpy(), int(round(e["push_interval_s"] / self.dt)),
             e["push_max_vel"])

    def _observations(self) -> TensorDict:
        s = self.state
        base = base_frame(s)
        latent = self.latent_observation()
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
