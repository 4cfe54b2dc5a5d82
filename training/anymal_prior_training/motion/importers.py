"""Readers for the motion formats real users have; each refuses bad input naming file and problem.

- Peng et al.'s marker text (``*_joint_pos.txt``): one frame a line, comma-separated x, y, z of 27
  markers, y up, 60 Hz.
- Peng et al.'s retargeted clips (JSON: ``Frames`` of root xyz, quaternion xyzw, 12 Laikago joint
  angles in leg order FR, FL, RR, RL): turned back into hip and toe markers with a Laikago model and
  retargeted like raw markers.
- BVH (the AI4Animation and Tencent dog captures): hierarchy, offsets, Euler channels; joint
  positions by forward kinematics, then the markers named in a ``BvhMarkerNames`` map.
"""

from __future__ import annotations

import json
import pathlib
import re
from dataclasses import dataclass, field

import numpy as np

from .clip import MotionClip, MotionDataError
from .retarget import PENG_MARKERS, MarkerMap, retarget_markers


def _y_up_to_z_up(p: np.ndarray) -> np.ndarray:
    return np.stack([p[..., 0], -p[..., 2], p[..., 1]], -1)


def _check_finite(path, what: str, arr: np.ndarray) -> None:
    bad = np.flatnonzero(~np.isfinite(arr.reshape(len(arr), -1)).all(axis=1))
    if len(bad):
        raise MotionDataError(f"{path}: NaN/inf in {what} of frames {bad[:10].tolist()}")


# --- Peng marker text ---------------------------------------------------------------------------

def read_peng_markers(path: str | pathlib.Path, markers: MarkerMap = PENG_MARKERS) -> np.ndarray:
    """-> markers [T, K, 3] in metres, z up."""
    path = pathlib.Path(path)
    rows = []
    try:
        lines = path.read_text().splitlines()
    except OSError as e:
        raise MotionDataError(f"{path}: cannot read ({e})") from None
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            rows.append([float(v) for v in line.replace(" ", "").split(",") if v != ""])
        except ValueError:
            raise MotionDataError(f"{path}:{n}: not a comma-separated list of numbers") from None
    if not rows:
        raise MotionDataError(f"{path}: no frames")
    widths = {len(r) for r in rows}
    if len(widths) != 1:
        raise MotionDataError(f"{path}: frames have different numbers of values: {sorted(widths)}")
    width = widths.pop()
    if width % 3:
        raise MotionDataError(f"{path}: {width} values a frame is not a whole number of xyz markers")
    k = width // 3
    need = max(markers.required()) + 1
    if k < need:
        raise MotionDataError(f"{path}: {k} markers a frame; the marker map needs {need} (missing markers)")
    data = np.array(rows).reshape(len(rows), k, 3)
    _check_finite(path, "markers", data)
    return _y_up_to_z_up(data)


def load_peng_markers(path: str | pathlib.Path, gait: str, fps: float = 60.0, frames: tuple[int, int] | None = None,
                      cycles: int = 1, scale: float | None = None) -> MotionClip:
    m = read_peng_markers(path)
    if frames is not None:
        m = m[frames[0] : frames[1]]
    t = np.arange(len(m)) / fps
    return retarget_markers(m, t, PENG_MARKERS, pathlib.Path(path).stem, gait, f"peng2020-markers:{pathlib.Path(path).name}",
                            scale=scale, cycles=cycles)


# --- Peng retargeted JSON (Laikago joint angles) ------------------------------------------------

