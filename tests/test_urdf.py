"""The URDF on /robot_description against the MuJoCo model the simulation runs (same robot.py numbers)."""

import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from anymal_prior_sim import robot as R
from anymal_prior_sim.mjcf import GROUP_ROBOT, robot_model
from anymal_prior_sim.urdf import urdf_xml

RNG = np.random.default_rng(7)
POSES = [R.DEFAULT_Q, np.zeros(12)] + [RNG.uniform(R.LOWER_Q.clip(-2, 2), R.UPPER_Q.clip(-2, 2)) for _ in range(5)]


def _rpy_matrix(rpy):
    r, p, y = rpy
    rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    return rz @ ry @ rx


def _axis_angle(axis, a):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(a) * k + (1 - np.cos(a)) * k @ k


def _origin(el):
    o = el.find("origin")
    xyz = np.array([float(x) for x in o.get("xyz", "0 0 0").split()]) if o is not None else np.zeros(3)
    rpy = np.array([float(x) for x in o.get("rpy", "0 0 0").split()]) if o is not None else np.zeros(3)
    return xyz, _rpy_matrix(rpy)


def urdf_fk(root: ET.Element, q: dict[str, float]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Every link's pose in the root link, by walking the URDF's joints (written here from the URDF
    spec, not from robot.py)."""
    joints = {j.find("child").get("link"): j for j in root.findall("joint")}
    poses = {}

    def pose(link):
        if link in poses:
            return poses[link]
        j = joints.get(link)
        if j is None:
            poses[link] = (np.zeros(3), np.eye(3))
            return poses[link]
        pp, pr = pose(j.find("parent").get("link"))
        xyz, rot = _origin(j)
        if j.get("type") == "revolute":
            rot = rot @ _axis_angle([float(x) for x in j.find("axis").get("xyz").split()], q[j.get("name")])
        poses[link] = (pp + pr @ xyz, pr @ rot)
        return poses[link]

    for link in root.findall("link"):
        pose(link.get("name"))
    return poses


def mujoco_frames(q: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Bodies and the FOOT / lidar / imu sites of the simulated model, base at the origin."""
    m = robot_model()
    d = mujoco.MjData(m)
    d.qpos[:7] = [0, 0, 0, 1, 0, 0, 0]
    for k, name in enumerate(R.JOINT_NAMES):
        d.qpos[m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)]] = q[k]
    mujoco.mj_kinematics(m, d)
    out = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b): (d.xpos[b].copy(), d.xmat[b].reshape(3, 3).copy())
           for b in range(1, m.nbody)}
    for name in [*R.FOOT_NAMES, "lidar", "imu"]:
        s = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, name)
        out[name] = (d.site_xpos[s].copy(), d.site_xmat[s].reshape(3, 3).copy())
    return out, m, d


@pytest.fixture(scope="module")
def urdf():
    return ET.fromstring(urdf_xml())


def test_links_joints_and_limits_follow_robot_module(urdf):
    links = {link.get("name") for link in urdf.findall("link")}
    expected = {"base", "lidar", "imu"} | {n for leg in R.LEG_NAMES for n in R.link_names(leg)}
    assert links == expected
    revolute = [j for j in urdf.findall("joint") if j.get("type") == "revolute"]
    assert [j.get("name") for j in revolute] == list(R.JOINT_NAMES)
    for j in revolute:
        lim = j.find("limit")
        name = j.get("name")
        assert float(lim.get("lower")) == pytest.approx(R.JOINT_LOWER[name])
        assert float(lim.get("upper")) == pytest.approx(R.JOINT_UPPER[name])
        assert float(lim.get("effort")) == R.EFFORT_LIMIT and float(lim.get("velocity")) == R.VELOCITY_LIMIT
    mass = sum(float(link.find("inertial/mass").get("value")) for link in urdf.findall("link")
               if link.find("inertial") is not None)
    assert mass == pytest.approx(51.6, abs=1e-6)


