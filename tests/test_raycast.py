"""Embree terrain ray casting against the mj_multiRay reference: hits, misses, distances, rebuilds,
and the batched sparse cone of training against the node's per-cloud reduction."""

import zlib

import mujoco
import numpy as np
import pytest

from anymal_prior_policy.sparse_lidar import SparseCone
from anymal_prior_sim.mjcf import build_model
from anymal_prior_sim.raycast import TerrainRaycaster, hidden_in_boxes, mujoco_cast, terrain_triangles
from anymal_prior_sim.sensors import LidarCaster, LidarPattern
from anymal_prior_sim.simulator import SimConfig, Simulator
from anymal_prior_sim.terrain import TERRAIN_NAMES, generate

PATTERN = LidarPattern(azimuth_resolution_deg=1.0)  # 5,760 rays: the full pattern's geometry, fewer azimuths


def _poses(terrain, rng, k=3):
    """LiDAR origins above the terrain and random headings (random, so no ray lies exactly on a box face)."""
    x0, x1, y0, y1 = terrain.extent
    xy = np.c_[rng.uniform(x0 + 1, x1 - 1, k), rng.uniform(y0 + 1, y1 - 1, k)]
    xy[0] = terrain.spawn + rng.normal(0, 0.05, 2)
    z = terrain.height_at(xy) + 0.76
    yaw, pitch = rng.uniform(-np.pi, np.pi, k), rng.normal(0, 0.1, k)
    return np.c_[xy, z], yaw, pitch


def _rot(yaw, pitch):
    cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    return np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]]) @ np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])


@pytest.mark.parametrize("name", TERRAIN_NAMES)
def test_embree_equals_mj_multiray_on_every_terrain(name):
    """Same hit set and distances to 1e-4 m, but for rays that graze an edge or a face exactly
    (measured: ~1 ray in 100,000 over 90 random poses per terrain, up to 0.36 m apart, where one
    caster counts the edge and the other passes it): at most 2 such rays in a pose's 5,760."""
    terrain = generate(name, 0.8, seed=3)
    model = build_model(terrain)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    caster = TerrainRaycaster(model, threads=1)
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    origins, yaws, pitches = _poses(terrain, rng)
    for o, yaw, pitch in zip(origins, yaws, pitches):
        dirs = PATTERN.directions @ _rot(yaw, pitch).T
        ref, geom = mujoco_cast(model, data, o, dirs, PATTERN.max_range)
        ref[ref > PATTERN.max_range] = -1.0  # mj_multiRay's cutoff only culls geoms
        got = caster.cast(o, dirs, PATTERN.max_range)
        assert (ref < 0).any() and (ref >= 0).any()  # both hits and misses were tested
        both = (ref >= 0) & (got >= 0)
        differ = ((ref >= 0) != (got >= 0)) | (both & (np.abs(got - ref) > 1e-4))
        assert differ.sum() <= 2, f"{name}: {int(differ.sum())} of {len(ref)} rays differ"
        np.testing.assert_allclose(np.median(np.abs(got[both] - ref[both])), 0.0, atol=1e-5, err_msg=name)


def test_scene_holds_only_ray_geometry_and_refuses_what_it_cannot_cast():
    terrain = generate("boxes", 0.5)
    model = build_model(terrain)
    verts, tris, owner = terrain_triangles(model)
    assert len(tris) == 2 + 12 * len(terrain.boxes)  # the plane and every box; no robot, no heightfield
    assert len(np.unique(owner)) == 1 + len(terrain.boxes)
    # the robot's own geometry is never in the scene: a ray from inside the base hits the ground
    caster = TerrainRaycaster(model)
    assert caster.cast(np.array([0.0, 0.0, 0.6]), np.array([0.0, 0.0, -1.0]))[()] == pytest.approx(0.6, abs=1e-5)
    xml_plane = '<mujoco><worldbody><geom type="plane" size="0 0 1"/></worldbody></mujoco>'
    with pytest.raises(ValueError, match="infinite plane"):
        TerrainRaycaster(mujoco.MjModel.from_xml_string(xml_plane))


def _boxes_xml(*boxes: tuple[str, str]) -> mujoco.MjModel:
    """A ground plane and boxes given as (pos, half-size) strings."""
    geoms = "".join(f'<geom type="box" pos="{pos}" size="{size}"/>' for pos, size in boxes)
    return mujoco.MjModel.from_xml_string(f'<mujoco><worldbody><geom type="plane" size="9 9 1"/>{geoms}</worldbody></mujoco>')


