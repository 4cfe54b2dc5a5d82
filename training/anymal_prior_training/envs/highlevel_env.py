"""The high-level teacher's environment: goals on the rough course, the frozen prior in the loop.

rsl-rl's VecEnv, like the low-level's: observation groups ``policy`` and ``critic`` (the same
``observations.teacher_policy`` layout: the teacher is privileged already), auto-reset, time-outs in
``extras["time_outs"]``, per-term reward logs. Robots are ``mujoco.batch`` copies of one course
(``env.terrain``), each spawned on a random tile and given a goal ``env.goal_distance`` away every
``env.goal_interval_s`` (the paper's T); the reward is the paper's high-level table.

The action [N, 28] is ``HIGHLEVEL_ACTION``: a latent action [16], then joint residuals [12]. The
latent action is read around a nominal latent the environment propagates per robot: the prior's
``env.nominal_motion`` start latent, its phase advanced by its frequency every step. Per channel the
four numbers are (phase shift in ``env.latent_phase_scale`` cycles, f, a, b in the dataset's std)
added to that nominal, so a zero action runs the nominal motion and PPO's first noise explores near
motions the prior knows. The sum is an absolute command in ``latent.from_command``'s form: what the
prior runs on, what the teacher observes next step (``latent``), and what ``extras["latent_command"]``
returns for distilling the student, which outputs absolute commands (``policy_core._goal_step``).
The joint action is the prior's action plus ``env.residual_scale`` x the residual, as on the robot.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from anymal_prior_policy.extero_noise import ExteroNoise, ExteroNoiseConfig
from anymal_prior_policy.foot_scan import RingPattern, foot_scan
from anymal_prior_policy.latent import LatentParams, propagate
from anymal_prior_policy.observations import HIGHLEVEL_ACTION, student_policy, teacher_policy
from anymal_prior_policy.sparse_lidar import SparseCone
from anymal_prior_sim import robot as R
from anymal_prior_sim.mjcf import build_model
from anymal_prior_sim.params import ConfigError
from anymal_prior_sim.raycast import TerrainRaycaster
from anymal_prior_sim.terrain import generate

from .backend import MujocoBatchBackend, PhysicsBackend, base_frame, push
from .frozen_prior import FrozenPrior
from .rewards import RewardTable, StepData, TaskData

LATENT_SIZE, RESIDUAL_SIZE = (size for _, size in HIGHLEVEL_ACTION)


def goal_in_base(goal_xy: np.ndarray, base_xy: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Goals [N, 2] in the yaw-aligned base frame, as ``policy_core.goal_in_base`` for one robot."""
    d = goal_xy - base_xy
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], -1)


def absolute_action(action, nominal_command, fab_std, phase_scale: float, residual_scale: float):
    """The teacher's action [N, 28] (latent action around the nominal, residual action) in the
    student's form: the absolute latent command (phase unwrapped: ``from_command`` wraps it) and the
    residual in the prior's action units. numpy or torch alike; the one definition both use."""
    n, c = action.shape[0], fab_std.shape[-1]
    r, nom = action[:, :LATENT_SIZE].reshape(n, c, 4), nominal_command.reshape(n, c, 4)
    lat = [nom[..., 0] + phase_scale * r[..., 0]] + [nom[..., k] + fab_std[k - 1] * r[..., k] for k in (1, 2, 3)]
    stack = (lambda xs: np.stack(xs, -1)) if isinstance(action, np.ndarray) else (lambda xs: torch.stack(xs, -1))
    cat = np.concatenate if isinstance(action, np.ndarray) else torch.cat
    return cat([stack(lat).reshape(n, LATENT_SIZE), residual_scale * action[:, LATENT_SIZE:]], -1)


@dataclass(frozen=True)
class StudentObservation:
    """What the student sees in distillation (``observations.student_policy``), with noise: uniform
    noise on proprioception (half-width per term, in its physical unit) and the exteroception's
    noise and fault models (``ExteroNoise``); the values are ``configs/student.yaml``'s."""

    proprio_noise: dict[str, float]
    extero: ExteroNoiseConfig


