"""Perception cores (ROS-free): foot scans on known geometry, sparse LiDAR, map building, noise."""

import numpy as np
import pytest

from anymal_prior_policy.extero_noise import ExteroNoise, ExteroNoiseConfig
from anymal_prior_policy.foot_scan import UNKNOWN_FILL, RingPattern, foot_scan, sample_points
from anymal_prior_policy.map_builder import MapBuilder, MapBuilderConfig
from anymal_prior_policy.sparse_lidar import SparseCone
from anymal_prior_sim import robot as R
from anymal_prior_sim.robot import yaw_from_quat_wxyz
from anymal_prior_sim.sensors import ElevationMapSpec, GridMap
from anymal_prior_sim.simulator import SimConfig, Simulator
from anymal_prior_sim.terrain import TerrainParams, generate

PATTERN = RingPattern()


def test_published_pattern_has_208_samples():
    assert PATTERN.points_per_foot == 52 and PATTERN.offsets.shape == (52, 2)
    r = np.linalg.norm(PATTERN.offsets, axis=1)
    assert sorted(set(np.round(r, 6))) == [0.08, 0.16, 0.26, 0.36, 0.48]


def test_pattern_turns_with_the_base_yaw():
    pts = sample_points(PATTERN, np.zeros((1, 2)), np.array(np.pi / 2))
    np.testing.assert_allclose(pts[0, 0], [0.0, 0.08], atol=1e-12)  # first sample: base +x -> world +y


def test_a_025_m_step_in_front_of_a_foot():
    """stairs_up at full difficulty: a pit of 2 m with 0.25 m risers every 0.3 m outward."""
    t = generate("stairs_up", 1.0)
    foot = np.array([[0.9, 0.2, 0.0]])  # on the pit floor, 0.1 m before the first riser at x = 1.0
    for yaw in (0.0, 0.4):
        rel, unknown = foot_scan(t.height_at, PATTERN, foot, np.array(yaw))
        xy = sample_points(PATTERN, foot[:, :2], np.array(yaw))[0]
        cheb = np.abs(xy).max(-1)
        ring = np.where(cheb < 1.0, 0, np.floor((cheb - 1.0) / 0.3) + 1)
        np.testing.assert_allclose(rel[0], 0.25 * ring, atol=1e-12)
        assert unknown == 0.0
    assert {0.0, 0.25, 0.5} <= set(np.round(rel[0], 6))  # the pattern really straddles the risers


def test_a_24_degree_slope():
    t = generate("slope_down", 1.0, params=TerrainParams(rugged_amplitude=0.0))
    x0 = 2.0  # on the +x face, which descends outward
    foot = np.array([[x0, 0.0, t.height_at(np.array([x0, 0.0]))]])
    rel, _ = foot_scan(t.height_at, PATTERN, foot, np.array(0.0))
    dx = PATTERN.offsets[:, 0]
    np.testing.assert_allclose(rel[0], -np.tan(np.deg2rad(24.0)) * dx, atol=1e-9)


def test_unknown_cells_are_filled_and_counted():
    h = np.zeros((100, 100), np.float32)
    h[50:, :] = np.nan  # everything at x >= 0 unknown
    grid = GridMap(h, np.zeros(2), 0.04)
    rel, unknown = foot_scan(grid.height_at, PATTERN, np.array([[-0.01, 0.0, 0.1]]), np.array(0.0))
    assert np.isfinite(rel).all()
    right = sample_points(PATTERN, np.array([[-0.01, 0.0]]), np.array(0.0))[0, :, 0] >= 0
    np.testing.assert_allclose(rel[0][right], UNKNOWN_FILL)
    np.testing.assert_allclose(rel[0][~right], -0.1, atol=1e-7)
    assert unknown == pytest.approx(right.mean())


def test_grid_map_layout_is_the_bridge_layout():
    spec = ElevationMapSpec(2.0, 0.04)
    centre = np.array([0.37, -1.21])
    h = np.random.default_rng(0).normal(size=(spec.cells, spec.cells)).astype(np.float32)
    np.testing.assert_array_equal(GridMap(h, centre, spec.resolution).height_at(spec.cell_centres(centre)), h)


def test_yaw_from_quaternion():
    yaw = 0.7
    assert yaw_from_quat_wxyz(np.array([np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)])) == pytest.approx(yaw)


def test_sparse_cone_bins_nearest_and_fills_empty():
    cone = SparseCone()
    assert cone.size == 288
    d = cone.directions
    k = 100
    pts = np.stack([d[k] * 3.0, d[k] * 5.0, d[k + 1] * 50.0, d[k + 2] * 0.1])  # near, far, beyond, too close
    out = cone.reduce(pts)
    assert out[k] == pytest.approx(3.0, abs=1e-5)
    assert out[k + 1] == cone.max_range and out[k + 2] == cone.max_range
    assert np.count_nonzero(out < cone.max_range) == 1 and out.dtype == np.float32
    np.testing.assert_allclose(cone.reduce(d * 2.0), 2.0, atol=1e-5)  # its rays' returns fill every bin
    assert (cone.reduce(np.zeros((0, 3))) == cone.max_range).all()