def test_walls_inside_a_neighbour_are_dropped_and_no_hit_changes():
    """Two columns side by side, the right one lower: its left wall lies in the taller one's right
    wall and goes (2 triangles); the taller wall reaches above the lower column and stays. Two equal,
    overlapping boxes hide nothing (each would hide the other's faces)."""
    side = _boxes_xml(("0 0 0.3", "0.5 0.5 0.3"), ("1 0 0.1", "0.5 0.5 0.1"))
    verts, tris, owner = terrain_triangles(side)
    hidden = hidden_in_boxes(side, verts, tris, owner)
    centre = verts[tris[hidden]].mean(axis=1)
    assert hidden.sum() == 2 and np.allclose(centre[:, 0], 0.5) and (owner[hidden] == 2).all()
    rng = np.random.default_rng(0)
    d = rng.normal(size=(4000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    data = mujoco.MjData(side)
    mujoco.mj_forward(side, data)
    caster = TerrainRaycaster(side, threads=1)
    for origin in ([0.5, 0.0, 1.0], [2.0, 0.3, 0.15], [-1.0, -0.2, 0.2]):
        ref, _ = mujoco_cast(side, data, np.array(origin), d)
        got = caster.cast(np.array(origin), d)
        assert (ref >= 0).sum() > 1000 and np.array_equal(ref >= 0, got >= 0)
        np.testing.assert_allclose(got[ref >= 0], ref[ref >= 0], atol=1e-4)
    same = _boxes_xml(("0 0 0.3", "0.5 0.5 0.3"), ("0 0 0.3", "0.5 0.5 0.3"))
    assert not hidden_in_boxes(same, *terrain_triangles(same)).any()
    stairs = build_model(generate("stairs_up", 0.8, seed=3))
    assert 0 < TerrainRaycaster(stairs).num_triangles < TerrainRaycaster(stairs, drop_hidden=False).num_triangles


def test_lidar_caster_modes_agree_and_follow_set_terrain():
    sim = Simulator(SimConfig(terrain="stairs_up", lidar=PATTERN))
    ref = LidarCaster(sim.model, "lidar", PATTERN, caster="mujoco")
    pts, rings = sim.lidar_scan()
    pts_ref, rings_ref = ref.scan(sim.data)
    np.testing.assert_array_equal(rings, rings_ref)
    np.testing.assert_allclose(pts, pts_ref, atol=1e-4)
    before = len(pts)
    sim.set_terrain("obstacles", 1.0, 0)  # the service's path: the caster is rebuilt with the world
    pts2, _ = sim.lidar_scan()
    ref2 = LidarCaster(sim.model, "lidar", PATTERN, caster="mujoco").scan(sim.data)[0]
    assert len(pts2) != before
    np.testing.assert_allclose(pts2, ref2, atol=1e-4)
    with pytest.raises(ValueError, match="expected 'embree' or 'mujoco'"):
        LidarCaster(sim.model, "lidar", PATTERN, caster="optix")


def test_batched_sparse_cone_is_the_nodes_reduction_of_the_same_rays():
    terrain = generate("boxes_obstacles", 0.7, seed=1)
    model = build_model(terrain)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    caster = TerrainRaycaster(model)
    cone = SparseCone()
    rng = np.random.default_rng(5)
    origins, yaws, pitches = _poses(terrain, rng, k=16)
    rots = np.stack([_rot(y, p) for y, p in zip(yaws, pitches)])
    batch = cone.cast_batch(caster, origins, rots)
    assert batch.shape == (16, cone.size) and batch.dtype == np.float32
    for i in range(16):
        # what the perception node does with a cloud of these rays, cast by the reference caster
        dirs = cone.directions @ rots[i].T
        dist, _ = mujoco_cast(model, data, origins[i], dirs, cone.max_range)
        hit = (dist >= 0) & (dist <= cone.max_range)
        want = cone.reduce(cone.directions[hit] * dist[hit, None])
        np.testing.assert_allclose(batch[i], want, atol=1e-4)
    assert (batch < cone.max_range).any() and (batch == cone.max_range).any()


def test_centre_ranges_are_reduce_batch_of_the_centre_points():
    """cast_batch skips the binning; that is only right if every bin's ray lands in its own bin."""
    cone = SparseCone(num_azimuth=24, num_elevation=6, min_range=0.5, max_range=8.0)
    rng = np.random.default_rng(3)
    t = rng.uniform(-1.0, 12.0, (7, cone.size))
    t[0, :5] = [-1.0, np.nan, 0.2, 0.5001, 7.999]
    want = cone.reduce_batch(cone.directions[None] * np.where(t >= 0, t, np.nan)[..., None])
    got = cone.reduce_centre_ranges(t)
    assert got.dtype == np.float32 and got.shape == want.shape
    np.testing.assert_array_equal(got, want)
    assert (got == cone.max_range).any() and (got < cone.max_range).any()
    assert got[0, 3] == np.float32(0.5001) and got[0, 2] == cone.max_range


@pytest.mark.parametrize("lo, hi", [(0.3, 10.0), (0.7, 7.7), (0.0, 10.1)])  # float32 of 0.7 and 7.7 lies below, of 10.1 above
def test_float32_ranges_gate_as_the_float64_rule(lo, hi):
    """cast_batch hands Embree's float32 distances (inf: a miss) to reduce_centre_ranges: its float32
    gate must decide every value as the float64 one does, the bounds' float32 neighbours included."""
    cone = SparseCone(min_range=lo, max_range=hi)
    rng = np.random.default_rng(4)
    t = rng.uniform(-1.0, hi + 2.0, (9, cone.size)).astype(np.float32)
    edges = [np.float32(lo), np.float32(hi)]
    edges += [np.nextafter(e, np.float32(d)) for e in list(edges) for d in (-np.inf, np.inf)]
    t[0, : len(edges) + 2] = edges + [np.inf, np.nan]
    got = cone.reduce_centre_ranges(t)
    np.testing.assert_array_equal(got, cone.reduce_centre_ranges(t.astype(np.float64)))
    assert got.dtype == np.float32 and (got < hi).any() and (got == np.float32(hi)).any()


def test_reduce_batch_handles_empty_and_nan_rows():
    cone = SparseCone()
    pts = np.full((2, 5, 3), np.nan)
    pts[1, 0] = 2.0 * cone.directions[7]  # the return of bin 7's ray
    out = cone.reduce_batch(pts)
    assert (out[0] == cone.max_range).all()
    assert np.sum(out[1] < cone.max_range) == 1 and out[1][7] == pytest.approx(2.0)
    np.testing.assert_array_equal(out[1], cone.reduce(pts[1, :1]))