@dataclass(frozen=True)
class SourceQuadruped:
    """Kinematics of the robot a clip was retargeted to: hips, abduction offset, thigh, calf.

    Laikago figures as used by Peng et al.'s motion_imitation (an approximation: check them
    against the Laikago URDF before trusting fine foot placement).
    """

    leg_order: tuple[str, ...] = ("RF", "LF", "RH", "LH")  # FR, FL, RR, RL
    hip_x: float = 0.21935
    hip_y: float = 0.0875
    abduction_offset: float = 0.037
    thigh: float = 0.25
    calf: float = 0.25
    body_half_length: float = 0.22    # pelvis / neck marker distance from the root along x

    def feet(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(hips, toes) [T, 4, 3] in the root frame, LEG order of ``robot.LEG_NAMES``."""
        from anymal_prior_sim.robot import LEG_NAMES

        hips, toes = np.zeros(q.shape[:-1] + (4, 3)), np.zeros(q.shape[:-1] + (4, 3))
        for src, leg in enumerate(self.leg_order):
            a, h, k = q[..., 3 * src], q[..., 3 * src + 1], q[..., 3 * src + 2]
            sx = 1.0 if leg[1] == "F" else -1.0
            sy = 1.0 if leg[0] == "L" else -1.0
            hip = np.array([sx * self.hip_x, sy * self.hip_y, 0.0])
            # sagittal leg with hip pitch h and knee k (angles positive swing the foot backward)
            x = -self.thigh * np.sin(h) - self.calf * np.sin(h + k)
            z = -self.thigh * np.cos(h) - self.calf * np.cos(h + k)
            y = sy * self.abduction_offset
            # abduction about x
            yy, zz = y * np.cos(a) - z * np.sin(a), y * np.sin(a) + z * np.cos(a)
            i = LEG_NAMES.index(leg)
            hips[..., i, :] = hip
            toes[..., i, :] = np.stack([hip[0] + x, hip[1] + yy, hip[2] + zz], -1)
        return hips, toes


LAIKAGO = SourceQuadruped()


def load_peng_json(path: str | pathlib.Path, gait: str, model: SourceQuadruped = LAIKAGO, cycles: int = 4,
                   scale: float | None = None) -> MotionClip:
    path = pathlib.Path(path)
    try:
        doc = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise MotionDataError(f"{path}: not a JSON motion file ({e})") from None
    for key in ("Frames", "FrameDuration"):
        if key not in doc:
            raise MotionDataError(f"{path}: missing key '{key}'")
    frames = doc["Frames"]
    if not isinstance(frames, list) or not frames:
        raise MotionDataError(f"{path}: 'Frames' is empty")
    bad = [i for i, f in enumerate(frames) if not isinstance(f, list) or len(f) != 19]
    if bad:
        raise MotionDataError(f"{path}: frames {bad[:10]} do not have 19 values (root xyz, quat xyzw, 12 joints)")
    data = np.array(frames, dtype=np.float64)
    _check_finite(path, "frames", data)
    dt = float(doc["FrameDuration"])
    if not dt > 0:
        raise MotionDataError(f"{path}: FrameDuration {dt} must be > 0")
    root, quat_xyzw, q = data[:, :3], data[:, 3:7], data[:, 7:]
    from anymal_prior_sim.robot import quat_wxyz_to_matrix

    rot = quat_wxyz_to_matrix(np.concatenate([quat_xyzw[:, 3:], quat_xyzw[:, :3]], 1))
    hips, toes = model.feet(q)
    pts = [root - rot[:, :, 0] * model.body_half_length, root + rot[:, :, 0] * model.body_half_length]  # pelvis, neck
    world = lambda p: root[:, None] + np.einsum("tij,tfj->tfi", rot, p)  # noqa: E731
    markers = np.concatenate([np.stack(pts, 1), world(hips), world(toes)], axis=1)
    mm = MarkerMap(pelvis=0, neck=1, hips={leg: 2 + i for i, leg in enumerate(("LF", "RF", "LH", "RH"))},
                   toes={leg: 6 + i for i, leg in enumerate(("LF", "RF", "LH", "RH"))})
    return retarget_markers(markers, np.arange(len(data)) * dt, mm, path.stem, gait, f"peng2020-json:{path.name}",
                            scale=scale, cycles=cycles)


# --- BVH ------------------------------------------------------------------------------------

@dataclass
class BvhJoint:
    name: str
    parent: int
    offset: np.ndarray
    channels: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class BvhMarkerNames:
    """BVH joint names of the retargeting markers (defaults: AI4Animation dog naming)."""

    pelvis: str = "Hips"
    neck: str = "Neck"
    hips: dict = field(default_factory=lambda: {"LF": "LeftShoulder", "RF": "RightShoulder",
                                                "LH": "LeftUpLeg", "RH": "RightUpLeg"})
    toes: dict = field(default_factory=lambda: {"LF": "LeftHandSite", "RF": "RightHandSite",
                                                "LH": "LeftToeSite", "RH": "RightToeSite"})


def read_bvh(path: str | pathlib.Path) -> tuple[list[BvhJoint], np.ndarray, float]:
    """(joints, channel values [T, C], frame time). End sites become joints named <parent>Site."""
    path = pathlib.Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise MotionDataError(f"{path}: cannot read ({e})") from None
    if "HIERARCHY" not in text or "MOTION" not in text:
        raise MotionDataError(f"{path}: not a BVH file (no HIERARCHY/MOTION section)")
    head, motion = text.split("MOTION", 1)
    tokens = re.findall(r"[^\s{}]+|[{}]", head.split("HIERARCHY", 1)[1])
    joints: list[BvhJoint] = []
    stack: list[int] = []
    i = 0
    try:
        while i < len(tokens):
            tok = tokens[i]
            if tok in ("ROOT", "JOINT"):
                joints.append(BvhJoint(tokens[i + 1], stack[-1] if stack else -1, np.zeros(3)))
                i += 2
            elif tok == "End":
                parent = joints[stack[-1]].name
                joints.append(BvhJoint(f"{parent}Site", stack[-1], np.zeros(3)))
                i += 2
            elif tok == "{":
                stack.append(len(joints) - 1)
                i += 1
            elif tok == "}":
                stack.pop()
                i += 1
            elif tok == "OFFSET":
                joints[stack[-1]].offset = np.array([float(v) for v in tokens[i + 1 : i + 4]])
                i += 4
            elif tok == "CHANNELS":
                n = int(tokens[i + 1])
                joints[stack[-1]].channels = tokens[i + 2 : i + 2 + n]
                i += 2 + n
            else:
                raise MotionDataError(f"{path}: unexpected token '{tok}' in HIERARCHY")
    except (IndexError, ValueError) as e:
        raise MotionDataError(f"{path}: malformed HIERARCHY ({e})") from None
    lines = [ln for ln in motion.strip().splitlines() if ln.strip()]
    try:
        n_frames = int(lines[0].split(":")[1])
        frame_time = float(lines[1].split(":")[1])
        rows = [[float(v) for v in ln.split()] for ln in lines[2:]]
    except (IndexError, ValueError) as e:
        raise MotionDataError(f"{path}: malformed MOTION section ({e})") from None
    n_ch = sum(len(j.channels) for j in joints)
    bad = [k for k, r in enumerate(rows) if len(r) != n_ch]
    if bad or len(rows) != n_frames:
        raise MotionDataError(f"{path}: MOTION has {len(rows)} frames (header says {n_frames}); frames {bad[:10]} "
                              f"do not have the {n_ch} values the CHANNELS declare")
    values = np.array(rows, dtype=np.float64).reshape(n_frames, n_ch)
    _check_finite(path, "MOTION", values)
    return joints, values, frame_time


def _axis_rot(axis: str, deg: np.ndarray) -> np.ndarray:
    a = np.deg2rad(deg)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    m = {"X": [[o, z, z], [z, c, -s], [z, s, c]], "Y": [[c, z, s], [z, o, z], [-s, z, c]],
         "Z": [[c, -s, z], [s, c, z], [z, z, o]]}[axis]
    return np.moveaxis(np.array(m), (0, 1), (-2, -1))


def bvh_positions(joints: list[BvhJoint], values: np.ndarray) -> np.ndarray:
    """Global joint positions [T, J, 3] in the file's units and axes."""
    t = len(values)
    pos = np.zeros((t, len(joints), 3))
    rot = np.zeros((t, len(joints), 3, 3))
    col = 0
    for k, j in enumerate(joints):
        local_r = np.broadcast_to(np.eye(3), (t, 3, 3)).copy()
        local_p = np.broadcast_to(j.offset, (t, 3)).copy()
        for ch in j.channels:
            v = values[:, col]
            col += 1
            if ch.endswith("position"):
                local_p[:, "XYZ".index(ch[0])] += v
            elif ch.endswith("rotation"):
                local_r = local_r @ _axis_rot(ch[0], v)
        if j.parent < 0:
            pos[:, k], rot[:, k] = local_p, local_r
        else:
            pos[:, k] = pos[:, j.parent] + np.einsum("tij,tj->ti", rot[:, j.parent], local_p)
            rot[:, k] = rot[:, j.parent] @ local_r
    return pos


def load_bvh(path: str | pathlib.Path, gait: str, names: BvhMarkerNames = BvhMarkerNames(), unit: float = 0.01,
             y_up: bool = True, cycles: int = 1, scale: float | None = None,
             frames: tuple[int, int] | None = None) -> MotionClip:
    path = pathlib.Path(path)
    joints, values, frame_time = read_bvh(path)
    index = {j.name: k for k, j in enumerate(joints)}
    wanted = [names.pelvis, names.neck, *names.hips.values(), *names.toes.values()]
    missing = [n for n in wanted if n not in index]
    if missing:
        raise MotionDataError(f"{path}: joints {missing} not in the BVH (has {sorted(index)[:40]})")
    if frames is not None:
        values = values[frames[0] : frames[1]]
    p = bvh_positions(joints, values) * unit
    if y_up:
        p = _y_up_to_z_up(p)
    mm = MarkerMap(index[names.pelvis], index[names.neck], {k: index[v] for k, v in names.hips.items()},
                   {k: index[v] for k, v in names.toes.items()})
    return retarget_markers(p, np.arange(len(values)) * frame_time, mm, path.stem, gait, f"bvh:{path.name}",
                            scale=scale, cycles=cycles)
