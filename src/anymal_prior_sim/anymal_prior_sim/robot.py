"""ANYmal-D constants: the one place that names joints, their order, the default pose and limits.

Every consumer (MJCF builder, simulation bridge, perception, policy node, training, tests) imports
these. Values are ANYbotics' published figures (see shared/notes/anymal-d-and-peers.md); link masses
and inertias are our approximation that sums to the published 51.6 kg.

Joint order: ``JOINT_NAMES`` is the canonical (URDF / MuJoCo Menagerie) order LF, RF, LH, RH, each
HAA, HFE, KFE. Data from tools with another order must be mapped *by name* with ``reorder``.
"""

from __future__ import annotations

from collections import Counter

from dataclasses import dataclass
from typing import Callable, Mapping, Sequence

import numpy as np

LEG_NAMES: tuple[str, ...] = ("LF", "RF", "LH", "RH")
JOINT_TYPES: tuple[str, ...] = ("HAA", "HFE", "KFE")
JOINT_NAMES: tuple[str, ...] = tuple(f"{leg}_{j}" for leg in LEG_NAMES for j in JOINT_TYPES)
FOOT_NAMES: tuple[str, ...] = tuple(f"{leg}_FOOT" for leg in LEG_NAMES)
NUM_JOINTS = len(JOINT_NAMES)

# Orders used by other tools, for mapping their policies and data by name.
ISAAC_GYM_JOINT_NAMES: tuple[str, ...] = tuple(
    f"{leg}_{j}" for leg in ("LF", "LH", "RF", "RH") for j in JOINT_TYPES
)
ISAAC_LAB_JOINT_NAMES: tuple[str, ...] = tuple(
    f"{leg}_{j}" for j in JOINT_TYPES for leg in ("LF", "LH", "RF", "RH")
)

# Leg sign pattern in the base frame: (+x front, +y left).
LEG_SIGNS: dict[str, tuple[float, float]] = {
    "LF": (1.0, 1.0), "RF": (1.0, -1.0), "LH": (-1.0, 1.0), "RH": (-1.0, -1.0),
}

# Kinematic offsets at zero configuration, for the LF leg; other legs mirror with LEG_SIGNS.
HAA_IN_BASE = np.array([0.304, 0.109, 0.0])
HFE_IN_HAA = np.array([0.069, 0.006, 0.0])
KFE_IN_HFE = np.array([0.0, 0.1805, -0.285])
FOOT_IN_KFE = np.array([0.100, 0.02225, -0.39246])
FOOT_RADIUS = 0.0315
FOOT_SPHERE_ABOVE_FOOT = 0.0304  # sphere centre above the FOOT frame

BASE_BOX_SIZE = np.array([0.894, 0.1615, 0.256])  # full extents
BASE_BOX_OFFSET_Z = 0.016

# Masses [kg]: base + 4 x (hip + thigh + shank) = 51.6.
HIP_MASS, THIGH_MASS, SHANK_MASS = 2.04, 2.11, 0.85
BASE_MASS = 51.6 - 4 * (HIP_MASS + THIGH_MASS + SHANK_MASS)

LIDAR_IN_BASE = np.array([-0.310, 0.0, 0.159])
IMU_IN_BASE = np.array([-0.256, 0.003, 0.077])

# Default stance (Isaac Lab's ANYmal-D init state) and the spawn height.
DEFAULT_JOINT_POS: dict[str, float] = {}
for _leg in LEG_NAMES:
    _front = _leg[1] == "F"
    DEFAULT_JOINT_POS[f"{_leg}_HAA"] = 0.0
    DEFAULT_JOINT_POS[f"{_leg}_HFE"] = 0.4 if _front else -0.4
    DEFAULT_JOINT_POS[f"{_leg}_KFE"] = -0.8 if _front else 0.8
DEFAULT_BASE_HEIGHT = 0.6
SPAWN_CLEARANCE = 0.02  # [m] above the highest ground under the base and feet: no foot starts inside a step

