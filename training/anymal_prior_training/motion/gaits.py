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


def stride_frequency(g: DogGait, foot_speed: float) -> float:
    """Froude-scaled stride frequency of ``g`` at a foot speed over the ground [m/s]; dogs raise the
    stride frequency roughly with the square root of speed, and keep a floor when slow or turning."""
    k = froude_factor()
    return g.frequency / k * np.sqrt(max(foot_speed / (g.speed * k), MIN_SPEED_RATIO))


MIN_SPEED_RATIO = 0.45  # slow and in-place motions step at no less than sqrt(0.45) = 0.67 of the nominal rate
TURN_RADIUS = 0.45      # [m] typical foot distance from the base centre, for the foot speed of turning


def generate(gait: str, speed_factor: float = 1.0, seconds: float = 4.0, base_height: float = 0.55) -> C.MotionClip:
    """Straight ahead at ``speed_factor`` x the gait's Froude-scaled speed (the original library)."""
    g = DOG_GAITS[gait]
    v = g.speed * froude_factor() * speed_factor
    clip = motion(gait, v, 0.0, 0.0, seconds, base_height, f=stride_frequency(g, v), kind="forward")
    return clip


def motion(gait: str, vx: float, vy: float, yaw_rate: float, seconds: float = 4.0, base_height: float = 0.55,
           f: float | None = None, kind: str = "", name: str | None = None) -> C.MotionClip:
    """One synthetic clip at 50 Hz of a constant body twist (vx, vy [m/s] in the base frame, yaw rate
    [rad/s]): straight lines, arcs, turning in place, sideways and backward, a whole number of strides
    long so that every base-frame quantity loops.

    Footholds are exact: the foot of each stance sits where the nominal stance point is at mid-stance
    (the base pose integrated in closed form), and swings move between consecutive footholds on a
    cycloid. ``gait="stand"`` gives a quiet stance (all feet down). Joint angles by IK.
    """
    g = STAND if gait == "stand" else DOG_GAITS[gait]
    if f is None:
        f = stride_frequency(g, float(np.hypot(vx, vy) + abs(yaw_rate) * TURN_RADIUS))
    strides = max(1, int(round(seconds * f)))
    n = int(round(strides / f * C.FPS)) + 1
    t = np.arange(n) / C.FPS
    f = strides / t[-1]  # exact loop
    nominal = R.foot_positions_base(R.DEFAULT_Q)
    nominal[:, 2] = 0.0
    xy, yaw = _planar_pose(vx, vy, yaw_rate, t)
    base_pos = np.concatenate([xy, (base_height + g.bob * np.cos(4 * np.pi * f * t))[:, None]], -1)
    roll = g.roll * np.sin(2 * np.pi * f * t)
    pitch = g.pitch * np.sin(2 * np.pi * f * t)
    base_quat = _rpy_to_quat(roll, pitch, yaw)
    foot_z = R.FOOT_RADIUS - R.FOOT_SPHERE_ABOVE_FOOT  # FOOT frame above the ground when down
    feet_world = np.zeros((n, 4, 3))
    for i, leg in enumerate(R.LEG_NAMES):
        u = f * t + g.offsets.get(leg, 0.0)       # stride count of this leg
        cycle = np.floor(u)
        ph = u - cycle
        off = g.offsets.get(leg, 0.0)
        here = _foothold(vx, vy, yaw_rate, nominal[i], (cycle + g.duty / 2 - off) / f)
        after = _foothold(vx, vy, yaw_rate, nominal[i], (cycle + 1 + g.duty / 2 - off) / f)
        # swing: from lift-off to touch-down as seen from the heading frame (the foot leaves the
        # ground at rest relative to the base, as in the straight library), on a cycloid
        lift = _to_heading(vx, vy, yaw_rate, here, (cycle + g.duty - off) / f)
        land = _to_heading(vx, vy, yaw_rate, after, (cycle + 1 - off) / f)
        st = ph < g.duty
        s = np.where(st, 0.0, (ph - g.duty) / max(1.0 - g.duty, 1e-9))
        blend = (s - np.sin(2 * np.pi * s) / (2 * np.pi))[:, None]
        swing = _from_heading(vx, vy, yaw_rate, lift + blend * (land - lift), t)
        feet_world[:, i, :2] = np.where(st[:, None], here, swing)
        feet_world[:, i, 2] = foot_z + np.where(st, 0.0, g.swing_height * (1 - np.cos(2 * np.pi * s)) / 2)
    rot = R.quat_wxyz_to_matrix(base_quat)
    targets = np.einsum("tji,tfj->tfi", rot, feet_world - base_pos[:, None, :])
    q, err = solve_sequence(targets)
    if err.max() > 0.01:
        raise RuntimeError(f"motion '{gait}' ({vx}, {vy}, {yaw_rate}): feet out of reach by {err.max():.3f} m")
    label = name or f"synthetic_{gait}_{kind or 'twist'}_vx{vx:+.2f}_vy{vy:+.2f}_wz{yaw_rate:+.2f}"
    out = C.from_kinematics(label, gait, SOURCE, True, base_pos, base_quat, q)
    out.extra = {"kind": kind, "vx": vx, "vy": vy, "yaw_rate": yaw_rate, "speed": float(np.hypot(vx, vy)),
                 "frequency": f, "duty": g.duty, "froude_factor": froude_factor(), "offsets": g.offsets,
                 "ik_error_max": float(err.max()), "peak_joint_speed": float(np.abs(out.joint_vel).max())}
    return out


