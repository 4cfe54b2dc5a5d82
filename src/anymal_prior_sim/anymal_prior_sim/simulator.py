"""The ROS-free simulation core: ANYmal-D with PD actuation on a generated terrain.

The bridge node is a thin ROS shell around this; tests and benchmarks drive it directly.
Joint data cross this boundary only in ``robot.JOINT_NAMES`` order, mapped from the model by name.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from . import robot as R
from .mjcf import build_model
from .sensors import ElevationMapSpec, LidarCaster, LidarPattern, elevation_map
from .terrain import Terrain, TerrainParams, generate


@dataclass
class SimConfig:
    """Everything the simulator needs; the bridge fills it from its ROS parameters."""

    terrain: str = "mixed"
    difficulty: float = 0.5
    seed: int = 0
    timing: R.Timing = field(default_factory=R.Timing)
    actuation: R.Actuation = field(default_factory=R.Actuation)
    lidar: LidarPattern = field(default_factory=LidarPattern)
    elevation: ElevationMapSpec = field(default_factory=ElevationMapSpec)
    elevation_noise_std: float = 0.0
    lidar_caster: str = "embree"  # or "mujoco": mj_multiRay, the reference
    terrain_params: TerrainParams = field(default_factory=TerrainParams)


@dataclass
class BaseState:
    position: np.ndarray      # [m] world
    quat_wxyz: np.ndarray
    lin_vel_body: np.ndarray  # [m/s] in the base frame
    ang_vel_body: np.ndarray  # [rad/s] in the base frame


# bodies with a touch sensor besides the feet (mjcf.TOUCH_SENSORS), as body_contacts() returns them
BODY_CONTACT_NAMES: tuple[str, ...] = ("base",) + tuple(f"{leg}_THIGH" for leg in R.LEG_NAMES) + tuple(
    f"{leg}_SHANK" for leg in R.LEG_NAMES)
RESET_MARGIN_M = 5.0  # resets may land on the ground plane around the terrain, not kilometres away


def _index(ids) -> slice | np.ndarray:
    """MuJoCo addresses of the joints in JOINT_NAMES order: a slice where they are consecutive (a
    view, not the copy a fancy index makes, in every physics step's reads), else the index array."""
    ids = np.fromiter(ids, dtype=np.int64)
    if len(ids) and np.array_equal(ids, np.arange(ids[0], ids[0] + len(ids))):
        return slice(int(ids[0]), int(ids[0]) + len(ids))
    return ids


class Simulator:
    """One MuJoCo world. ``step_control`` advances one policy period (``timing.decimation`` physics steps)."""

    def __init__(self, config: SimConfig | None = None):
        self.config = config or SimConfig()
        self.rng = np.random.default_rng(self.config.seed)
        self.set_terrain(self.config.terrain, self.config.difficulty, self.config.seed)

    # --- world ---------------------------------------------------------------------------
    def set_terrain(self, name: str, difficulty: float, seed: int, params: TerrainParams | None = None) -> None:
        """Rebuild the world on a generated terrain; ``params`` (the generator's geometry, e.g.
        ``terrain.tile_geometry``) replaces the configured one from then on."""
        params = self.config.terrain_params if params is None else params
        terrain = generate(name, difficulty, seed, params)  # raises before anything changes
        self.config.terrain_params = params
        now = self.data.time if hasattr(self, "data") else 0.0
        self.terrain: Terrain = terrain
        self.model = build_model(terrain, self.config.timing, self.config.actuation)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._qadr = _index(m.joint(j).qposadr[0] for j in R.JOINT_NAMES)
        self._vadr = _index(m.joint(j).dofadr[0] for j in R.JOINT_NAMES)
        self._act = _index(m.actuator(j).id for j in R.JOINT_NAMES)
        self._base = m.body("base").id
        self._foot_touch = np.array([m.sensor(f"{leg}_FOOT_touch").adr[0] for leg in R.LEG_NAMES])
        self._body_touch = np.array([m.sensor(f"{b}_touch").adr[0] for b in BODY_CONTACT_NAMES])
        self._rot9 = np.zeros(9)
        self._imu = {k: (m.sensor(f"imu_{k}").adr[0], m.sensor(f"imu_{k}").dim[0]) for k in ("gyro", "acc", "quat")}
        self.lidar = LidarCaster(m, "lidar", self.config.lidar, terrain_top=float(max(terrain.cells.max(), terrain.verts.max())),
                                 caster=self.config.lidar_caster)
        self.data.time = now
        self.reset()

    def reset(self, xy: tuple[float, float] | None = None, yaw: float = 0.0) -> None:
        """Default pose, standing just above the terrain at ``xy`` (default: the spawn point).

        Simulation time keeps running: /clock never jumps back for nodes using sim time. A pose that
        is not finite, or off the terrain by more than RESET_MARGIN_M, raises ValueError before
        anything changes.
        """
        if not np.isfinite(yaw) or (xy is not None and not np.isfinite(xy).all()):
            raise ValueError(f"reset pose must be finite, got xy={xy}, yaw={yaw}")
        if xy is not None:
            x0, x1, y0, y1 = self.terrain.extent
            if not (x0 - RESET_MARGIN_M <= xy[0] <= x1 + RESET_MARGIN_M and y0 - RESET_MARGIN_M <= xy[1] <= y1 + RESET_MARGIN_M):
                raise ValueError(f"reset position ({xy[0]:g}, {xy[1]:g}) is more than {RESET_MARGIN_M:g} m off the "
                                 f"terrain (x in [{x0:g}, {x1:g}], y in [{y0:g}, {y1:g}])")
        m, d = self.model, self.data
        now = d.time
        mujoco.mj_resetData(m, d)
        d.time = now
        x, y = self.terrain.spawn if xy is None else xy
        z = float(R.spawn_base_height(self.terrain.height_at, np.array([x, y]), yaw)[0])
        d.qpos[:3] = (x, y, z)
        d.qpos[3:7] = (np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2))
        d.qpos[self._qadr] = R.DEFAULT_Q
        self._q_target = R.DEFAULT_Q.copy()
        d.ctrl[self._act] = 0.0
        mujoco.mj_forward(m, d)

    # --- actuation -----------------------------------------------------------------------
    def set_joint_targets(self, q_target: np.ndarray) -> None:
        """Position targets [12] in JOINT_NAMES order (already validated by the caller)."""
        self._q_target = np.array(q_target, dtype=np.float64)

    def step_control(self) -> None:
        d, act = self.data, self.config.actuation
        for _ in range(self.config.timing.decimation):
            d.ctrl[self._act], _ = act.torque(self._q_target, d.qpos[self._qadr], d.qvel[self._vadr])
            mujoco.mj_step(self.model, d)

    @property
    def time(self) -> float:
        return float(self.data.time)

    # --- proprioception ------------------------------------------------------------------
    def joint_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(position [rad], velocity [rad/s], effort [N m]), each [12] in JOINT_NAMES order."""
        d = self.data
        return d.qpos[self._qadr].copy(), d.qvel[self._vadr].copy(), d.actuator_force[self._act].copy()

    def base_state(self) -> BaseState:
        d = self.data
        quat = d.qpos[3:7].copy()
        mujoco.mju_quat2Mat(self._rot9, quat)  # C call: the numpy version costs ~20 us at 50 Hz
        return BaseState(d.qpos[:3].copy(), quat, self._rot9.reshape(3, 3).T @ d.qvel[:3], d.qvel[3:6].copy())

    def imu(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(orientation wxyz, angular velocity [rad/s], linear acceleration [m/s^2]) at the IMU site."""
        sd = self.data.sensordata
        get = lambda k: sd[self._imu[k][0] : self._imu[k][0] + self._imu[k][1]].copy()  # noqa: E731
        return get("quat"), get("gyro"), get("acc")

    def foot_contacts(self) -> tuple[np.ndarray, np.ndarray]:
        """(in contact [4] bool, summed normal force [4] N) per foot, LEG_NAMES order.

        Read from the feet's touch sensors, the same source the training environment uses.
        """
        force = self.data.sensordata[self._foot_touch].copy()
        return force > 1e-6, force

    def body_contacts(self) -> np.ndarray:
        """In contact [9] bool, ``BODY_CONTACT_NAMES`` order: the base's touch sensor (the training
        environment's fall test) and the thighs' and shanks' (its collision terms)."""
        return self.data.sensordata[self._body_touch] > 0

    def foot_positions(self) -> np.ndarray:
        return np.array([self.data.site(f).xpos for f in R.FOOT_NAMES])

    # --- exteroception -------------------------------------------------------------------
    def lidar_scan(self) -> tuple[np.ndarray, np.ndarray]:
        return self.lidar.scan(self.data)

    def elevation_map(self) -> tuple[np.ndarray, np.ndarray]:
        """(map centre xy, heights [n, n]) around the base, with the configured noise."""
        centre = self.data.qpos[:2].copy()
        return centre, elevation_map(self.terrain, self.config.elevation, centre,
                                     self.config.elevation_noise_std, self.rng)
