"""MuJoCo model of ANYmal-D on a generated terrain, written from the constants in ``robot``.

Geom groups, so that rays and rendering can choose what they see:
  0  terrain that both collides and is ray-cast (ground plane, boxes)
  1  robot (never hit by its own LiDAR)
  2  heightfields (contact only: rays against them cost ~100x a mesh)
  3  ray-only mesh copies of heightfields (no contact; hidden by MuJoCo's default render flags.
     They must not be transparent: mj_ray skips geoms with alpha 0)
  4  inert padding far below the world (``build_models_alike``)
Robot geoms collide only with terrain (contype 1 / conaffinity 0 against terrain 0 / 1): no
self-collision, as in public ANYmal training configs.
"""

from __future__ import annotations

import numpy as np
import mujoco

from . import robot as R
from .terrain import Terrain

GROUP_TERRAIN, GROUP_ROBOT, GROUP_HFIELD, GROUP_RAY_MESH, GROUP_PADDING = 0, 1, 2, 3, 4
RAY_GEOMGROUP = np.array([1, 0, 0, 1, 0, 0], dtype=np.uint8)

# Touch sensors (normal force of contacts inside a site slightly larger than the geom): feet for
# contact forces, thighs/shanks for the collision penalties, the base for terminations. Site group 5.
TOUCH_SENSORS: tuple[str, ...] = (
    tuple(f"{leg}_FOOT_touch" for leg in R.LEG_NAMES) + tuple(f"{leg}_THIGH_touch" for leg in R.LEG_NAMES)
    + tuple(f"{leg}_SHANK_touch" for leg in R.LEG_NAMES) + ("base_touch",))

_ROBOT_GEOM = f'contype="1" conaffinity="0" group="{GROUP_ROBOT}"'
_TERRAIN_GEOM = f'contype="0" conaffinity="1" group="{GROUP_TERRAIN}"'


_COMPILER = '<compiler angle="radian" autolimits="true"/>'


def _v(a) -> str:
    return " ".join(f"{float(x):.6g}" for x in a)


def _rod_inertia(mass: float, length: float, radius: float) -> str:
    """Diagonal inertia of a solid rod, isotropic about its perpendiculars (an approximation)."""
    perp = mass * (3 * radius**2 + length**2) / 12
    return _v([perp, perp, max(perp, 0.5 * mass * radius**2)])


def _leg_xml(leg: str) -> str:
    haa, hfe, kfe, foot = R.leg_offsets(leg)
    lo, hi = R.JOINT_LOWER[f"{leg}_HAA"], R.JOINT_UPPER[f"{leg}_HAA"]
    sy = R.LEG_SIGNS[leg][1]
    foot_sphere = foot + np.array([0.0, 0.0, R.FOOT_SPHERE_ABOVE_FOOT])
    return f"""
      <body name="{leg}_HIP" pos="{_v(haa)}">
        <inertial pos="{_v(hfe / 2)}" mass="{R.HIP_MASS}" diaginertia="0.005 0.005 0.005"/>
        <joint name="{leg}_HAA" axis="1 0 0" range="{lo} {hi}" limited="true"/>
        <geom name="{leg}_HIP_collision" type="cylinder" size="0.06 0.04" pos="{_v(hfe)}" euler="1.5708 0 0" {_ROBOT_GEOM} rgba="0.8 0.3 0.1 1"/>
        <body name="{leg}_THIGH" pos="{_v(hfe)}">
          <inertial pos="{_v(kfe / 2)}" mass="{R.THIGH_MASS}" diaginertia="{_rod_inertia(R.THIGH_MASS, np.linalg.norm(kfe), 0.05)}"/>
          <joint name="{leg}_HFE" axis="0 1 0"/>
          <geom name="{leg}_THIGH_collision" type="capsule" size="0.045" fromto="0 {0.06 * sy:.4g} -0.03 {_v(kfe * [1, 1, 0.8])}" {_ROBOT_GEOM} rgba="0.15 0.15 0.15 1"/>
          <site name="{leg}_THIGH_touch" type="capsule" size="0.055" fromto="0 {0.06 * sy:.4g} -0.03 {_v(kfe * [1, 1, 0.8])}" group="5"/>
          <body name="{leg}_SHANK" pos="{_v(kfe)}">
            <inertial pos="{_v(foot / 2)}" mass="{R.SHANK_MASS}" diaginertia="{_rod_inertia(R.SHANK_MASS, np.linalg.norm(foot), 0.03)}"/>
            <joint name="{leg}_KFE" axis="0 1 0"/>
            <geom name="{leg}_SHANK_collision" type="capsule" size="0.03" fromto="{_v(foot * [0.1, 1, 0.05])} {_v(foot_sphere + [0, 0, 0.06])}" {_ROBOT_GEOM} rgba="0.8 0.3 0.1 1"/>
            <site name="{leg}_SHANK_touch" type="capsule" size="0.04" fromto="{_v(foot * [0.1, 1, 0.05])} {_v(foot_sphere + [0, 0, 0.06])}" group="5"/>
            <site name="{leg}_FOOT_touch" type="sphere" size="{R.FOOT_RADIUS + 0.01}" pos="{_v(foot_sphere)}" group="5"/>
            <geom name="{leg}_FOOT_collision" type="sphere" size="{R.FOOT_RADIUS}" pos="{_v(foot_sphere)}" {_ROBOT_GEOM} friction="1.0 0.005 0.0001" rgba="0.1 0.1 0.1 1"/>
            <site name="{leg}_FOOT" pos="{_v(foot)}" size="0.01"/>
          </body>
        </body>
      </body>"""


