"""The one motion dataset format: a clip of robot states at 50 Hz, written and read here only.

A clip file is an ``.npz`` with these arrays (T frames, joint order ``robot.JOINT_NAMES``):

  base_pos [T, 3]          world position of the base [m]
  base_quat [T, 4]         base orientation, w x y z
  joint_pos [T, 12]        [rad]
  joint_vel [T, 12]        [rad/s]
  base_lin_vel [T, 3]      base linear velocity in the base frame [m/s]
  base_ang_vel [T, 3]      base angular velocity in the base frame [rad/s]
  gravity [T, 3]           projected gravity (unit vector in the base frame)
  foot_pos [T, 4, 3]       FOOT frames in the world [m] (for footfall plots and checks)

and ``meta``: a JSON string with format version, name, gait, source, fps, synthetic flag, joint
names and the index map of the FLD state (``STATE_CHANNELS``: base linear and angular velocity,
projected gravity, joint positions: 21 channels). Velocities are derived from the poses by
``from_kinematics``, so every source gives them the same way.
"""

from __future__ import annotations

import json
import pathlib
from dataclasses import dataclass, field

import numpy as np

from anymal_prior_sim import robot as R

FORMAT_VERSION = 1
FPS = 50.0
ARRAYS = ("base_pos", "base_quat", "joint_pos", "joint_vel", "base_lin_vel", "base_ang_vel", "gravity", "foot_pos")
JOINT_CHANNELS: tuple[str, ...] = tuple(f"joint_pos_{j}" for j in R.JOINT_NAMES)  # FLD state names, JOINT_NAMES order
STATE_CHANNELS: tuple[str, ...] = (
    tuple(f"base_lin_vel_{a}" for a in "xyz") + tuple(f"base_ang_vel_{a}" for a in "xyz")
    + tuple(f"gravity_{a}" for a in "xyz") + JOINT_CHANNELS
)


class MotionDataError(ValueError):
    """Input motion data that cannot be used; the message names the file and the problem."""


@dataclass
class MotionClip:
    name: str
    gait: str
    source: str
    synthetic: bool
    base_pos: np.ndarray
    base_quat: np.ndarray
    joint_pos: np.ndarray
    joint_vel: np.ndarray
    base_lin_vel: np.ndarray
    base_ang_vel: np.ndarray
    gravity: np.ndarray
    foot_pos: np.ndarray
    fps: float = FPS
    extra: dict = field(default_factory=dict)

    @property
    def num_frames(self) -> int:
        return self.joint_pos.shape[0]

    def state(self, channels: tuple[str, ...] = STATE_CHANNELS) -> np.ndarray:
        """FLD state [T, C] for the named channels (default: the paper's 21)."""
        full = np.concatenate([self.base_lin_vel, self.base_ang_vel, self.gravity, self.joint_pos], axis=1)
        index = {c: k for k, c in enumerate(STATE_CHANNELS)}
        unknown = [c for c in channels if c not in index]
        if unknown:
            raise MotionDataError(f"unknown state channels {unknown}; known: {list(STATE_CHANNELS)}")
        return full[:, [index[c] for c in channels]]


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw], -1)


