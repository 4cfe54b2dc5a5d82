"""The stepping interface every RL stage uses, and its CPU implementation on ``mujoco.batch``.

Rewards and observations only see the arrays this returns, so a GPU backend (MuJoCo Warp) can
replace ``MujocoBatchBackend`` without touching them.
"""

from __future__ import annotations

import copy
from typing import Protocol

import mujoco
import mujoco.batch
import numpy as np

from anymal_prior_sim import robot as R
from anymal_prior_sim.mjcf import TOUCH_SENSORS


class PhysicsBackend(Protocol):
    num_envs: int

    def set_state(self, ids: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> None: ...
    def step(self, q_target: np.ndarray, substeps: int) -> None: ...
    def read(self) -> dict[str, np.ndarray]: ...
    def set_friction(self, ids: np.ndarray, friction: np.ndarray) -> None: ...
    def set_payload(self, ids: np.ndarray, mass: np.ndarray) -> None: ...


class RobotIndices:
    """Where the robot's joints, actuators, feet and sensors sit in the model, by name (every
    backend reads its arrays through these, in ``robot.JOINT_NAMES`` order)."""

    def __init__(self, model: mujoco.MjModel, num_envs: int, actuation: R.Actuation | None):
        m = self.model = model
        self.num_envs = num_envs
        self.actuation = actuation or R.Actuation()
        self.qadr = np.array([m.joint(j).qposadr[0] for j in R.JOINT_NAMES])
        self.vadr = np.array([m.joint(j).dofadr[0] for j in R.JOINT_NAMES])
        self.act = np.array([m.actuator(j).id for j in R.JOINT_NAMES])
        self.foot_sites = np.array([m.site(f).id for f in R.FOOT_NAMES])
        self.touch = {n: m.sensor(n).adr[0] for n in TOUCH_SENSORS}
        self.foot_geoms = np.array([m.geom(f"{leg}_FOOT_collision").id for leg in R.LEG_NAMES])
        self.base_body = m.body("base").id


class MujocoBatchBackend(RobotIndices):
    """``nsim`` copies of one model stepped in C threads; state read through live bound arrays."""

    def __init__(self, model: mujoco.MjModel, num_envs: int, nthread: int = 2, actuation: R.Actuation | None = None):
        super().__init__(model, num_envs, actuation)
        self.batch = mujoco.batch.Batch(model, num_envs, nthread=nthread, persistent=True)
        self.qpos, self.qvel, self.ctrl = (self.batch.bind(k) for k in ("qpos", "qvel", "ctrl"))
        self._friction = self._mass = None
        self._demand = np.zeros((num_envs, R.NUM_JOINTS))
        self._saturated = np.zeros((num_envs, R.NUM_JOINTS))

    def set_state(self, ids: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> None:
        self.qpos[ids] = qpos
        self.qvel[ids] = qvel
        self.batch.forward(ids, stage=mujoco.mjtStage.mjSTAGE_VEL)

    def step(self, q_target: np.ndarray, substeps: int) -> None:
        """``substeps`` physics steps towards joint targets; the actuator model runs every physics
        step (one ``batch.step`` each), as in the simulator: the torque-speed envelope depends on the
        velocity of that step."""
        demand, saturated = np.zeros_like(self._demand), np.zeros_like(self._saturated)
        for _ in range(substeps):
            tau, d = self.actuation.torque(q_target, self.qpos[:, self.qadr], self.qvel[:, self.vadr])
            self.ctrl[:, self.act] = tau
            demand += np.abs(d)
            saturated += tau != d
            self.batch.step(nstep=1, stage=mujoco.mjtStage.mjSTAGE_VEL)
        self._demand, self._saturated = demand / substeps, saturated / substeps

    def read(self) -> dict[str, np.ndarray]:
        sd = self.batch.bind("sensordata")
        touch = lambda prefix: sd[:, [self.touch[f"{leg}_{prefix}_touch"] for leg in R.LEG_NAMES]]  # noqa: E731
        return {
            "qpos": self.qpos.copy(), "qvel": self.qvel.copy(),
            "joint_pos": self.qpos[:, self.qadr], "joint_vel": self.qvel[:, self.vadr],
            "torque": self.batch.bind("actuator_force")[:, self.act].copy(),
            "torque_demand": self._demand.copy(),  # mean |PD demand| over the last control period
            "torque_saturated": self._saturated.copy(),  # share of its physics steps the motor's envelope clipped
            "foot_pos": self.batch.bind("site_xpos")[:, self.foot_sites].copy(),
            "foot_force": touch("FOOT"), "thigh_contact": touch("THIGH") > 0, "shank_contact": touch("SHANK") > 0,
            "base_contact": sd[:, self.touch["base_touch"]] > 0,
        }

    def set_friction(self, ids: np.ndarray, friction: np.ndarray) -> None:
        if self._friction is None:
            self._friction = self.batch.expand("geom_friction")
        self._friction[np.ix_(ids, self.foot_geoms, [0])] = friction[:, None, None]

    def set_payload(self, ids: np.ndarray, mass: np.ndarray) -> None:
        if self._mass is None:
            self._mass = self.batch.expand("body_mass")
        # No set_const(): the dynamics read body_mass directly; what mj_setConst derives from it
        # (invweight0, used to scale constraint regularisation) stays nominal. Calling it on every
        # reset cost 9 % of the environment's step time.
        self._mass[ids, self.base_body] = R.BASE_MASS + mass


class TileWorldBackend(MujocoBatchBackend):
    """``MujocoBatchBackend`` in which each robot steps in a world of its own: robot i runs on a copy
    of ``worlds[world_of[i]]`` (models of one MjData layout: ``mjcf.build_models_alike``), so a robot
    pays only for the terrain it can reach. Friction and payload are written into the robot's own
    copy (``set_models`` replaces the batch's per-simulation fields); ``assign`` moves robots to
    other worlds (at a reset: their state is set afresh right after)."""

    def __init__(self, worlds: list[mujoco.MjModel], world_of: np.ndarray, nthread: int = 2,
                 actuation: R.Actuation | None = None):
        super().__init__(worlds[0], len(world_of), nthread, actuation)
        self.worlds = worlds
        self.world_of = np.asarray(world_of, dtype=np.int64).copy()
        self.models = [copy.copy(worlds[w]) for w in self.world_of]
        self.batch.set_models(self.models)

    def assign(self, ids: np.ndarray, worlds: np.ndarray) -> None:
        for i, w in zip(ids, worlds):
            if self.world_of[i] != w:
                self.models[i] = copy.copy(self.worlds[w])
                self.world_of[i] = w
        self.batch.set_models(self.models)

    def set_friction(self, ids: np.ndarray, friction: np.ndarray) -> None:
        for i, f in zip(ids, friction):
            self.models[i].geom_friction[self.foot_geoms, 0] = f
        self.batch.set_models(self.models)

    def set_payload(self, ids: np.ndarray, mass: np.ndarray) -> None:
        for i, m in zip(ids, mass):
            self.models[i].body_mass[self.base_body] = R.BASE_MASS + m  # no set_const: see MujocoBatchBackend
        self.batch.set_models(self.models)


def base_frame(state: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The base's rotation [N, 3, 3], velocities in the base frame and projected gravity, from a
    ``read()`` (what both environments' observations and rewards are written in)."""
    rot = R.quat_wxyz_to_matrix(state["qpos"][:, 3:7])
    return {"rot": rot, "lin_vel": np.einsum("nji,nj->ni", rot, state["qvel"][:, :3]), "ang_vel": state["qvel"][:, 3:6],
            "gravity": -rot[:, 2, :]}  # R^T (0, 0, -1)


def push(backend: PhysicsBackend, rng: np.random.Generator, steps: np.ndarray, every: int,
         max_vel: float) -> tuple[np.ndarray, np.ndarray]:
    """Every ``every`` steps of its episode a robot's base gets a random planar velocity kick up to
    ``max_vel``; -> (robots pushed now, their kicks [k, 2])."""
    if every <= 0 or max_vel <= 0:
        return np.zeros(0, dtype=np.int64), np.zeros((0, 2))
    ids = np.flatnonzero((steps % every == 0) & (steps > 0))
    kick = np.zeros((0, 2))
    if len(ids):
        kick = rng.uniform(-max_vel, max_vel, (len(ids), 2))
        qpos, qvel = backend.qpos[ids].copy(), backend.qvel[ids].copy()
        qvel[:, :2] += kick
        backend.set_state(ids, qpos, qvel)
    return ids, kick


def raw_steps_per_s(model: mujoco.MjModel, num_envs: int, nthread: int, steps: int = 200,
                    models: list[mujoco.MjModel] | None = None, qpos0: np.ndarray | None = None) -> float:
    """Physics alone on the same worlds (for the benchmark): steps of all envs per second, the robots
    (at ``qpos0`` [N, nq], else the model's) held by the actuator model's standing torques refreshed
    once per 4 steps (torque motors: zero control would let them collapse, which is not the stepping
    being compared)."""
    import time

    b = mujoco.batch.Batch(model, num_envs, nthread=nthread, persistent=True)
    if models is not None:  # each robot in a world of its own (TileWorldBackend)
        b.set_models(models)
    qpos, qvel, ctrl = (b.bind(k) for k in ("qpos", "qvel", "ctrl"))
    if qpos0 is not None:
        qpos[:] = qpos0
        b.forward()
    qadr = np.array([model.joint(j).qposadr[0] for j in R.JOINT_NAMES])
    vadr = np.array([model.joint(j).dofadr[0] for j in R.JOINT_NAMES])
    act, ids = R.Actuation(), np.array([model.actuator(j).id for j in R.JOINT_NAMES])
    t0 = time.perf_counter()
    for _ in range(steps // 4):
        ctrl[:, ids], _ = act.torque(R.DEFAULT_Q, qpos[:, qadr], qvel[:, vadr])
        b.step(nstep=4)
    return num_envs * (steps // 4) * 4 / (time.perf_counter() - t0)