def robot_xml(actuation: R.Actuation) -> tuple[str, str, str]:
    """(worldbody fragment, actuator section, sensor section) of the robot."""
    bx = R.BASE_BOX_SIZE / 2
    ib = [R.BASE_MASS * (bx[1] ** 2 + bx[2] ** 2) * 4 / 12, R.BASE_MASS * (bx[0] ** 2 + bx[2] ** 2) * 4 / 12,
          R.BASE_MASS * (bx[0] ** 2 + bx[1] ** 2) * 4 / 12]
    body = f"""
    <body name="base" pos="0 0 {R.DEFAULT_BASE_HEIGHT}">
      <freejoint name="base"/>
      <inertial pos="0 0 {R.BASE_BOX_OFFSET_Z}" mass="{R.BASE_MASS:.4f}" diaginertia="{_v(ib)}"/>
      <geom name="base_collision" type="box" size="{_v(bx)}" pos="0 0 {R.BASE_BOX_OFFSET_Z}" {_ROBOT_GEOM} rgba="0.85 0.85 0.85 1"/>
      <site name="base_touch" type="box" size="{_v(bx + 0.01)}" pos="0 0 {R.BASE_BOX_OFFSET_Z}" group="5"/>
      <site name="imu" pos="{_v(R.IMU_IN_BASE)}" size="0.01"/>
      <site name="lidar" pos="{_v(R.LIDAR_IN_BASE)}" size="0.03"/>
      <geom name="lidar_housing" type="cylinder" size="0.05 0.035" pos="{_v(R.LIDAR_IN_BASE - [0, 0, 0.04])}" {_ROBOT_GEOM} rgba="0.2 0.2 0.2 1"/>
      {"".join(_leg_xml(leg) for leg in R.LEG_NAMES)}
    </body>"""
    # Torque motors: the PD and the torque-speed envelope are computed by ``robot.Actuation`` every
    # physics step (simulator and training backend alike); MuJoCo only applies the torque.
    act = "".join(
        f'<motor name="{j}" joint="{j}" ctrllimited="true" '
        f'ctrlrange="{-actuation.effort_limit} {actuation.effort_limit}"/>'
        for j in R.JOINT_NAMES
    )
    sens = ('<gyro name="imu_gyro" site="imu"/><accelerometer name="imu_acc" site="imu"/>'
            '<framequat name="imu_quat" objtype="site" objname="imu"/>'
            + "".join(f'<touch name="{n}" site="{n}"/>' for n in TOUCH_SENSORS))
    return body, act, sens


def _grid_mesh(name: str, heights: np.ndarray, res: float) -> str:
    """A mesh asset on a vertex grid [ni + 1, nj + 1] of heights, centred on its xy extent, split along
    MuJoCo's heightfield diagonal."""
    ni, nj = heights.shape[0] - 1, heights.shape[1] - 1
    X, Y = np.meshgrid(np.arange(ni + 1) * res - ni * res / 2, np.arange(nj + 1) * res - nj * res / 2, indexing="ij")
    verts = np.stack([X, Y, heights], -1).reshape(-1, 3)
    idx = np.arange((ni + 1) * (nj + 1)).reshape(ni + 1, nj + 1)
    a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return (f'<mesh name="{name}" inertia="shell" maxhullvert="4" vertex="{_v(verts.ravel())}" '
            f'face="{" ".join(map(str, faces.ravel()))}"/>')


