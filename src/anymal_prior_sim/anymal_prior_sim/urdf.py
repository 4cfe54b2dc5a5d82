"""The robot as URDF, for /robot_description: generated, never written by hand.

Joints (names, origins, axes, limits) come from ``robot.kinematic_tree`` and the limits in
``robot``; visuals, collisions and inertias are read off the MuJoCo model compiled from the same
XML as every simulated scene (``mjcf.robot_model``), so the URDF and the MJCF cannot disagree.
MuJoCo capsules (URDF has none) become a cylinder and two spheres. Links: ``base``, per leg
``<leg>_HIP``, ``<leg>_THIGH``, ``<leg>_SHANK``, ``<leg>_FOOT``, and the mounts ``lidar``, ``imu``
(the frame names can be renamed, as the bridge's ``*_frame`` parameters do).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import mujoco
import numpy as np

from . import robot as R
from .mjcf import GROUP_ROBOT, robot_model


def _v(a) -> str:
    return " ".join(f"{float(x):.9g}" for x in a)


def _rpy(mat: np.ndarray) -> np.ndarray:
    """URDF's roll, pitch, yaw (R = Rz(yaw) Ry(pitch) Rx(roll)) of a rotation matrix."""
    pitch = np.arcsin(np.clip(-mat[2, 0], -1.0, 1.0))
    if abs(mat[2, 0]) < 1.0 - 1e-12:
        return np.array([np.arctan2(mat[2, 1], mat[2, 2]), pitch, np.arctan2(mat[1, 0], mat[0, 0])])
    return np.array([np.arctan2(-mat[1, 2], mat[1, 1]), pitch, 0.0])  # gimbal lock: roll takes it all


def _origin(parent: ET.Element, xyz, quat_wxyz=(1.0, 0.0, 0.0, 0.0)) -> None:
    attrs = {"xyz": _v(xyz)}
    rpy = _rpy(R.quat_wxyz_to_matrix(np.asarray(quat_wxyz, dtype=np.float64)))
    if np.any(np.abs(rpy) > 0):
        attrs["rpy"] = _v(rpy)
    ET.SubElement(parent, "origin", attrs)


def _shapes(model: mujoco.MjModel, g: int) -> list[tuple[np.ndarray, np.ndarray, str, dict]]:
    """(pos, quat_wxyz, URDF geometry tag, attributes) in the body frame for geom ``g``."""
    pos, quat, size = model.geom_pos[g].copy(), model.geom_quat[g].copy(), model.geom_size[g]
    t = model.geom_type[g]
    if t == mujoco.mjtGeom.mjGEOM_BOX:
        return [(pos, quat, "box", {"size": _v(2 * size)})]
    if t == mujoco.mjtGeom.mjGEOM_SPHERE:
        return [(pos, quat, "sphere", {"radius": f"{size[0]:.9g}"})]
    if t == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return [(pos, quat, "cylinder", {"radius": f"{size[0]:.9g}", "length": f"{2 * size[1]:.9g}"})]
    if t == mujoco.mjtGeom.mjGEOM_CAPSULE:
        axis = R.quat_wxyz_to_matrix(quat)[:, 2]
        out = [(pos, quat, "cylinder", {"radius": f"{size[0]:.9g}", "length": f"{2 * size[1]:.9g}"})]
        for end in (-1.0, 1.0):
            out.append((pos + end * size[1] * axis, np.array([1.0, 0.0, 0.0, 0.0]), "sphere",
                        {"radius": f"{size[0]:.9g}"}))
        return out
    raise ValueError(f"geom {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g)}: type {t} has no URDF form")


def urdf_xml(base: str = "base", lidar: str = "lidar", imu: str = "imu", name: str = "anymal_d") -> str:
    """The URDF text. ``base``, ``lidar`` and ``imu`` name those links (the other links keep the
    MJCF's names)."""
    model = robot_model()
    moving, fixed = R.kinematic_tree(base, lidar, imu)
    rename = {"base": base}
    root = ET.Element("robot", {"name": name})
    links = [base] + [j.child for j in moving + fixed]
    for link in links:
        el = ET.SubElement(root, "link", {"name": link})
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, {v: k for k, v in rename.items()}.get(link, link))
        if body < 0:
            continue  # FOOT, lidar, imu: frames without mass or shape of their own
        inertial = ET.SubElement(el, "inertial")
        _origin(inertial, model.body_ipos[body], model.body_iquat[body])
        ET.SubElement(inertial, "mass", {"value": f"{model.body_mass[body]:.9g}"})
        i = model.body_inertia[body]
        ET.SubElement(inertial, "inertia", {"ixx": f"{i[0]:.9g}", "ixy": "0", "ixz": "0",
                                            "iyy": f"{i[1]:.9g}", "iyz": "0", "izz": f"{i[2]:.9g}"})
        for g in np.flatnonzero((model.geom_bodyid == body) & (model.geom_group == GROUP_ROBOT)):
            gname = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, int(g))
            for k, (pos, quat, tag, attrs) in enumerate(_shapes(model, int(g))):
                for kind in ("visual", "collision"):
                    shape = ET.SubElement(el, kind, {"name": f"{gname}_{k}" if k else gname})
                    _origin(shape, pos, quat)
                    ET.SubElement(ET.SubElement(shape, "geometry"), tag, attrs)
                    if kind == "visual":
                        mat = ET.SubElement(shape, "material", {"name": f"{gname}_color"})
                        ET.SubElement(mat, "color", {"rgba": _v(model.geom_rgba[g])})
    for j in moving:
        el = ET.SubElement(root, "joint", {"name": j.name, "type": "revolute"})
        ET.SubElement(el, "parent", {"link": j.parent})
        ET.SubElement(el, "child", {"link": j.child})
        _origin(el, j.origin)
        ET.SubElement(el, "axis", {"xyz": _v(j.axis)})
        ET.SubElement(el, "limit", {"lower": f"{R.JOINT_LOWER[j.name]:.9g}", "upper": f"{R.JOINT_UPPER[j.name]:.9g}",
                                    "effort": f"{R.EFFORT_LIMIT:.9g}", "velocity": f"{R.VELOCITY_LIMIT:.9g}"})
    for j in fixed:
        el = ET.SubElement(root, "joint", {"name": j.name, "type": "fixed"})
        ET.SubElement(el, "parent", {"link": j.parent})
        ET.SubElement(el, "child", {"link": j.child})
        _origin(el, j.origin)
    ET.indent(root)
    return '<?xml version="1.0"?>\n<!-- generated by anymal_prior_sim.urdf from anymal_prior_sim.robot; do not edit -->\n' \
        + ET.tostring(root, encoding="unicode") + "\n"


def main() -> int:
    """`ros2 run anymal_prior_sim urdf > anymal_d.urdf`: the URDF on stdout."""
    import sys

    sys.stdout.write(urdf_xml())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
