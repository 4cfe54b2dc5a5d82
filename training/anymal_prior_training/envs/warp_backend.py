"""``PhysicsBackend`` on MuJoCo Warp: the same worlds, arrays and actuator model as
``MujocoBatchBackend``, stepped by ``mujoco_warp`` on a GPU (or, slowly, on the CPU).

Selected with ``env.backend: warp`` (``env.warp_device`` names the device). The state stays where
Warp keeps it: the actuator model (``robot.Actuation``, the one definition) runs in torch on
zero-copy views of Warp's ``qpos``/``qvel``/``ctrl`` every physics step, so nothing is copied per
step; ``read`` copies once per control step into the numpy arrays the environment's rewards and
observations use (moving that math to torch would remove the last copy; not done).

Differences from ``mujoco.batch`` that are inherent: Warp computes in float32 (mujoco.batch in
float64), and its solver runs a fixed iteration budget in parallel rather than to tolerance, so
trajectories agree closely at first and drift apart over seconds (measured in
``tests/test_warp_backend.py`` and the README).
"""

from __future__ import annotations

import mujoco
import numpy as np
import torch

from anymal_prior_sim import robot as R
from anymal_prior_sim.mjcf import build_model
from anymal_prior_sim.terrain import generate

from .backend import MujocoBatchBackend, RobotIndices


def _warp():
    try:
        import mujoco_warp as mjw
        import warp as wp
    except ImportError as e:  # an optional backend: say what to install
        raise ImportError(f"env.backend 'warp' needs the mujoco-warp and warp-lang packages ({e})") from None
    wp.config.log_level = wp.LOG_WARNING  # no line per kernel module loaded
    return wp, mjw


