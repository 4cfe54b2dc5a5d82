"""Retargeting dog markers to ANYmal-D (after Peng et al. 2020).

Root at the pelvis-neck midpoint; heading from neck - pelvis; lateral axis from the left-right
differences of shoulders and hips; foot targets = the robot's own hip + (dog toe - dog hip) scaled by
the leg-length ratio, keeping the dog's (scaled) toe height; per-frame IK from the robot model,
seeded by the previous frame; resampled to 50 Hz; single-stride clips tiled.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from anymal_prior_sim import robot as R

from . import clip as C
from .ik import solve_sequence

LEGS = R.LEG_NAMES  # LF, RF, LH, RH


@dataclass(frozen=True)
class MarkerMap:
    """Marker indices of the points retargeting needs; hips of the front legs are the shoulders."""

    pelvis: int
    neck: int
    hips: dict   # leg -> index
    toes: dict   # leg -> index

    def required(self) -> list[int]:
        return [self.pelvis, self.neck, *self.hips.values(), *self.toes.values()]


# Peng et al.'s 27-marker dog capture layout (retarget_motion/data/*_joint_pos.txt).
PENG_MARKERS = MarkerMap(pelvis=0, neck=3, hips={"LF": 6, "RF": 11, "LH": 16, "RH": 20},
                         toes={"LF": 10, "RF": 15, "LH": 19, "RH": 23})


def _normalize(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def root_frames(markers: np.ndarray, mm: MarkerMap) -> tuple[np.ndarray, np.ndarray]:
    """(root position [T, 3], rotation [T, 3, 3]) from markers [T, K, 3] (z up)."""
    pelvis, neck = markers[:, mm.pelvis], markers[:, mm.neck]
    fwd = _normalize(neck - pelvis)
    left = (markers[:, mm.hips["LF"]] - markers[:, mm.hips["RF"]]) + (markers[:, mm.hips["LH"]] - markers[:, mm.hips["RH"]])
    up = _normalize(np.cross(fwd, left))
    left = np.cross(up, fwd)
    return (pelvis + neck) / 2, np.stack([fwd, left, up], axis=-1)


def matrix_to_quat(rot: np.ndarray) -> np.ndarray:
    """Rotation matrices [T, 3, 3] -> quaternions w x y z (Shepperd's method, branch per frame)."""
    out = np.empty(rot.shape[:-2] + (4,))
    for i, m in enumerate(rot.reshape(-1, 3, 3)):
        tr = np.trace(m)
        if tr > 0:
            s = np.sqrt(tr + 1.0) * 2
            q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
        else:
            k = int(np.argmax(np.diag(m)))
            a, b = (k + 1) % 3, (k + 2) % 3
            s = np.sqrt(1.0 + m[k, k] - m[a, a] - m[b, b]) * 2
            q = np.zeros(4)
            q[0] = (m[b, a] - m[a, b]) / s
            q[1 + k] = 0.25 * s
            q[1 + a] = (m[a, k] + m[k, a]) / s
            q[1 + b] = (m[b, k] + m[k, b]) / s
        out.reshape(-1, 4)[i] = q
    return out


def robot_hips_base() -> np.ndarray:
    """The robot's hip (HAA) positions in the base frame [4, 3]."""
    return np.array([R.leg_offsets(leg)[0] for leg in LEGS])


def retarget_markers(markers: np.ndarray, times: np.ndarray, mm: MarkerMap, name: str, gait: str, source: str,
                     scale: float | None = None, cycles: int = 1, ground_clearance: float | None = None) -> C.MotionClip:
    """Markers [T, K, 3] in metres, z up, at ``times`` [T] -> a 50 Hz robot clip."""
    dog_leg = np.median(np.linalg.norm(markers[:, list(mm.toes.values())] - markers[:, list(mm.hips.values())], axis=-1))
    robot_leg = -R.foot_positions_base(R.DEFAULT_Q)[:, 2].mean()
    s = float(scale) if scale is not None else float(robot_leg / dog_leg)
    root, rot = root_frames(markers, mm)
    root = root * s
    hips = robot_hips_base()
    targets_world = np.empty((len(markers), 4, 3))
    for i, leg in enumerate(LEGS):
        offset = (markers[:, mm.toes[leg]] - markers[:, mm.hips[leg]]) * s
        targets_world[:, i] = root + np.einsum("tij,j->ti", rot, hips[i]) + offset
        targets_world[:, i, 2] = markers[:, mm.toes[leg], 2] * s  # keep the dog's toe height
    # put the lowest toe of the clip on the ground (FOOT frame height of a standing foot)
    floor = R.FOOT_RADIUS - R.FOOT_SPHERE_ABOVE_FOOT if ground_clearance is None else ground_clearance
    dz = floor - targets_world[..., 2].min()
    targets_world[..., 2] += dz
    root[:, 2] += dz
    targets_base = np.einsum("tji,tfj->tfi", rot, targets_world - root[:, None, :])
    q, err = solve_sequence(targets_base)
    quat = matrix_to_quat(rot)
    pos, quat, q = C.resample(times - times[0], root, quat, q)
    if cycles > 1:
        pos, quat, q = C.tile(pos, quat, q, cycles)
    out = C.from_kinematics(name, gait, source, False, pos, quat, q)
    out.extra = {"scale": s, "ik_error_max": float(err.max()), "ik_error_mean": float(err.mean())}
    return out