def quat_conj(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def from_kinematics(name: str, gait: str, source: str, synthetic: bool, base_pos: np.ndarray,
                    base_quat: np.ndarray, joint_pos: np.ndarray, fps: float = FPS) -> MotionClip:
    """Derive velocities, gravity and feet from poses (central differences; periodic ends wrap
    only if the caller tiled the clip, so ends use one-sided differences)."""
    base_quat = _continuous(base_quat / np.linalg.norm(base_quat, axis=-1, keepdims=True))
    dt = 1.0 / fps
    rot = R.quat_wxyz_to_matrix(base_quat)
    v_world = np.gradient(base_pos, dt, axis=0)
    lin = np.einsum("tji,tj->ti", rot, v_world)
    dq = np.gradient(base_quat, dt, axis=0)
    ang = 2.0 * quat_mul(quat_conj(base_quat), dq)[:, 1:]  # body-frame angular velocity
    gravity = np.einsum("tji,j->ti", rot, np.array([0.0, 0.0, -1.0]))
    return MotionClip(name, gait, source, synthetic, base_pos, base_quat, joint_pos,
                      np.gradient(joint_pos, dt, axis=0), lin, ang, gravity,
                      R.foot_positions_world(base_pos, base_quat, joint_pos), fps)


def _continuous(q: np.ndarray) -> np.ndarray:
    """Flip quaternion signs so consecutive frames lie in the same hemisphere (for differences)."""
    q = q.copy()
    for t in range(1, len(q)):
        if np.dot(q[t], q[t - 1]) < 0:
            q[t] = -q[t]
    return q


def save(clip: MotionClip, path: str | pathlib.Path) -> pathlib.Path:
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    meta = {"format_version": FORMAT_VERSION, "name": clip.name, "gait": clip.gait, "source": clip.source,
            "synthetic": clip.synthetic, "fps": clip.fps, "joint_names": list(R.JOINT_NAMES),
            "state_channels": list(STATE_CHANNELS), "extra": clip.extra}
    np.savez_compressed(path, meta=json.dumps(meta), **{k: getattr(clip, k) for k in ARRAYS})
    return path


def load(path: str | pathlib.Path) -> MotionClip:
    """Read and check a clip; joints are mapped to JOINT_NAMES by name."""
    path = pathlib.Path(path)
    try:
        data = np.load(path, allow_pickle=False)
        meta = json.loads(str(data["meta"]))
    except Exception as e:  # noqa: BLE001 - any unreadable file is the same problem to the user
        raise MotionDataError(f"{path}: not a motion clip file ({e})") from None
    missing = [k for k in ARRAYS if k not in data]
    if missing:
        raise MotionDataError(f"{path}: missing arrays {missing}")
    if meta.get("format_version") != FORMAT_VERSION:
        raise MotionDataError(f"{path}: format version {meta.get('format_version')}, expected {FORMAT_VERSION}")
    arrays = {k: np.asarray(data[k], dtype=np.float64) for k in ARRAYS}
    t = arrays["joint_pos"].shape[0]
    shapes = {"base_pos": (t, 3), "base_quat": (t, 4), "joint_pos": (t, 12), "joint_vel": (t, 12),
              "base_lin_vel": (t, 3), "base_ang_vel": (t, 3), "gravity": (t, 3), "foot_pos": (t, 4, 3)}
    for k, shape in shapes.items():
        if arrays[k].shape != shape:
            raise MotionDataError(f"{path}: '{k}' has shape {arrays[k].shape}, expected {shape}")
        bad = np.flatnonzero(~np.isfinite(arrays[k].reshape(t, -1)).all(axis=1))
        if len(bad):
            raise MotionDataError(f"{path}: '{k}' has NaN/inf in frames {bad[:10].tolist()}")
    try:
        for k in ("joint_pos", "joint_vel"):
            arrays[k] = R.reorder(arrays[k], meta["joint_names"])
    except (KeyError, ValueError) as e:
        raise MotionDataError(f"{path}: joint names: {e}") from None
    if abs(float(meta.get("fps", 0)) - FPS) > 1e-9:
        raise MotionDataError(f"{path}: {meta.get('fps')} fps; clips are stored at {FPS:g} fps")
    return MotionClip(meta["name"], meta["gait"], meta["source"], bool(meta["synthetic"]), fps=FPS,
                      extra=meta.get("extra", {}), **arrays)


def load_dir(folder: str | pathlib.Path) -> list[MotionClip]:
    files = sorted(pathlib.Path(folder).glob("*.npz"))
    if not files:
        raise MotionDataError(f"{folder}: no .npz motion clips")
    return [load(f) for f in files]


def resample(times: np.ndarray, base_pos: np.ndarray, base_quat: np.ndarray, joint_pos: np.ndarray,
             fps: float = FPS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Resample poses sampled at ``times`` to a uniform ``fps`` grid (linear; normalised lerp for
    quaternions, which at mocap rates is within 1e-4 rad of slerp)."""
    t_new = np.arange(times[0], times[-1] + 1e-9, 1.0 / fps)
    lin = lambda a: np.stack([np.interp(t_new, times, a[:, k]) for k in range(a.shape[1])], -1)  # noqa: E731
    q = lin(_continuous(base_quat))
    return lin(base_pos), q / np.linalg.norm(q, axis=1, keepdims=True), lin(joint_pos)


def tile(base_pos: np.ndarray, base_quat: np.ndarray, joint_pos: np.ndarray, cycles: int) -> tuple[np.ndarray, ...]:
    """Repeat a single-stride clip ``cycles`` times. Copy k is the stride moved by k times its net
    planar motion (translation and yaw); the last frame of a copy is the first of the next, so
    the shared frame appears once."""
    d_yaw = float(R.yaw_from_quat_wxyz(base_quat[-1]) - R.yaw_from_quat_wxyz(base_quat[0]))
    ps, qs, js = [base_pos], [base_quat], [joint_pos]
    for k in range(1, cycles):
        yaw = k * d_yaw
        c, s = np.cos(yaw), np.sin(yaw)
        rel = base_pos[:, :2] - base_pos[0, :2]
        start = ps[-1][-1, :2]
        xy = start + rel @ np.array([[c, -s], [s, c]]).T
        ps.append(np.concatenate([xy, base_pos[:, 2:]], axis=1)[1:])
        qz = np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])
        qs.append(quat_mul(np.broadcast_to(qz, base_quat.shape), base_quat)[1:])
        js.append(joint_pos[1:])
    return np.concatenate(ps), np.concatenate(qs), np.concatenate(js)