def _terrain_xml(terrain: Terrain) -> tuple[str, str]:
    """(asset section, worldbody fragment) for the terrain."""
    x0, x1, y0, y1 = terrain.extent
    # Rays hit a plane only within its size: make it reach past the LiDAR range from anywhere on the
    # terrain (centred on it, so that a tile cropped far from the origin has a plane of its own size).
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    half = max(x1 - x0, y1 - y0) / 2 + 120.0
    world = [f'<geom name="ground" type="plane" pos="{cx:.6g} {cy:.6g} 0" size="{half} {half} 0.1" {_TERRAIN_GEOM} '
             'material="ground"/>']
    for k, (cx, cy, cz, hx, hy, hz) in enumerate(terrain.boxes):
        world.append(f'<geom name="box{k}" type="box" pos="{cx:.6g} {cy:.6g} {cz:.6g}" '
                     f'size="{hx:.6g} {hy:.6g} {hz:.6g}" {_TERRAIN_GEOM} material="step"/>')
    assets = []
    res = terrain.resolution
    for k, (i0, j0, ni, nj) in enumerate(terrain.hfields):
        v = terrain.verts[i0 : i0 + ni + 1, j0 : j0 + nj + 1]
        lo, hi = float(v.min()), float(v.max())
        cx, cy = terrain.origin[0] + (i0 + ni / 2) * res, terrain.origin[1] + (j0 + nj / 2) * res
        sx, sy = ni * res / 2, nj * res / 2
        assets.append(f'<hfield name="hf{k}" nrow="{nj + 1}" ncol="{ni + 1}" '
                      f'size="{sx:.6g} {sy:.6g} {max(hi - lo, 1e-4):.6g} 0.05"/>')
        world.append(f'<geom name="hfield{k}" type="hfield" hfield="hf{k}" pos="{cx:.6g} {cy:.6g} {lo:.6g}" '
                     f'contype="0" conaffinity="1" group="{GROUP_HFIELD}" material="slope"/>')
        # Ray-only mesh copy on the same triangles.
        assets.append(_grid_mesh(f"hfmesh{k}", v - lo, res))
        world.append(f'<geom name="hfray{k}" type="mesh" mesh="hfmesh{k}" pos="{cx:.6g} {cy:.6g} {lo:.6g}" '
                     f'contype="0" conaffinity="0" group="{GROUP_RAY_MESH}" material="slope"/>')
    return "".join(assets), "\n".join(world)


def _padding_xml(geoms: int, mesh_cells: tuple[int, int] | None, res: float) -> tuple[str, str]:
    """(assets, worldbody) of inert padding far below the world (group 4: never ray-cast, never
    rendered by default): ``geoms`` tiny boxes that collide with nothing near, and a flat mesh of
    ``mesh_cells``. It gives models of different terrains one MjData layout (``build_models_alike``)."""
    world = "".join(f'<geom name="pad{k}" type="box" pos="{1000 + k} 1000 -100" size="0.01 0.01 0.01" '
                    f'contype="0" conaffinity="1" group="{GROUP_PADDING}"/>' for k in range(geoms))
    if mesh_cells is None:
        return "", world
    assets = _grid_mesh("padmesh", np.zeros((mesh_cells[0] + 1, mesh_cells[1] + 1)), res)
    world += (f'<geom name="padmesh" type="mesh" mesh="padmesh" pos="1000 1000 -200" contype="0" conaffinity="0" '
              f'group="{GROUP_PADDING}"/>')
    return assets, world


