"""Built-in gait library: a kinematic generator of walk, pace, trot and canter (SYNTHETIC data).

The embedded default when no animal data has been fetched. Footfall phase offsets, duty factors,
speeds and stride frequencies follow the dog measurements in shared/notes/anymal-d-and-peers.md,
scaled to ANYmal-D by Froude similarity (speed x k, frequency / k, k = sqrt(h_robot / h_dog)).
Feet follow a stance line and a cycloid swing around their default-stance positions; joint angles
come from the robot model's IK. Every clip is labelled synthetic (``MotionClip.synthetic``, its
source string, its name), and so is every file and plot made from it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from anymal_prior_sim import robot as R

from . import clip as C
from .ik import solve_sequence

SOURCE = "synthetic gait library (kinematic generator, not animal data)"
DOG_LEG_LENGTH = 0.50  # [m] assumed hip height of the captured dog (a large breed); sets the Froude factor


@dataclass(frozen=True)
class DogGait:
    """A gait as measured on the dog: speed [m/s], stride frequency [Hz], duty factor, phase offsets."""

    name: str
    speed: float
    frequency: float
    duty: float
    offsets: dict  # leg -> phase in [0, 1)
    swing_height: float = 0.09
    bob: float = 0.01          # [m] vertical base oscillation, twice per stride
    roll: float = 0.0          # [rad] roll sway amplitude, once per stride
    pitch: float = 0.0         # [rad] pitch rocking amplitude, once per stride


DOG_GAITS: dict[str, DogGait] = {
    # lateral-sequence four-beat walk: LH, LF, RH, RF
    "walk": DogGait("walk", 0.8, 1.2, 0.65, {"LH": 0.0, "LF": 0.25, "RH": 0.5, "RF": 0.75}, bob=0.005),
    # lateral pairs together (measured: 1.09 m/s, 1.58 Hz, duty 0.5)
    "pace": DogGait("pace", 1.09, 1.58, 0.5, {"LF": 0.0, "LH": 0.0, "RF": 0.5, "RH": 0.5}, roll=0.04),
    # diagonal pairs together (measured: 1.6-1.8 m/s, 1.9 Hz, duty 0.3-0.45)
    "trot": DogGait("trot", 1.7, 1.9, 0.4, {"LF": 0.0, "RH": 0.0, "RF": 0.5, "LH": 0.5}),
    # the capture's "canter": rotary gallop footfall RH, LH, LF, RF (3 m/s, 2.2 Hz, duty 0.25-0.29)
    "canter": DogGait("canter", 3.0, 2.2, 0.27, {"RH": 0.0, "LH": 0.12, "LF": 0.45, "RF": 0.57},
                      swing_height=0.11, bob=0.02, pitch=0.05),
}
SPEED_FACTORS = (0.75, 1.0, 1.25)


def froude_factor() -> float:
    return float(np.sqrt(robot_leg_length() / DOG_LEG_LENGTH))


def robot_leg_length() -> float:
    """Hip (HAA) height above the foot in the default stance."""
    feet = R.foot_positions_base(R.DEFAULT_Q)
    return float(-feet[:, 2].mean())


def generate(gait: str, speed_factor: float = 1.0, seconds: float = 4.0, base_height: float = 0.55) -> C.MotionClip:
    """One synthetic clip at 50 Hz, a whole number of strides long (so it loops)."""
    g = DOG_GAITS[gait]
    k = froude_factor()
    v = g.speed * k * speed_factor
    f = g.frequency / k * np.sqrt(speed_factor)
    strides = max(1, int(round(seconds * f)))
    n = int(round(strides / f * C.FPS)) + 1
    t = np.arange(n) / C.FPS
    f = strides / t[-1]  # exact loop
    stance_len = v * g.duty / f
    nominal = R.foot_positions_base(R.DEFAULT_Q)
    nominal[:, 2] = 0.0
    base_pos = np.stack([v * t, np.zeros(n), base_height + g.bob * np.cos(4 * np.pi * f * t)], -1)
    roll = g.roll * np.sin(2 * np.pi * f * t)
    pitch = g.pitch * np.sin(2 * np.pi * f * t)
    base_quat = _rpy_to_quat(roll, pitch, np.zeros(n))
    feet_world = np.zeros((n, 4, 3))
    for i, leg in enumerate(R.LEG_NAMES):
        ph = (f * t + g.offsets[leg]) % 1.0
        st = ph < g.duty
        s = np.where(st, 0.0, (ph - g.duty) / (1.0 - g.duty))
        x = np.where(st, stance_len / 2 - stance_len * ph / g.duty,
                     -stance_len / 2 + stance_len * (s - np.sin(2 * np.pi * s) / (2 * np.pi)))
        z = np.where(st, 0.0, g.swing_height * (1 - np.cos(2 * np.pi * s)) / 2)
        feet_world[:, i, 0] = base_pos[:, 0] + nominal[i, 0] + x
        feet_world[:, i, 1] = nominal[i, 1]
        feet_world[:, i, 2] = z + (R.FOOT_RADIUS - R.FOOT_SPHERE_ABOVE_FOOT)  # FOOT frame above the ground
    rot = R.quat_wxyz_to_matrix(base_quat)
    targets = np.einsum("tji,tfj->tfi", rot, feet_world - base_pos[:, None, :])
    q, err = solve_sequence(targets)
    if err.max() > 0.01:
        raise RuntimeError(f"gait '{gait}' x{speed_factor}: feet out of reach by {err.max():.3f} m")
    name = f"synthetic_{gait}_{v:.2f}mps"
    out = C.from_kinematics(name, gait, SOURCE, True, base_pos, base_quat, q)
    out.extra = {"speed": v, "frequency": f, "duty": g.duty, "froude_factor": k, "offsets": g.offsets,
                 "ik_error_max": float(err.max())}
    return out


def library(seconds: float = 4.0) -> list[C.MotionClip]:
    """Every gait at every speed factor."""
    return [generate(g, s, seconds) for g in DOG_GAITS for s in SPEED_FACTORS]


def _rpy_to_quat(roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    cr, sr, cp, sp = np.cos(roll / 2), np.sin(roll / 2), np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return np.stack([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy], -1)