# Limits. HFE/KFE have +-9.42 rad in the URDF: effectively unlimited, so not enforced as joint limits.
JOINT_LOWER: dict[str, float] = {}
JOINT_UPPER: dict[str, float] = {}
for _leg in LEG_NAMES:
    _left = _leg[0] == "L"
    JOINT_LOWER[f"{_leg}_HAA"], JOINT_UPPER[f"{_leg}_HAA"] = (-0.785, 0.611) if _left else (-0.611, 0.785)
    for _j in ("HFE", "KFE"):
        JOINT_LOWER[f"{_leg}_{_j}"], JOINT_UPPER[f"{_leg}_{_j}"] = -9.42, 9.42
EFFORT_LIMIT = 80.0  # [N m], every joint
VELOCITY_LIMIT = 7.5  # [rad/s], conservative end of the published 7.5-8.5


SATURATION_EFFORT = 120.0  # [N m] DC-motor stall torque of the torque-speed line (Isaac Lab's ANYdrive 3 figure)


def _clip(x, lo, hi):
    """Clip for numpy (minimum of maximum: half of np.clip's cost on 12 values, and this runs three
    times every physics step) and Tensor.clip for torch (both take array bounds; NaN stays NaN)."""
    if hasattr(x, "clip") and not isinstance(x, (np.ndarray, np.generic)):
        return x.clip(lo, hi)
    return np.minimum(np.maximum(x, lo), hi)


