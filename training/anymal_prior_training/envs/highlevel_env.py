"""The high-level teacher's environment: goals on the rough course, the frozen prior in the loop.

rsl-rl's VecEnv, like the low-level's: observation groups ``policy`` and ``critic`` (the same
``observations.teacher_policy`` layout: the teacher is privileged already), auto-reset, time-outs in
``extras["time_outs"]``, per-term reward logs. Robots are ``mujoco.batch`` copies of one course
(``env.terrain``), each spawned on a random tile and given a goal ``env.goal_distance`` away every
``env.goal_interval_s`` (the paper's T); the reward is the paper's high-level table.

Robots step in tile worlds (``tile_worlds.TileWorlds``: each robot in a world holding only its
own tile of the course) and, with ``env.curriculum``, climb the levels of their terrain type
(``tile_worlds.Curriculum``); goals are placed on the robot's tile, off the high obstacles.

The action [N, 28] is ``HIGHLEVEL_ACTION``: a latent action [16], then joint residuals [12]. The
latent action is read around a nominal latent the environment runs per robot (``env.nominal``):
``goal_steered``, the library motion the policy node's motion control would choose for the robot's
goal this step (``policy_core.goal_twist``, ``MotionCommander.nearest_batch``; a new motion starts
from its start latent), or ``walk_forward``, the ``env.nominal_motion`` start latent throughout;
either is propagated the documented way (phase advanced by its frequency every step). Per channel the
four numbers are (phase shift in ``env.latent_phase_scale`` cycles, f, a, b in the dataset's std)
added to that nominal, so a zero action runs the nominal motion and PPO's first noise explores near
motions the prior knows. The sum is an absolute command in ``latent.from_command``'s form: what the
prior runs on, what the teacher observes next step (``latent``), and what ``extras["latent_command"]``
returns for distilling the student, which outputs absolute commands (``policy_core._goal_step``).
The joint action is the prior's action plus the residual, as on the robot: ``env.residual_scale`` x the
residual action, around a nominal residual that is zero, or with ``env.swing_fold`` > 0 that fold on
the unloaded legs (``swing_fold``: a zero action then clears low steps).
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
from anymal_prior_policy.policy_core import CoreParams, goal_twist
from anymal_prior_policy.runtime import MotionCommander
from anymal_prior_policy.sparse_lidar import SparseCone
from anymal_prior_sim import robot as R
from anymal_prior_sim.params import ConfigError
from anymal_prior_sim.terrain import TerrainParams, generate

from .backend import PhysicsBackend, TileWorldBackend, base_frame, push
from .foot_edges import loaded_on_edge, step_like
from .frozen_prior import FrozenPrior
from .rewards import RewardTable, StepData, TaskData
from .swing_fold import swing_fold
from .tile_worlds import Curriculum, CurriculumOutcome, TileWorlds

LATENT_SIZE, RESIDUAL_SIZE = (size for _, size in HIGHLEVEL_ACTION)


def terrain_params(tile_size: float, levels: int | None = None, step_height: tuple[float, float] | None = None) -> TerrainParams:
    """The generator's geometry with tiles of ``tile_size`` (the evaluation's are larger, so that
    a 5 m goal stays on the tile: the obstacle count grows with the tile's area, so their density
    is the training tiles'), the curriculum course's ``levels`` and the stairs' ``step_height`` at
    difficulty 0 and 1 (the generator's where None)."""
    p = TerrainParams()
    scale = (tile_size / p.tile_size) ** 2
    return TerrainParams(tile_size=tile_size, obstacle_count=tuple(int(round(c * scale)) for c in p.obstacle_count),
                         curriculum_levels=levels or p.curriculum_levels, step_height=tuple(step_height or p.step_height))


def fall_causes(height: np.ndarray, gravity: np.ndarray, min_base_height: float, max_tilt: float) -> tuple[np.ndarray, np.ndarray]:
    """(low, tilted) [...] of bases ``height`` [...] above the terrain under them with projected
    gravity [..., 3]: the termination rule with the base's touch sensor (a fall is low | tilted |
    base contact); the deployed-path evaluation judges by it too."""
    return height < min_base_height, -gravity[..., 2] < np.sqrt(1.0 - max_tilt ** 2)


def goal_in_base(goal_xy: np.ndarray, base_xy: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Goals [N, 2] in the yaw-aligned base frame, as ``policy_core.goal_in_base`` for one robot."""
    d = goal_xy - base_xy
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], -1)


def absolute_action(action, nominal_command, fab_std, phase_scale: float, residual_scale: float):
    """The teacher's action [N, 28] (latent action around the nominal, residual action) in the
    student's form: the absolute latent command (phase unwrapped: ``from_command`` wraps it) and the
    residual in the prior's action units. ``nominal_command`` [N, 16] is the nominal latent command,
    or [N, 28] that and the nominal residual (prior units: ``swing_fold``'s) the residual action is
    read around. numpy or torch alike; the one definition both use."""
    n, c = action.shape[0], fab_std.shape[-1]
    r, nom = action[:, :LATENT_SIZE].reshape(n, c, 4), nominal_command[:, :LATENT_SIZE].reshape(n, c, 4)
    lat = [nom[..., 0] + phase_scale * r[..., 0]] + [nom[..., k] + fab_std[k - 1] * r[..., k] for k in (1, 2, 3)]
    stack = (lambda xs: np.stack(xs, -1)) if isinstance(action, np.ndarray) else (lambda xs: torch.stack(xs, -1))
    cat = np.concatenate if isinstance(action, np.ndarray) else torch.cat
    residual = residual_scale * action[:, LATENT_SIZE:]
    if nominal_command.shape[-1] == LATENT_SIZE + RESIDUAL_SIZE:
        residual = residual + nominal_command[:, LATENT_SIZE:]
    return cat([stack(lat).reshape(n, LATENT_SIZE), residual], -1)


@dataclass(frozen=True)
class StudentObservation:
    """What the student sees in distillation (``observations.student_policy``), with noise: uniform
    noise on proprioception (half-width per term, in its physical unit) and the exteroception's
    noise and fault models (``ExteroNoise``); the values are ``configs/student.yaml``'s."""

    proprio_noise: dict[str, float]
    extero: ExteroNoiseConfig
    cone_period_steps: int = 1  # the sparse cone as the node gets it: from the last LiDAR scan, this many steps apart


class HighLevelEnv(VecEnv):
    """``student``: distillation's form. Observation groups ``teacher`` (the teacher's, noiseless),
    ``student`` (``student_policy`` with noise) and ``nominal`` (the nominal latent command and
    residual [N, 28], which turn the teacher's actions into the student's); actions in the student's form (absolute latent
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
        self.terrain_params = terrain_params(e["tile_size"], e["curriculum_levels"], e["step_height"])
        if 4 * prior.channels != LATENT_SIZE:
            raise ConfigError(f"the prior has {prior.channels} latent channels; the high-level action holds {LATENT_SIZE // 4}")
        self.terrain = generate(e["terrain"], e["difficulty"], e["seed"], self.terrain_params)
        self.worlds = TileWorlds(self.terrain, self.timing, self.actuation, e["nthread"], separate=e["worlds"] == "tiles")
        self.curriculum = Curriculum(self.terrain.tiles, n, e["start_level"], self.rng, e["terrain_shares"],
                                     e["curriculum_random_share"]) \
            if e["curriculum"] else None
        self.tile_of = self.curriculum.world(np.arange(n)) if self.curriculum else self.rng.integers(0, len(self.worlds.tiles), n)
        self.backend = backend or TileWorldBackend(self.worlds.models, self.worlds.world_of_tile[self.tile_of], e["nthread"],
                                                   self.actuation)
        self.cone, self.rings = SparseCone(), RingPattern()
        self.layout = teacher_policy(4 * self.rings.points_per_foot, self.cone.size, prior.channels)
        self.student = student
        if student is not None:
            self.student_layout = student_policy(4 * self.rings.points_per_foot, self.cone.size, prior.channels)
            self.extero_noise = ExteroNoise(n, 4, student.extero, np.random.default_rng(seed + 1))
            self.cone_rng = np.random.default_rng(seed + 2)  # its own: the student's env draws goals as the teacher's
            self.cone_phase = np.zeros(n, dtype=np.int64)    # the step of its period at which a robot's scan comes
            self.cone_held = np.full((n, self.cone.size), self.cone.max_range, dtype=np.float32)
            self.cone_stale = np.ones(n, dtype=bool)
        self.rewards = RewardTable(cfg["rewards"], self.dt, n)
        # the feet-on-edge flags cost five raster lookups a foot: computed only for a table that charges them
        self.count_edges = cfg["rewards"].get("feet_edge", {}).get("weight", 0.0) != 0.0
        self.step_like = step_like(self.terrain.tiles)
        names = [m["name"] for m in prior.runtime.motions if e["nominal_motion"] in m["name"]]
        if not names:
            raise ConfigError(f"env.nominal_motion: {e['nominal_motion']!r} names no motion of the prior")
        self.chooser, self.steering = MotionCommander(prior.runtime), CoreParams()
        self.start_commands = np.array([m["start_latent"] for m in prior.runtime.motions], dtype=np.float64)
        self.nominal_index = np.full(n, prior.runtime.motion_index(names[0]))  # the library motion the nominal runs
        self.nominal = LatentParams.from_command(self.start_commands[self.nominal_index], prior.channels)
        self.goals_given, self.goals_reached = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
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

    def nominal_residual(self) -> np.ndarray:
        """[N, 12] the residual (prior units) a zero residual action runs in the current state:
        ``env.swing_fold`` on the unloaded legs, zero where it is 0."""
        fold = self.cfg["env"]["swing_fold"]
        if fold == 0.0:
            return np.zeros((self.num_envs, RESIDUAL_SIZE))
        return swing_fold(self.state["foot_force"], fold, self.actuation.action_scale)

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        e = self.cfg["env"]
        a = np.clip(actions.detach().cpu().numpy().astype(np.float64), -e["clip_actions"], e["clip_actions"])
        if e["nominal"] == "goal_steered":
            self._steer_nominal(np.arange(self.num_envs))
        if self.student is None:
            latent = self.latent_from_action(a[:, :LATENT_SIZE])
            self.residual = self.nominal_residual() + e["residual_scale"] * a[:, LATENT_SIZE:]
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
        ground = self.worlds.height_at(s["qpos"][:, None, :2], self.tile_of)[:, 0]
        low, tilted = fall_causes(s["qpos"][:, 2] - ground, base["gravity"], e["min_base_height"], e["max_tilt"])
        fell = low | tilted | s["base_contact"]
        time_out = steps >= self.max_episode_length
        goal_b = goal_in_base(self.goal, s["qpos"][:, :2], R.yaw_from_quat_wxyz(s["qpos"][:, 3:7]))
        time_left = (self.goal_start + self.goal_steps - steps) * self.dt
        task = TaskData(goal_b, time_left, self.velocity_command, self.residual, fell)
        data = StepData(base["lin_vel"], base["ang_vel"], base["gravity"], s["joint_pos"],
                        (s["joint_vel"] - self.last_joint_vel) / self.dt, s["torque"], self.action, self.last_action,
                        foot_vel, self.last_foot_vel, s["foot_force"], s["thigh_contact"], s["shank_contact"],
                        {}, self.actuation.effort_limit, s["torque_demand"], task,
                        self._feet_on_edge(s) if self.count_edges else None)
        reward = self.rewards.compute(data)
        self.last_joint_vel, self.last_foot_pos, self.last_foot_vel = s["joint_vel"].copy(), s["foot_pos"].copy(), foot_vel
        done = fell | time_out
        extras: dict = {"time_outs": torch.from_numpy(time_out), "log": {},
                        "latent_command": torch.from_numpy(self.command.astype(np.float32)),
                        # per robot, what ended a fall this step (several may): the evaluation counts them
                        "fall_causes": {"low": low & fell, "tilt": tilted & fell, "base_contact": s["base_contact"] & fell}}
        ended = np.flatnonzero(~fell & (steps - self.goal_start >= self.goal_steps))  # goals whose interval is over
        if len(ended):
            reached = np.linalg.norm(goal_b[ended], axis=-1) < e["reach_radius"]
            self.goals_given[ended] += 1
            self.goals_reached[ended] += reached
            extras["log"]["Episode/reached_rate"] = float(reached.mean())
            if self.curriculum is not None:
                extras["log"].update(self._by_type("Reached", ended, reached))
        ids = np.flatnonzero(done)
        if len(ids):
            extras["log"].update(self.rewards.pop_episode_sums(ids, steps[ids] * self.dt))
            extras["log"]["Episode/fall_rate"] = float(fell[ids].mean())
            if fell[ids].any():  # what ended the falls (one fall may meet several)
                f = ids[fell[ids]]
                extras["log"].update({"Fall/low": float(low[f].mean()), "Fall/tilt": float(tilted[f].mean()),
                                      "Fall/base_contact": float(s["base_contact"][f].mean())})
            extras["log"]["Episode/goal_distance"] = float(np.linalg.norm(goal_b[ids], axis=-1).mean())
            if self.curriculum is not None:
                self.curriculum.update(ids, CurriculumOutcome(fell[ids], self.goals_given[ids], self.goals_reached[ids]))
                extras["log"].update(self._by_type("Falls", ids, fell[ids]))
                extras["log"].update({f"Curriculum/{k}": v for k, v in self.curriculum.mean_levels().items()})
            self.reset_envs(ids)
        regoal = np.setdiff1d(ended, ids)
        if len(regoal):
            self._new_goals(regoal)
        self._push()
        self._obs = self._observations()
        return self._obs, torch.from_numpy(reward.astype(np.float32)), torch.from_numpy(done), extras

    def restore_curriculum(self, state: dict) -> list[str]:
        """Curriculum levels saved by an earlier run (``Curriculum.state``, a checkpoint's
        ``infos``): every robot starts a new episode on its restored level. Returns the types
        restored (none without a curriculum)."""
        if self.curriculum is None:
            return []
        types = self.curriculum.restore(state)
        self.reset_envs(np.arange(self.num_envs))
        self._obs = self._observations()
        return types

    # --- internals ---------------------------------------------------------------------------
    def _feet_on_edge(self, s: dict) -> np.ndarray:
        """[N, 4] loaded feet on an edge, on the robots whose tile is step-like (``foot_edges``)."""
        edge = loaded_on_edge(lambda xy: self.worlds.height_at(xy, self.tile_of), s["foot_pos"], s["foot_force"])
        return edge & self.step_like[self.tile_of][:, None]

    def _by_type(self, prefix: str, ids: np.ndarray, flags: np.ndarray) -> dict[str, torch.Tensor]:
        """``{prefix/type: the flags of that type's robots}``, one entry per episode or goal: rsl-rl's
        logger concatenates them over an iteration, so the logged mean is the iteration's share by
        terrain type (where the overall Episode/ rates hide which terrain the falls come from)."""
        kinds = self.curriculum.type_of[ids]
        return {f"{prefix}/{name}": torch.from_numpy(flags[kinds == k].astype(np.float32))
                for k, name in enumerate(self.curriculum.types) if (kinds == k).any()}

    def reset_envs(self, ids: np.ndarray) -> None:
        """The robot's tile (its curriculum level's, else a random one), within ``spawn_jitter`` x its
        size of its centre, standing in the default pose with a random heading; a new goal."""
        e = self.cfg["env"]
        k = len(ids)
        tile = self.curriculum.world(ids) if self.curriculum else self.rng.integers(0, len(self.worlds.tiles), k)
        self.tile_of[ids] = tile
        if isinstance(self.backend, TileWorldBackend):
            self.backend.assign(ids, self.worlds.world_of_tile[tile])
        tiles = [self.worlds.tiles[w] for w in tile]
        jitter = e["spawn_jitter"]
        xy = np.array([t.center for t in tiles]) + self.rng.uniform(-jitter, jitter, (k, 2)) * np.array([[t.size] for t in tiles])
        yaw = self.rng.uniform(-np.pi, np.pi, k)
        qpos = np.zeros((k, self.backend.model.nq))
        qpos[:, :2], qpos[:, 2] = xy, R.spawn_base_height(lambda p: self.worlds.height_at(p, tile), xy, yaw)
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
        self.goals_given[ids] = self.goals_reached[ids] = 0
        if self.student is not None:
            self.extero_noise.reset(ids)
            self.cone_phase[ids] = self.cone_rng.integers(0, self.student.cone_period_steps, k)
            self.cone_stale[ids] = True
        self._new_goals(ids)
        if e["nominal"] == "goal_steered":  # as motion control starts toward the goal
            self.nominal_index[ids] = -1
            self._steer_nominal(ids)
        else:
            self.nominal.phase[ids] = self.rng.random((k, self.prior.channels))  # any point of the gait's cycle
        self.command[ids] = self._nominal_command(ids)

    def _nominal_command(self, ids: np.ndarray) -> np.ndarray:
        nom = self.nominal
        return LatentParams(nom.phase[ids], nom.frequency[ids], nom.amplitude[ids], nom.offset[ids]).command()

    def _steer_nominal(self, ids: np.ndarray) -> None:
        """The goal-steered nominal for robots ``ids`` this step: motion control's choice for their
        goal; a robot whose choice changes starts the new motion's start latent."""
        q = self.state["qpos"][ids]
        goal_b = goal_in_base(self.goal[ids], q[:, :2], R.yaw_from_quat_wxyz(q[:, 3:7]))
        index = self.chooser.nearest_batch(goal_twist(goal_b, self.steering))
        new = index != self.nominal_index[ids]
        if new.any():
            rows = ids[new]
            start = LatentParams.from_command(self.start_commands[index[new]], self.prior.channels)
            for k in ("phase", "frequency", "amplitude", "offset"):
                getattr(self.nominal, k)[rows] = getattr(start, k)
            self.nominal_index[rows] = index[new]

    def _new_goals(self, ids: np.ndarray, tries: int = 16) -> None:
        """Goals ``goal_distance`` away in a random direction, on the robot's tile ``goal_margin``
        inside its edges and, on tiles with high obstacles, not within 0.5 m of one: the first of
        ``tries`` draws that fits (the last draw, moved onto the tile, if none does)."""
        e = self.cfg["env"]
        k = len(ids)
        r = self.rng.uniform(*e["goal_distance"], (k, tries))
        ang = self.rng.uniform(-np.pi, np.pi, (k, tries))
        xy = self.state["qpos"][ids, None, :2] + np.stack([r * np.cos(ang), r * np.sin(ang)], -1)  # [k, tries, 2]
        b, m = self.worlds.tile_bounds[self.tile_of[ids]][:, None], e["goal_margin"]
        ok = (xy[..., 0] >= b[..., 0] + m) & (xy[..., 0] <= b[..., 1] - m) & (xy[..., 1] >= b[..., 2] + m) & (xy[..., 1] <= b[..., 3] - m)
        ring = 0.5 * np.stack([np.cos(np.arange(8) * np.pi / 4), np.sin(np.arange(8) * np.pi / 4)], -1)
        near = np.concatenate([xy[:, :, None], xy[:, :, None] + ring], 2)  # [k, tries, 9, 2]
        tall = self.worlds.height_at(near.reshape(k, -1, 2), self.tile_of[ids]).reshape(k, tries, 9).max(-1)
        ok &= tall < self.terrain_params.obstacle_height[0] - 0.05  # no tile but the obstacles' is this high near a goal
        first = np.where(ok.any(1), np.argmax(ok, 1), tries - 1)
        pick = xy[np.arange(k), first]
        self.goal[ids] = np.clip(pick, b[:, 0, [0, 2]] + m, b[:, 0, [1, 3]] - m)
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
        scan, _ = foot_scan(lambda xy: self.worlds.height_at(xy, self.tile_of), self.rings, s["foot_pos"], yaw)
        rot = R.quat_wxyz_to_matrix(s["qpos"][:, 3:7])
        lidar = self.worlds.ray_origins(s["qpos"][:, :3] + rot @ R.LIDAR_IN_BASE, self.tile_of)
        return np.clip(scan.reshape(self.num_envs, -1), -1.0, 1.0), self.cone.cast_batch(self.worlds.caster, lidar, rot)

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
        # The node's cone comes from the last 10 Hz scan (0-100 ms old, cast from where the robot was
        # then); its foot scans read the map at the feet's current places, which a static terrain
        # makes current.
        due = self.cone_stale | ((self.episode_length_buf.numpy() + self.cone_phase) % self.student.cone_period_steps == 0)
        self.cone_held[due], self.cone_stale[due] = sparse[due], False
        student = self.student_layout.build({
            **noisy, "last_action": self.action, "goal": goal_b, "velocity_command": self.velocity_command[:, None],
            "foot_scan": np.clip(noisy_scan, -1.0, 1.0), "sparse_lidar": self.extero_noise.sparse_ranges(self.cone_held, self.cone.max_range),
            "latent": latent})
        return TensorDict({"teacher": t, "student": torch.from_numpy(student),
                           "nominal": torch.from_numpy(np.concatenate([self.nominal.command(), self.nominal_residual()], -1)
                                                       .astype(np.float32))}, batch_size=[n])