class MujocoWarpBackend(RobotIndices):
    def __init__(self, model: mujoco.MjModel, num_envs: int, actuation: R.Actuation | None = None,
                 device: str = "cpu", nconmax: int | None = None, njmax: int | None = None):
        wp, mjw = _warp()
        self.wp, self.mjw = wp, mjw
        super().__init__(model, num_envs, actuation)
        self.device = device
        with wp.ScopedDevice(device):
            self.m = mjw.put_model(model)
            d0 = mujoco.MjData(model)
            mujoco.mj_forward(model, d0)
            self.d = mjw.put_data(model, d0, nworld=num_envs, nconmax=nconmax or 24 * 4, njmax=njmax or 24 * 4 * 4)
        t = wp.to_torch
        self.qpos_t, self.qvel_t, self.ctrl_t = t(self.d.qpos), t(self.d.qvel), t(self.d.ctrl)
        self._qadr_t = torch.as_tensor(self.qadr, device=self.qpos_t.device)
        self._vadr_t = torch.as_tensor(self.vadr, device=self.qpos_t.device)
        self._act_t = torch.as_tensor(self.act, device=self.qpos_t.device)
        self._demand = torch.zeros((num_envs, R.NUM_JOINTS), device=self.qpos_t.device)
        self._saturated = torch.zeros_like(self._demand)
        self._sensordata = None

    # --- the PhysicsBackend interface --------------------------------------------------------
    @property
    def qpos(self) -> np.ndarray:
        return self.qpos_t.cpu().numpy().astype(np.float64)

    @property
    def qvel(self) -> np.ndarray:
        return self.qvel_t.cpu().numpy().astype(np.float64)

    def set_state(self, ids: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> None:
        i = torch.as_tensor(np.asarray(ids), device=self.qpos_t.device)
        self.qpos_t[i] = torch.as_tensor(qpos, dtype=self.qpos_t.dtype, device=self.qpos_t.device)
        self.qvel_t[i] = torch.as_tensor(qvel, dtype=self.qvel_t.dtype, device=self.qvel_t.device)
        with self.wp.ScopedDevice(self.device):
            self.mjw.forward(self.m, self.d)  # all worlds: the others' derived values do not change
        self._sensordata = None

    def step(self, q_target: np.ndarray, substeps: int) -> None:
        """As ``MujocoBatchBackend.step``: the actuator model every physics step, here in torch on
        Warp's own arrays."""
        target = torch.as_tensor(q_target, dtype=self.qpos_t.dtype, device=self.qpos_t.device)
        demand, saturated = torch.zeros_like(self._demand), torch.zeros_like(self._saturated)
        with self.wp.ScopedDevice(self.device):
            for _ in range(substeps):
                tau, dem = self.actuation.torque(target, self.qpos_t[:, self._qadr_t], self.qvel_t[:, self._vadr_t])
                self.ctrl_t[:, self._act_t] = tau
                demand += dem.abs()
                saturated += tau != dem
                self.mjw.step(self.m, self.d)
            # as mujoco.batch's step(stage=VEL): positions and velocities (sites) of the state reached,
            # contact sensors (acceleration stage) as the last step computed them
            self._sensordata = self.wp.clone(self.d.sensordata)
            self.mjw.fwd_position(self.m, self.d)
            self.mjw.fwd_velocity(self.m, self.d)
        self._demand, self._saturated = demand / substeps, saturated / substeps

    def read(self) -> dict[str, np.ndarray]:
        np_ = lambda a: a.numpy().astype(np.float64)  # noqa: E731 - one copy per field per control step
        sd = np_(self._sensordata if self._sensordata is not None else self.d.sensordata)
        touch = lambda prefix: sd[:, [self.touch[f"{leg}_{prefix}_touch"] for leg in R.LEG_NAMES]]  # noqa: E731
        qpos, qvel = np_(self.d.qpos), np_(self.d.qvel)
        return {
            "qpos": qpos, "qvel": qvel, "joint_pos": qpos[:, self.qadr], "joint_vel": qvel[:, self.vadr],
            "torque": np_(self.d.actuator_force)[:, self.act], "torque_demand": self._demand.cpu().numpy().astype(np.float64),
            "torque_saturated": self._saturated.cpu().numpy().astype(np.float64),
            "foot_pos": np_(self.d.site_xpos)[:, self.foot_sites],
            "foot_force": touch("FOOT"), "thigh_contact": touch("THIGH") > 0, "shank_contact": touch("SHANK") > 0,
            "base_contact": sd[:, self.touch["base_touch"]] > 0,
        }

    def set_friction(self, ids: np.ndarray, friction: np.ndarray) -> None:
        f = self._per_world("geom_friction")  # [num_envs, ngeom, 3], a view of Warp's array
        i = torch.as_tensor(np.asarray(ids), device=f.device)
        f[i[:, None], torch.as_tensor(self.foot_geoms, device=f.device), 0] = \
            torch.as_tensor(friction, dtype=f.dtype, device=f.device)[:, None]

    def set_payload(self, ids: np.ndarray, mass: np.ndarray) -> None:
        b = self._per_world("body_mass")  # as MujocoBatchBackend: no set_const
        b[torch.as_tensor(np.asarray(ids), device=b.device), self.base_body] = \
            torch.as_tensor(R.BASE_MASS + mass, dtype=b.dtype, device=b.device)

    def _per_world(self, name: str) -> torch.Tensor:
        """A model field with one row per world, as a zero-copy torch view. Warp broadcasts a leading
        dimension of 1; the first call replaces such a field by ``num_envs`` copies, once, so resets
        write in place rather than allocating."""
        old = getattr(self.m, name)
        if old.shape[0] != self.num_envs:
            rows = np.repeat(old.numpy(), self.num_envs, axis=0)
            setattr(self.m, name, self.wp.array(rows, dtype=old.dtype, device=self.device))
        return self.wp.to_torch(getattr(self.m, name))


def compare_with_batch(terrain: str, steps: int, n: int = 4) -> list[dict]:
    """Both backends from the same states, friction, payload and joint targets; per control step the
    largest absolute difference of each field (the equivalence test, and ``bench_warp --equivalence``)."""

    tr = generate(terrain, 0.5, 0)
    model = build_model(tr, R.Timing(), R.Actuation())
    backends = MujocoWarpBackend(model, n, device="cpu"), MujocoBatchBackend(model, n, 1)
    qpos, qvel = np.zeros((n, model.nq)), np.zeros((n, model.nv))
    x, y = tr.spawn
    qpos[:, 0], qpos[:, 1], qpos[:, 3] = x + 0.3 * np.arange(n), y, 1.0
    qpos[:, 2] = R.spawn_base_height(tr.height_at, qpos[:, :2], np.zeros(n))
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
            if not all(np.isfinite(v).all() for v in s.values()):
                raise FloatingPointError(f"non-finite state on {terrain}")
        e = {k: np.abs(w[k] - c[k]).max() for k in ("joint_pos", "foot_pos", "foot_force", "torque", "torque_demand")}
        e["base_pos"] = np.abs(w["qpos"][:, :3] - c["qpos"][:, :3]).max()
        out.append(e)
    return out