@dataclass(frozen=True)
class Actuation:
    """The one actuator model, used by the bridge and by training: PD on position targets, then a
    DC-motor torque-speed envelope (Isaac Lab's ``DCMotorCfg`` form, ANYdrive 3 figures).

    The envelope is why the robot cannot follow references faster than ``velocity_limit``: torque in
    the direction of motion falls linearly from ``saturation_effort`` at rest to 0 at the limit, and is
    never more than ``effort_limit``. Without it a PD with a flat 80 N m clip accepted 18 rad/s references.
    Gains, limits and the action scale live here only; configs and manifests copy them from here.
    """

    kp: float = 80.0
    kd: float = 2.0
    effort_limit: float = EFFORT_LIMIT
    saturation_effort: float = SATURATION_EFFORT
    velocity_limit: float = VELOCITY_LIMIT
    action_scale: float = 0.5  # policy action -> joint offset [rad] around DEFAULT_JOINT_POS

    def pd_torque(self, q_target: np.ndarray, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """What the PD asks for, before the motor's limits (the torque-limits reward reads this)."""
        return self.kp * (q_target - q) - self.kd * qd

    def torque_bounds(self, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(lowest, highest) torque the motor can give at joint velocity ``qd``."""
        hi = _clip(self.saturation_effort * (1.0 - qd / self.velocity_limit), 0.0, self.effort_limit)
        lo = _clip(self.saturation_effort * (-1.0 - qd / self.velocity_limit), -self.effort_limit, 0.0)
        return lo, hi

    def torque(self, q_target: np.ndarray, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(applied torque, PD demand) for arrays of any matching shape: numpy arrays, or torch
        tensors on any device (the GPU backend runs it where its state lives)."""
        demand = self.pd_torque(q_target, q, qd)
        lo, hi = self.torque_bounds(qd)
        return _clip(demand, lo, hi), demand

    def manifest(self) -> dict:
        return {"model": "pd+dc_motor", "kp": self.kp, "kd": self.kd, "effort_limit": self.effort_limit,
                "saturation_effort": self.saturation_effort, "velocity_limit": self.velocity_limit,
                "action_scale": self.action_scale}


@dataclass(frozen=True)
class Timing:
    """Physics and control rates; the policy runs every ``decimation`` physics steps."""

    physics_dt: float = 0.005
    decimation: int = 4

    @property
    def control_dt(self) -> float:
        return self.physics_dt * self.decimation


def as_array(values: Mapping[str, float], names: Sequence[str] = JOINT_NAMES) -> np.ndarray:
    """Dict keyed by joint name -> array in ``names`` order; raises on a missing name."""
    missing = [n for n in names if n not in values]
    if missing:
        raise KeyError(f"missing joints: {missing}")
    return np.array([values[n] for n in names], dtype=np.float64)


def _few(names: list[str], shown: int = 12) -> str:
    """A list for an error message, cut after ``shown`` names (a fuzzed message may carry 50,000)."""
    return str(names) if len(names) <= shown else f"{names[:shown]} and {len(names) - shown} more"


def reorder(values: np.ndarray, from_names: Sequence[str], to_names: Sequence[str] = JOINT_NAMES) -> np.ndarray:
    """Map the last axis of ``values`` from one joint order to another, by name.

    Raises ValueError naming the joints that are unknown, missing or duplicated.
    """
    from_names = list(from_names)
    if len(set(from_names)) != len(from_names):
        dup = sorted(n for n, k in Counter(from_names).items() if k > 1)
        raise ValueError(f"duplicate joint names: {_few(dup)}")
    present = set(from_names)
    unknown = sorted(present - set(to_names))
    missing = [n for n in to_names if n not in present]
    if unknown or missing:
        raise ValueError(f"joint names do not match: unknown {_few(unknown)}, missing {_few(missing)}")
    values = np.asarray(values)
    if values.shape[-1] != len(from_names):
        raise ValueError(f"{values.shape[-1]} values for {len(from_names)} joint names")
    index = [from_names.index(n) for n in to_names]
    return values[..., index]


DEFAULT_Q = as_array(DEFAULT_JOINT_POS)
LOWER_Q = as_array(JOINT_LOWER)
UPPER_Q = as_array(JOINT_UPPER)


def leg_offsets(leg: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(HAA in base, HFE in HAA, KFE in HFE, FOOT in KFE) for one leg, mirrored by its signs."""
    sx, sy = LEG_SIGNS[leg]
    s = np.array([sx, sy, 1.0])
    return HAA_IN_BASE * s, HFE_IN_HAA * s, KFE_IN_HFE * np.array([1.0, sy, 1.0]), FOOT_IN_KFE * s


def _rot_x(a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2)


def _rot_y(a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2)


def foot_positions_base(q: np.ndarray) -> np.ndarray:
    """Forward kinematics: joint positions [..., 12] (JOINT_NAMES order) -> FOOT frames [..., 4, 3] in base."""
    q = np.asarray(q, dtype=np.float64)
    feet = []
    for k, leg in enumerate(LEG_NAMES):
        haa, hfe, kfe, foot = leg_offsets(leg)
        r1 = _rot_x(q[..., 3 * k])
        r2 = r1 @ _rot_y(q[..., 3 * k + 1])
        r3 = r2 @ _rot_y(q[..., 3 * k + 2])
        p = haa + (r1 @ hfe) + (r2 @ kfe) + (r3 @ foot)
        feet.append(p)
    return np.stack(feet, axis=-2)


def spawn_base_height(ground_at: Callable[[np.ndarray], np.ndarray], xy: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Base heights [N] for the default pose at ``xy`` [N, 2] with headings ``yaw`` [N]; ``ground_at``
    maps points [N, 5, 2] to heights [N, 5]. The simulator, the training environments and the
    evaluation spawn by this one rule, so that a robot starts the same way wherever it is measured:
    on stairs or a slope the highest of the ground under the base and under its four feet decides,
    or a foot would start inside a step."""
    xy, yaw = np.atleast_2d(np.asarray(xy, dtype=np.float64)), np.atleast_1d(np.asarray(yaw, dtype=np.float64))
    feet = foot_positions_base(DEFAULT_Q)[:, :2]
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], 1)  # [N, 2, 2], body -> world
    points = np.concatenate([xy[:, None, :] + np.einsum("fj,nij->nfi", feet, rot), xy[:, None, :]], axis=1)
    return np.asarray(ground_at(points)).max(axis=-1) + DEFAULT_BASE_HEIGHT + SPAWN_CLEARANCE


# --- the kinematic tree, for /tf and the URDF ------------------------------------------------
# Link names are the MJCF's body (and FOOT site) names: base, <leg>_HIP, <leg>_THIGH, <leg>_SHANK,
# <leg>_FOOT, and the sensor mounts lidar and imu. Each joint's child frame sits at the joint, with
# the parent's axes at zero angle (URDF's convention, and MuJoCo's body frames).


@dataclass(frozen=True)
class TreeJoint:
    """One joint of the tree: ``child`` in ``parent`` is at ``origin``, rotated about ``axis`` by the
    joint angle (revolute), or not at all (``axis`` None: fixed)."""

    name: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray | None = None


def link_names(leg: str) -> tuple[str, str, str, str]:
    """(hip, thigh, shank, foot) link names of one leg."""
    return f"{leg}_HIP", f"{leg}_THIGH", f"{leg}_SHANK", f"{leg}_FOOT"


_AXES = {"HAA": np.array([1.0, 0.0, 0.0]), "HFE": np.array([0.0, 1.0, 0.0]), "KFE": np.array([0.0, 1.0, 0.0])}


def kinematic_tree(base: str = "base", lidar: str = "lidar", imu: str = "imu") -> tuple[list[TreeJoint], list[TreeJoint]]:
    """(revolute joints in JOINT_NAMES order, fixed joints): the offsets of ``leg_offsets`` and the
    sensor mounts, with the frame names given for base, LiDAR and IMU."""
    moving, fixed = [], []
    for leg in LEG_NAMES:
        haa, hfe, kfe, foot = leg_offsets(leg)
        hip, thigh, shank, foot_link = link_names(leg)
        for jt, parent, child, origin in (("HAA", base, hip, haa), ("HFE", hip, thigh, hfe), ("KFE", thigh, shank, kfe)):
            moving.append(TreeJoint(f"{leg}_{jt}", parent, child, origin, _AXES[jt]))
        fixed.append(TreeJoint(f"{leg}_FOOT_FIXED", shank, foot_link, foot))
    fixed += [TreeJoint("lidar_mount", base, lidar, LIDAR_IN_BASE), TreeJoint("imu_mount", base, imu, IMU_IN_BASE)]
    assert [j.name for j in moving] == list(JOINT_NAMES)
    return moving, fixed


_JOINT_AXES = np.stack([_AXES[n.split("_")[1]] for n in JOINT_NAMES])  # [12, 3]


def joint_rotations_xyzw(q: np.ndarray) -> np.ndarray:
    """Each revolute joint's child in its parent: joint positions [..., 12] (JOINT_NAMES order) ->
    unit quaternions [..., 12, 4] (x, y, z, w; geometry_msgs' order). The translations are the
    joints' fixed ``origin``."""
    half = 0.5 * np.asarray(q, dtype=np.float64)
    out = np.empty(half.shape + (4,))
    out[..., :3] = _JOINT_AXES * np.sin(half)[..., None]
    out[..., 3] = np.cos(half)
    return out


def quat_wxyz_to_matrix(quat: np.ndarray) -> np.ndarray:
    """Unit quaternions [..., 4] (w, x, y, z; MuJoCo's order) -> rotation matrices [..., 3, 3]."""
    w, x, y, z = np.moveaxis(np.asarray(quat, dtype=np.float64), -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def yaw_from_quat_wxyz(quat: np.ndarray) -> np.ndarray:
    """Heading (rotation about world z) of quaternions [..., 4] (w, x, y, z)."""
    w, x, y, z = np.moveaxis(np.asarray(quat, dtype=np.float64), -1, 0)
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def foot_positions_world(base_pos: np.ndarray, base_quat_wxyz: np.ndarray, q: np.ndarray) -> np.ndarray:
    """FOOT frames in the world (or odom) frame [..., 4, 3] from base pose and joint positions."""
    rot = quat_wxyz_to_matrix(base_quat_wxyz)
    feet_b = foot_positions_base(q)
    return np.asarray(base_pos)[..., None, :] + np.einsum("...ij,...fj->...fi", rot, feet_b)