class HighLevelEnv(VecEnv):
    """``student``: distillation's form. Observation groups ``teacher`` (the teacher's, noiseless),
    ``student`` (``student_policy`` with noise) and ``nominal`` (the nominal latent command, which
    turns the teacher's actions into the student's); actions in the student's form (absolute latent
    command, residual in the prior's units), the form the policy node runs.

    In that form the nominal's phase goes on from the phase the student ran, not on its own: the
    teacher's phase is a small shift from the nominal, and the student sees only its own last
    latent; were the nominal left to run free, a student a little off in phase would be taught to
    jump back to a phase it cannot observe. (The teacher itself, in training, saw the nominal only
    through its own last latent, a shift of at most a few hundredths of a cycle away.)"""

    def __init__(self, cfg: dict, prior: FrozenPrior, backend: PhysicsBackend | None = None, seed: int = 0,
                 student: StudentObservation | None = None):
        self.cfg = cfg
        e = cfg["env"]
        self.num_envs = n = e["num_envs"]
        self.num_actions = LATENT_SIZE + RESIDUAL_SIZE
        self.device = "cpu"
        self.timing, self.actuation = R.Timing(), R.Actuation()
        self.dt = self.timing.control_dt
        self.max_episode_length = int(round(e["episode_length_s"] / self.dt))
        self.goal_steps = int(round(e["goal_interval_s"] / self.dt))
        self.episode_length_buf = torch.zeros(n, dtype=torch.long)
        self.rng = np.random.default_rng(seed)
        self.prior = prior
        if 4 * prior.channels != LATENT_SIZE:
            raise ConfigError(f"the prior has {prior.channels} latent channels; the high-level action holds {LATENT_SIZE // 4}")
        self.terrain = generate(e["terrain"], e["difficulty"], e["seed"])
        model = build_model(self.terrain, self.timing, self.actuation)
        self.backend = backend or MujocoBatchBackend(model, n, e["nthread"], self.actuation)
        self.caster = TerrainRaycaster(model, threads=e["nthread"])
        self.cone, self.rings = SparseCone(), RingPattern()
        self.layout = teacher_policy(4 * self.rings.points_per_foot, self.cone.size, prior.channels)
        self.student = student
        if student is not None:
            self.student_layout = student_policy(4 * self.rings.points_per_foot, self.cone.size, prior.channels)
            self.extero_noise = ExteroNoise(n, 4, student.extero, np.random.default_rng(seed + 1))
        self.rewards = RewardTable(cfg["rewards"], self.dt, n)
        names = [m["name"] for m in prior.runtime.motions if e["nominal_motion"] in m["name"]]
        if not names:
            raise ConfigError(f"env.nominal_motion: {e['nominal_motion']!r} names no motion of the prior")
        one = prior.start_latent(names[0])
        self.nominal = LatentParams(*(np.repeat(getattr(one, k), n, 0) for k in ("phase", "frequency", "amplitude", "offset")))
        self.phase_scale = e["latent_phase_scale"]
        self.command = self.nominal.command()             # [N, 16] the absolute command run last step
        self.low_action = np.zeros((n, 12))               # the prior's last action
        self.action = np.zeros((n, 12))                   # joint action: prior + residual
        self.last_action = np.zeros((n, 12))
        self.residual = np.zeros((n, 12))
        self.goal = np.zeros((n, 2))
        self.goal_start = np.zeros(n, dtype=np.int64)     # step at which the current goal was given
        self.velocity_command = np.zeros(n)
        self.friction, self.payload, self.last_push = np.ones(n), np.zeros(n), np.zeros((n, 2))
        self.state = self.backend.read()
        self.last_joint_vel = np.zeros((n, 12))
        self.last_foot_pos = self.state["foot_pos"].copy()
        self.last_foot_vel = np.zeros((n, 4, 3))
        self.reset_envs(np.arange(n))
        self._obs = self._observations()

    # --- VecEnv ------------------------------------------------------------------------------
    def get_observations(self) -> TensorDict:
        return self._obs

    def latent_from_action(self, a: np.ndarray) -> LatentParams:
        """The absolute latent command for latent actions [N, 16] around the propagated nominal."""
        full = np.concatenate([a, np.zeros((len(a), RESIDUAL_SIZE))], -1)
        cmd = absolute_action(full, self.nominal.command(), self.prior.fab_std, self.phase_scale, 0.0)
        return LatentParams.from_command(cmd[:, :LATENT_SIZE], self.prior.channels)

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        e = self.cfg["env"]
        a = np.clip(actions.detach().cpu().numpy().astype(np.float64), -e["clip_actions"], e["clip_actions"])
        if self.student is None:
            latent = self.latent_from_action(a[:, :LATENT_SIZE])
            self.residual = e["residual_scale"] * a[:, LATENT_SIZE:]
        else:
            latent = LatentParams.from_command(a[:, :LATENT_SIZE], self.prior.channels)
            self.residual = a[:, LATENT_SIZE:].copy()
        self.command = latent.command()
        s0, base0 = self.state, base_frame(self.state)
        self.low_action = self.prior.act({
            "base_lin_vel": base0["lin_vel"], "base_ang_vel": base0["ang_vel"], "projected_gravity": base0["gravity"],
            "joint_pos": s0["joint_pos"] - R.DEFAULT_Q, "joint_vel": s0["joint_vel"], "last_action": self.action}, latent)
        self.last_action, self.action = self.action, self.low_action + self.residual
        self.backend.step(R.DEFAULT_Q + self.actuation.action_scale * self.action, self.timing.decimation)
        if self.student is not None:  # the nominal's phase goes on from the phase the student ran (see class doc)
            self.nominal.phase = latent.phase.copy()
        self.nominal = propagate(self.nominal, self.dt)
        self.state = s = self.backend.read()
        self.episode_length_buf += 1
        base = base_frame(s)
        foot_vel = (s["foot_pos"] - self.last_foot_pos) / self.dt
        steps = self.episode_length_buf.numpy()
        tilted = -base["gravity"][:, 2] < np.sqrt(1.0 - e["max_tilt"] ** 2)
        ground = self.terrain.height_at(s["qpos"][:, :2])
        fell = (s["qpos"][:, 2] - ground < e["min_base_height"]) | tilted | s["base_contact"]
        time_out = steps >= self.max_episode_length
        goal_b = goal_in_base(self.goal, s["qpos"][:, :2], R.yaw_from_quat_wxyz(s["qpos"][:, 3:7]))
        time_left = (self.goal_start + self.goal_steps - steps) * self.dt
        task = TaskData(goal_b, time_left, self.velocity_command, self.residual, fell)
        data = StepData(base["lin_vel"], base["ang_vel"], base["gravity"], s["joint_pos"],
                        (s["joint_vel"] - self.last_joint_vel) / self.dt, s["torque"], self.action, self.last_action,
                        foot_vel, self.last_foot_vel, s["foot_force"], s["thigh_contact"], s["shank_contact"],
                        {}, self.actuation.effort_limit, s["torque_demand"], task)
        reward = self.rewards.compute(data)
        self.last_joint_vel, self.last_foot_pos, self.last_foot_vel = s["joint_vel"].copy(), s["foot_pos"].copy(), foot_vel
        done = fell | time_out
        extras: dict = {"time_outs": torch.from_numpy(time_out), "log": {},
                        "latent_command": torch.from_numpy(self.command.astype(np.float32))}
        ids = np.flatnonzero(done)
        if len(ids):
            extras["log"].update(self.rewards.pop_episode_sums(ids, steps[ids] * self.dt))
            extras["log"]["Episode/fall_rate"] = float(fell[ids].mean())
            extras["log"]["Episode/goal_distance"] = float(np.linalg.norm(goal_b[ids], axis=-1).mean())
            self.reset_envs(ids)
        regoal = np.flatnonzero(~done & (steps - self.goal_start >= self.goal_steps))
        if len(regoal):
            extras["log"]["Episode/reached_rate"] = float((np.linalg.norm(goal_b[regoal], axis=-1) < 0.5).mean())
            self._new_goals(regoal)
        self._push()
        self._obs = self._observations()
        return self._obs, torch.from_numpy(reward.astype(np.float32)), torch.from_numpy(done), extras

    # --- internals ---------------------------------------------------------------------------
    def reset_envs(self, ids: np.ndarray) -> None:
        """A random tile (within ``spawn_jitter`` x its size of its centre), standing in the default pose
        with a random heading; a new goal."""
        e = self.cfg["env"]
        k = len(ids)
        tiles = [self.terrain.tiles[i] for i in self.rng.integers(0, len(self.terrain.tiles), k)]
        jitter = e["spawn_jitter"]
        xy = np.array([t.center for t in tiles]) + self.rng.uniform(-jitter, jitter, (k, 2)) * np.array([[t.size] for t in tiles])
        yaw = self.rng.uniform(-np.pi, np.pi, k)
        qpos = np.zeros((k, self.backend.model.nq))
        feet = R.foot_positions_base(R.DEFAULT_Q)[:, :2]
        c, s = np.cos(yaw), np.sin(yaw)
        feet_w = xy[:, None, :] + np.einsum("fj,nij->nfi", feet, np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], 1))
        ground = np.maximum(self.terrain.height_at(feet_w).max(-1), self.terrain.height_at(xy))
        qpos[:, :2], qpos[:, 2] = xy, ground + R.DEFAULT_BASE_HEIGHT + 0.02
        qpos[:, 3:7] = np.stack([np.cos(yaw / 2), np.zeros(k), np.zeros(k), np.sin(yaw / 2)], -1)
        qpos[:, self.backend.qadr] = R.DEFAULT_Q
        self.backend.set_state(ids, qpos, np.zeros((k, self.backend.model.nv)))
        self.friction[ids] = self.rng.uniform(*e["friction_range"], k)
        self.payload[ids] = self.rng.uniform(*e["payload_range"], k)
        self.backend.set_friction(ids, self.friction[ids])
        self.backend.set_payload(ids, self.payload[ids])
        self.state = {key: v.copy() for key, v in self.backend.read().items()}
        self.action[ids] = self.last_action[ids] = self.low_action[ids] = self.residual[ids] = 0.0
        self.last_push[ids] = 0.0
        self.last_joint_vel[ids] = self.state["joint_vel"][ids]
        self.last_foot_pos[ids] = self.state["foot_pos"][ids]
        self.last_foot_vel[ids] = 0.0
        self.episode_length_buf[torch.from_numpy(ids)] = 0
        self.nominal.phase[ids] = self.rng.random((k, self.prior.channels))  # any point of the gait's cycle
        self.command[ids] = self._nominal_command(ids)
        if self.student is not None:
            self.extero_noise.reset(ids)
        self._new_goals(ids)

    def _nominal_command(self, ids: np.ndarray) -> np.ndarray:
        nom = self.nominal
        return LatentParams(nom.phase[ids], nom.frequency[ids], nom.amplitude[ids], nom.offset[ids]).command()

    def _new_goals(self, ids: np.ndarray) -> None:
        e = self.cfg["env"]
        k = len(ids)
        r = self.rng.uniform(*e["goal_distance"], k)
        ang = self.rng.uniform(-np.pi, np.pi, k)
        x0, x1, y0, y1 = self.terrain.extent
        xy = self.state["qpos"][ids, :2] + np.stack([r * np.cos(ang), r * np.sin(ang)], -1)
        self.goal[ids] = np.stack([np.clip(xy[:, 0], x0 + 0.5, x1 - 0.5), np.clip(xy[:, 1], y0 + 0.5, y1 - 0.5)], -1)
        self.goal_start[ids] = self.episode_length_buf.numpy()[ids]
        self.velocity_command[ids] = self.rng.uniform(*e["velocity_command"], k)

    def _push(self) -> None:
        e = self.cfg["env"]
        ids, kick = push(self.backend, self.rng, self.episode_length_buf.numpy(),
                         int(round(e["push_interval_s"] / self.dt)), e["push_max_vel"])
        self.last_push[ids] = kick

    def exteroception(self) -> tuple[np.ndarray, np.ndarray]:
        """(foot scans [N, 4 P] clipped to +-1, sparse LiDAR ranges [N, bins]) from the terrain itself
        (noiseless): ``foot_scan`` on the raster and the batched cone on Embree, the functions the
        perception node and the student's noise models build on."""
        s = self.state
        yaw = R.yaw_from_quat_wxyz(s["qpos"][:, 3:7])
        scan, _ = foot_scan(self.terrain.height_at, self.rings, s["foot_pos"], yaw)
        rot = R.quat_wxyz_to_matrix(s["qpos"][:, 3:7])
        lidar = s["qpos"][:, :3] + rot @ R.LIDAR_IN_BASE
        return np.clip(scan.reshape(self.num_envs, -1), -1.0, 1.0), self.cone.cast_batch(self.caster, lidar, rot)

    def _observations(self) -> TensorDict:
        s = self.state
        base = base_frame(s)
        scan, sparse = self.exteroception()
        goal_b = goal_in_base(self.goal, s["qpos"][:, :2], R.yaw_from_quat_wxyz(s["qpos"][:, 3:7]))
        latent = LatentParams.from_command(self.command, self.prior.channels).observation(self.prior.fab_mean, self.prior.fab_std)
        obs = self.layout.build({
            "base_lin_vel": base["lin_vel"], "base_ang_vel": base["ang_vel"], "projected_gravity": base["gravity"],
            "joint_pos": s["joint_pos"] - R.DEFAULT_Q, "joint_vel": s["joint_vel"], "last_action": self.action,
            "goal": goal_b, "velocity_command": self.velocity_command[:, None], "foot_scan": scan, "sparse_lidar": sparse,
            "latent": latent, "foot_force": s["foot_force"],
            "leg_contact": np.concatenate([s["thigh_contact"], s["shank_contact"]], -1).astype(np.float64),
            "friction": self.friction[:, None], "payload": self.payload[:, None], "push": self.last_push})
        t = torch.from_numpy(obs)
        if self.student is None:
            return TensorDict({"policy": t, "critic": t}, batch_size=[self.num_envs])
        n, noise, rng = self.num_envs, self.student.proprio_noise, self.rng
        proprio = {"base_lin_vel": base["lin_vel"], "base_ang_vel": base["ang_vel"], "projected_gravity": base["gravity"],
                   "joint_pos": s["joint_pos"] - R.DEFAULT_Q, "joint_vel": s["joint_vel"]}
        noisy = {k: v + rng.uniform(-noise[k], noise[k], v.shape) for k, v in proprio.items()}
        noisy_scan = self.extero_noise.foot_scans(scan.reshape(n, 4, -1)).reshape(n, -1)
        student = self.student_layout.build({
            **noisy, "last_action": self.action, "goal": goal_b, "velocity_command": self.velocity_command[:, None],
            "foot_scan": np.clip(noisy_scan, -1.0, 1.0), "sparse_lidar": self.extero_noise.sparse_ranges(sparse, self.cone.max_range),
            "latent": latent})
        return TensorDict({"teacher": t, "student": torch.from_numpy(student),
                           "nominal": torch.from_numpy(self.nominal.command().astype(np.float32))}, batch_size=[n])