def scene_xml(terrain: Terrain, timing: R.Timing, actuation: R.Actuation, pad_geoms: int = 0,
              pad_mesh: tuple[int, int] | None = None) -> str:
    body, act, sens = robot_xml(actuation)
    assets, world = _terrain_xml(terrain)
    pad_assets, pad_world = _padding_xml(pad_geoms, pad_mesh, terrain.resolution)
    assets, world = assets + pad_assets, world + pad_world
    return f"""<mujoco model="anymal_d_{terrain.name}">
  {_COMPILER}
  <!-- noslip: without it the splayed stance creeps outward on soft contacts and the robot sinks
       from 0.55 m to 0.25 m in 10 s under default targets; +13% step cost (elliptic cones: +115%) -->
  <option timestep="{timing.physics_dt}" integrator="implicitfast" noslip_iterations="5"/>
  <size memory="64M"/>
  <visual><global offwidth="1280" offheight="720"/><quality shadowsize="2048"/></visual>
  <default><joint armature="0.01" damping="0.0"/><geom solref="0.005 1"/></default>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.45 0.5 0.55" rgb2="0.35 0.4 0.45" width="512" height="512"/>
    <material name="ground" texture="grid" texrepeat="1 1" texuniform="true"/>
    <material name="step" rgba="0.62 0.58 0.5 1"/>
    <material name="slope" rgba="0.5 0.6 0.45 1"/>
    {assets}
  </asset>
  <worldbody>
    <light directional="true" pos="0 0 10" dir="0.3 0.3 -1"/>
    {world}
    {body}
  </worldbody>
  <actuator>{act}</actuator>
  <sensor>{sens}</sensor>
</mujoco>"""


def robot_model(actuation: R.Actuation | None = None) -> mujoco.MjModel:
    """The robot alone (no terrain, no options), compiled from the same XML as in every scene: what
    the URDF (``urdf.py``) reads its visuals, collisions and inertias from."""
    body, act, sens = robot_xml(actuation or R.Actuation())
    return mujoco.MjModel.from_xml_string(
        f'<mujoco model="anymal_d">{_COMPILER}<worldbody>{body}</worldbody>'
        f'<actuator>{act}</actuator><sensor>{sens}</sensor></mujoco>')


def build_model(terrain: Terrain, timing: R.Timing | None = None, actuation: R.Actuation | None = None,
                pad_geoms: int = 0, pad_mesh: tuple[int, int] | None = None) -> mujoco.MjModel:
    """Compile the scene and write the heightfield samples (normalised per field, as MuJoCo stores them)."""
    timing, actuation = timing or R.Timing(), actuation or R.Actuation()
    model = mujoco.MjModel.from_xml_string(scene_xml(terrain, timing, actuation, pad_geoms, pad_mesh))
    for k, (i0, j0, ni, nj) in enumerate(terrain.hfields):
        v = terrain.verts[i0 : i0 + ni + 1, j0 : j0 + nj + 1]
        lo, span = v.min(), model.hfield_size[k, 2]
        adr, nrow, ncol = model.hfield_adr[k], model.hfield_nrow[k], model.hfield_ncol[k]
        # hfield data is row-major with rows along +y (row 0 at -y), columns along +x.
        model.hfield_data[adr : adr + nrow * ncol] = ((v - lo) / span).T.ravel()
    return model


def build_models_alike(terrains: list[Terrain], timing: R.Timing | None = None,
                       actuation: R.Actuation | None = None) -> list[mujoco.MjModel]:
    """One model per terrain, all with the MjData layout of one another, so that one
    ``mujoco.batch.Batch`` can step each robot in the world of its own terrain (``set_models``).
    MjData's sizes follow the geom count and the bounding-volume count (meshes included); each model
    is padded (``_padding_xml``) to the largest geom count, and one without a slope gets an inert
    flat mesh of the slopes' size. Terrains may hold at most one heightfield, all of one size."""
    cells = {(ni, nj) for t in terrains for (_, _, ni, nj) in t.hfields}
    if len(cells) > 1 or any(len(t.hfields) > 1 for t in terrains):
        raise ValueError(f"build_models_alike: terrains hold heightfields of sizes {sorted(cells)}; expected at most one each, of one size")
    mesh = next(iter(cells)) if cells else None
    needs_mesh = [mesh is not None and not t.hfields for t in terrains]
    plain = [build_model(t, timing, actuation) for t in terrains]
    total = max(m.ngeom + int(k) for m, k in zip(plain, needs_mesh))
    models = [m if m.ngeom == total and not k else
              build_model(t, timing, actuation, total - m.ngeom - int(k), mesh if k else None)
              for t, m, k in zip(terrains, plain, needs_mesh)]
    if len({(m.ngeom, m.nbvh) for m in models}) != 1:
        raise ValueError("build_models_alike: padded models still differ in geoms or bounding volumes: "
                         f"{sorted({(m.ngeom, m.nbvh) for m in models})}")
    return models