STAND = DogGait("stand", 1.0, 1.0, 1.0, {}, swing_height=0.0, bob=0.0)  # speed and frequency unused: no swings


def _planar_pose(vx: float, vy: float, wz: float, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World xy [T, 2] and yaw [T] of a base moving with a constant body twist from the origin."""
    yaw = wz * t
    if abs(wz) < 1e-9:
        return np.stack([vx * t, vy * t], -1), yaw
    s, c = np.sin(yaw), np.cos(yaw)
    return np.stack([(vx * s + vy * (c - 1)) / wz, (vx * (1 - c) + vy * s) / wz], -1), yaw


def _foothold(vx: float, vy: float, wz: float, nominal: np.ndarray, t_mid: np.ndarray) -> np.ndarray:
    """World xy [T, 2] of the nominal stance point ``nominal`` (base frame) at times ``t_mid``."""
    xy, yaw = _planar_pose(vx, vy, wz, np.asarray(t_mid, dtype=np.float64))
    c, s = np.cos(yaw), np.sin(yaw)
    return xy + np.stack([c * nominal[0] - s * nominal[1], s * nominal[0] + c * nominal[1]], -1)


def _to_heading(vx: float, vy: float, wz: float, xy: np.ndarray, t: np.ndarray) -> np.ndarray:
    """World xy [T, 2] -> the heading frame of the base at times ``t``."""
    base, yaw = _planar_pose(vx, vy, wz, np.asarray(t, dtype=np.float64))
    d = xy - base
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], -1)


def _from_heading(vx: float, vy: float, wz: float, xy: np.ndarray, t: np.ndarray) -> np.ndarray:
    base, yaw = _planar_pose(vx, vy, wz, t)
    c, s = np.cos(yaw), np.sin(yaw)
    return base + np.stack([c * xy[:, 0] - s * xy[:, 1], s * xy[:, 0] + c * xy[:, 1]], -1)


# The steerable library: (gait, vx, vy, yaw rate, kind). Speeds in m/s, yaw rates in rad/s.
STEERING_MOTIONS: tuple[tuple[str, float, float, float, str], ...] = (
    ("stand", 0.0, 0.0, 0.0, "stand"),
    ("trot", 0.0, 0.0, 0.0, "in_place"),
    ("walk", 0.0, 0.0, 0.0, "in_place"),
    ("walk", 0.2, 0.0, 0.0, "slow"), ("walk", 0.4, 0.0, 0.0, "slow"),
    ("walk", 0.0, 0.0, 0.6, "turn"), ("walk", 0.0, 0.0, -0.6, "turn"),
    ("walk", 0.0, 0.0, 1.2, "turn"), ("walk", 0.0, 0.0, -1.2, "turn"),
    ("trot", 0.0, 0.0, 1.2, "turn"), ("trot", 0.0, 0.0, -1.2, "turn"),
    ("walk", 0.6, 0.0, 0.5, "arc"), ("walk", 0.6, 0.0, -0.5, "arc"),
    ("walk", 0.6, 0.0, 1.0, "arc"), ("walk", 0.6, 0.0, -1.0, "arc"),
    ("trot", 1.0, 0.0, 0.6, "arc"), ("trot", 1.0, 0.0, -0.6, "arc"),
    ("trot", 1.0, 0.0, 1.2, "arc"), ("trot", 1.0, 0.0, -1.2, "arc"),
    ("pace", 0.9, 0.0, 0.6, "arc"), ("pace", 0.9, 0.0, -0.6, "arc"),
    ("walk", -0.3, 0.0, 0.0, "backward"), ("walk", -0.6, 0.0, 0.0, "backward"),
    ("trot", -0.4, 0.0, 0.0, "backward"), ("trot", -0.8, 0.0, 0.0, "backward"),
    ("walk", 0.0, 0.3, 0.0, "sideways"), ("walk", 0.0, -0.3, 0.0, "sideways"),
    ("trot", 0.0, 0.4, 0.0, "sideways"), ("trot", 0.0, -0.4, 0.0, "sideways"),
)


# Straight-ahead motions of the original library at the dog's Froude-scaled speeds; the walk's
# 0.87-1.08 m/s, the pace's 1.47, the trot's 2.30 and every canter ask for joint speeds the motors do
# not have, and are slowed by ``feasible_motion`` (README: the table of peaks, requested vs shipped).
# (Asked for at 1.0 and 1.25 x as well, walk, pace and trot all slowed back to within 0.04 m/s of
# the 0.75 x clip, so only that one is kept; the trot at 0.55 x adds a 1 m/s trot.)
FORWARD_MOTIONS: tuple[tuple[str, float], ...] = (
    ("walk", 0.75), ("pace", 0.75), ("trot", 0.55), ("trot", 0.75), ("canter", 0.75),
)
SLOW_STEP = 0.9     # each try scales the twist by this
MAX_SLOW_STEPS = 8  # 0.9^8 = 0.43: slower than that, the motion is dropped instead


def feasible_motion(gait: str, vx: float, vy: float, yaw_rate: float, seconds: float, kind: str,
                    margin: float = 0.9) -> C.MotionClip | None:
    """The motion as asked, or slowed in steps of ``SLOW_STEP`` (twist scaled, stride frequency
    re-derived) until its peak joint speed is within ``margin`` x the motors' no-load speed; None if
    not even 0.43 x the twist is. Past that speed the DC-motor envelope (``robot.Actuation``) leaves
    no torque to follow. The clip's ``extra`` records what was asked and the scale applied."""
    for k in range(MAX_SLOW_STEPS + 1):
        scale = SLOW_STEP**k
        c = motion(gait, vx * scale, vy * scale, yaw_rate * scale, seconds, kind=kind)
        if c.extra["peak_joint_speed"] <= margin * R.VELOCITY_LIMIT:
            c.extra.update(requested={"vx": vx, "vy": vy, "yaw_rate": yaw_rate}, slowed_by=scale)
            return c
    return None


def library(seconds: float = 4.0, steering: bool = True) -> list[C.MotionClip]:
    """The forward motions, plus (``steering``) the turning, standing, slow, backward and sideways
    motions of ``STEERING_MOTIONS``, each made feasible for the motors (``feasible_motion``)."""
    k = froude_factor()
    table = [(g, DOG_GAITS[g].speed * k * f, 0.0, 0.0, "forward") for g, f in FORWARD_MOTIONS]
    if steering:
        table += list(STEERING_MOTIONS)
    clips = (feasible_motion(g, vx, vy, wz, seconds, kind) for g, vx, vy, wz, kind in table)
    return [c for c in clips if c is not None]


def feasible(clip: C.MotionClip, margin: float = 0.9) -> bool:
    return float(np.abs(clip.joint_vel).max()) <= margin * R.VELOCITY_LIMIT


def _rpy_to_quat(roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    cr, sr, cp, sp = np.cos(roll / 2), np.sin(roll / 2), np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return np.stack([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy], -1)