def test_each_bin_reads_one_ray_of_the_lidar():
    """The lowest VLP-16 ring inside each 4-degree elevation bin, at the ring azimuth of the bin's
    centre; a return on any other ray of the cloud (the ring above, a neighbouring azimuth) is
    not the bin's, so a cloud and training's cast of the bins' rays give the same ranges."""
    from anymal_prior_sim.sensors import LidarPattern

    cone, vlp = SparseCone(), LidarPattern()
    el = np.rad2deg(np.arcsin(cone.directions[:, 2])).reshape(cone.num_azimuth, cone.num_elevation)
    np.testing.assert_allclose(el[0], [-15, -11, -7, -3, 1, 5, 9, 13], atol=1e-9)
    az = np.rad2deg(np.arctan2(cone.directions[:, 1], cone.directions[:, 0])).reshape(cone.num_azimuth, cone.num_elevation)
    np.testing.assert_allclose(az[:, 0], -175.0 + 10.0 * np.arange(36), atol=1e-9)
    cloud = vlp.directions * 4.0
    np.testing.assert_allclose(cone.reduce(cloud), 4.0, atol=1e-5)  # a full cloud: every bin reads its ray
    others = np.delete(np.arange(vlp.num_rays), cone.ray_index)
    assert (cone.reduce(vlp.directions[others] * 4.0) == cone.max_range).all()  # no bin reads another ray
    near = cloud.copy()
    near[cone.ray_index[0] + 1] = vlp.directions[cone.ray_index[0] + 1] * 1.0  # the ring above bin 0's ray, nearer
    assert cone.reduce(near)[0] == pytest.approx(4.0, abs=1e-5)
    with pytest.raises(ValueError, match="holds no ring"):
        SparseCone(elevation_min_deg=-40.0, elevation_max_deg=-20.0, num_elevation=2)


def test_map_from_simulated_lidar_converges_to_generator_heights():
    sim = Simulator(SimConfig(terrain="boxes", difficulty=1.0, seed=3))
    builder = MapBuilder(MapBuilderConfig(size=8.0, resolution=0.04))
    for x in np.linspace(0.0, 2.5, 6):  # the robot moving along x, one scan at each place
        sim.reset(xy=(x, 0.3))
        sim.step_control()
        pts, _ = sim.lidar_scan()
        base = sim.base_state()
        rot = R.quat_wxyz_to_matrix(base.quat_wxyz)
        world = base.position + (R.LIDAR_IN_BASE + pts.astype(np.float64)) @ rot.T
        builder.update(world, base.position, sim.time)
    grid = builder.grid()
    n = builder.n
    off = (np.arange(n) - n / 2 + 0.5) * 0.04
    gx, gy = np.meshgrid(grid.centre[0] + off, grid.centre[1] + off, indexing="ij")
    sub = (-0.018, 0.0, 0.018)  # 3 x 3 samples inside each cell
    truth = np.stack([sim.terrain.height_at(np.stack([gx + a, gy + c], -1)) for a in sub for c in sub])
    seen = np.isfinite(grid.heights)
    h = grid.heights[seen]
    err = np.abs(h - truth[4][seen])
    assert seen.mean() > 0.1  # a VLP-16 sees no ground nearer than ~2.2 m: only a band gets mapped
    assert np.median(err) < 0.005 and (err < 0.01).mean() > 0.8
    # cells on a box edge may hold any height the cell spans; wall hits at grazing angles make the rest
    within = (h >= truth.min(0)[seen] - 1e-3) & (h <= truth.max(0)[seen] + 1e-3)
    assert within.mean() > 0.88
    assert truth[4][seen].max() > 0.1  # the boxes were really in view


def test_map_builder_scrolls_with_the_robot_and_decays():
    b = MapBuilder(MapBuilderConfig(size=1.0, resolution=0.1, decay_s=1.0))
    b.update(np.array([[0.05, 0.05, 0.3]]), np.array([0.0, 0.0, 0.5]), stamp=0.0)
    assert np.nansum(b.heights) == pytest.approx(0.3)
    b.update(np.zeros((0, 3)), np.array([0.2, 0.0, 0.5]), stamp=0.5)  # two cells to +x
    assert b.grid().height_at(np.array([0.05, 0.05])) == pytest.approx(0.3)  # same place in the world
    b.update(np.zeros((0, 3)), np.array([0.2, 0.0, 0.5]), stamp=2.0)
    assert np.isnan(b.heights).all()  # not seen for longer than decay_s


def test_noise_models_perturb_without_nan():
    rng = np.random.default_rng(0)
    noise = ExteroNoise(512, 4, ExteroNoiseConfig(missing_prob=0.5), rng)
    clean = np.zeros((512, 4, 52))
    noisy = noise.foot_scans(clean)
    assert np.isfinite(noisy).all() and noisy.shape == clean.shape
    assert 0.02 < noisy.std() < 0.1
    offset_before = noise.offset.copy()
    noise.reset(np.arange(10))
    assert not np.allclose(offset_before[:10], noise.offset[:10]) and np.allclose(offset_before[10:], noise.offset[10:])
    r = noise.sparse_ranges(np.full((512, 288), 5.0), 10.0)
    assert 0.03 < np.std(r[r < 10.0]) < 0.08 and 0.01 < (r == 10.0).mean() < 0.04