@pytest.mark.parametrize("k", range(len(POSES)))
def test_urdf_kinematics_equal_mujoco(urdf, k):
    q = POSES[k]
    fk = urdf_fk(urdf, dict(zip(R.JOINT_NAMES, q)))
    mj, _, _ = mujoco_frames(q)
    assert set(fk) == set(mj)
    for name, (p, rot) in mj.items():
        np.testing.assert_allclose(fk[name][0], p, atol=1e-9, err_msg=name)
        np.testing.assert_allclose(fk[name][1], rot, atol=1e-9, err_msg=name)
    # and robot.py's own forward kinematics (what the perception node uses) says the same
    np.testing.assert_allclose(R.foot_positions_base(q), np.stack([mj[f][0] for f in R.FOOT_NAMES]), atol=1e-12)


def test_visuals_sit_where_mujoco_draws_the_geoms(urdf):
    q = POSES[3]
    fk = urdf_fk(urdf, dict(zip(R.JOINT_NAMES, q)))
    _, m, d = mujoco_frames(q)
    visuals = {v.get("name"): (link.get("name"), v) for link in urdf.findall("link") for v in link.findall("visual")}
    robot_geoms = [g for g in range(m.ngeom) if m.geom_group[g] == GROUP_ROBOT]
    assert len(robot_geoms) == 18
    for g in robot_geoms:
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g)
        link, v = visuals[name]  # the capsule's cylinder, or the geom itself
        lp, lr = fk[link]
        xyz, rot = _origin(v)
        np.testing.assert_allclose(lp + lr @ xyz, d.geom_xpos[g], atol=1e-7, err_msg=name)
        np.testing.assert_allclose(lr @ rot, d.geom_xmat[g].reshape(3, 3), atol=1e-7, err_msg=name)
        geom = v.find("geometry")[0]
        size = m.geom_size[g]
        if geom.tag == "box":
            np.testing.assert_allclose([float(x) for x in geom.get("size").split()], 2 * size, rtol=1e-7)
        else:
            assert float(geom.get("radius")) == pytest.approx(size[0], rel=1e-7)
        if geom.tag == "cylinder":
            assert float(geom.get("length")) == pytest.approx(2 * size[1], rel=1e-7)


def test_mujoco_compiles_the_urdf_to_the_same_kinematics():
    """MuJoCo's own URDF importer (an independent parser) gives the same frames."""
    text = urdf_xml().replace('<robot name="anymal_d">',
                              '<robot name="anymal_d"><mujoco><compiler fusestatic="false" discardvisual="false"/></mujoco>', 1)
    m = mujoco.MjModel.from_xml_string(text)
    d = mujoco.MjData(m)
    q = POSES[4]
    for k, name in enumerate(R.JOINT_NAMES):
        d.qpos[m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)]] = q[k]
    mujoco.mj_kinematics(m, d)
    mj, _, _ = mujoco_frames(q)
    for name, (p, rot) in mj.items():
        b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
        assert b >= 0, name
        np.testing.assert_allclose(d.xpos[b], p, atol=1e-9, err_msg=name)
        np.testing.assert_allclose(d.xmat[b].reshape(3, 3), rot, atol=1e-9, err_msg=name)


def test_frame_names_follow_the_bridge_parameters():
    root = ET.fromstring(urdf_xml(base="base_link", lidar="velodyne", imu="imu_link"))
    links = {link.get("name") for link in root.findall("link")}
    assert {"base_link", "velodyne", "imu_link"} <= links and "base" not in links
    base = next(link for link in root.findall("link") if link.get("name") == "base_link")
    assert base.find("inertial/mass") is not None and base.find("visual") is not None


def test_joint_rotations_chain_to_the_feet():
    """robot.joint_rotations_xyzw (what /tf carries) composed along the tree gives the feet."""
    moving, fixed = R.kinematic_tree()
    for q in POSES:
        quats = R.joint_rotations_xyzw(q)
        frames = {"base": (np.zeros(3), np.eye(3))}
        for j, quat in [(j, quats[k]) for k, j in enumerate(moving)] + [(j, np.array([0, 0, 0, 1.0])) for j in fixed]:
            pp, pr = frames[j.parent]
            rot = R.quat_wxyz_to_matrix(quat[[3, 0, 1, 2]])
            frames[j.child] = (pp + pr @ j.origin, pr @ rot)
        np.testing.assert_allclose(np.stack([frames[f][0] for f in R.FOOT_NAMES]), R.foot_positions_base(q), atol=1e-12)
