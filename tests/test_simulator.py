"""The ROS-free simulator: standing, LiDAR geometry, elevation map, contacts."""

import numpy as np
import pytest

from anymal_prior_sim import robot as R
from anymal_prior_sim.sensors import ElevationMapSpec
from anymal_prior_sim.simulator import SimConfig, Simulator


@pytest.fixture(scope="module")
def standing():
    sim = Simulator(SimConfig(terrain="flat"))
    heights = []
    for _ in range(250):  # 5 s
        sim.step_control()
        heights.append(sim.base_state().position[2])
    return sim, np.array(heights)


def test_stands_at_plausible_height_under_default_targets(standing):
    sim, z = standing
    assert sim.time == pytest.approx(5.0)
    assert 0.38 < z[-50:].min() and z[-50:].max() < 0.62
    assert np.ptp(z[-50:]) < 0.005  # settled, not sinking or bouncing
    rot = R.quat_wxyz_to_matrix(sim.base_state().quat_wxyz)
    assert rot[2, 2] > 0.99  # upright


def test_feet_carry_the_weight(standing):
    sim, _ = standing
    contact, force = sim.foot_contacts()
    assert contact.all()
    assert force.sum() == pytest.approx(51.6 * 9.81, rel=0.02)


def test_lidar_on_flat_ground_matches_mount_geometry(standing):
    sim, _ = standing
    pts, rings = sim.lidar_scan()
    base = sim.base_state()
    rot = R.quat_wxyz_to_matrix(base.quat_wxyz)
    world = base.position + (R.LIDAR_IN_BASE + pts.astype(np.float64)) @ rot.T
    np.testing.assert_allclose(world[:, 2], 0.0, atol=2e-4)  # every return is on the ground, none on the robot
    p = sim.config.lidar
    down = np.flatnonzero(p.elevations < 0)
    assert set(rings.tolist()) == set(down.tolist())
    assert len(pts) == len(down) * len(p.azimuths)  # every downward ray returns
    # range of each ring = mount height / sin(-elevation) (the base is level to < 0.5 deg)
    h = sim.data.site("lidar").xpos[2]
    rng = np.linalg.norm(pts, axis=1)
    for ring in down:
        expect = h / np.sin(-p.elevations[ring])
        np.testing.assert_allclose(rng[rings == ring], expect, rtol=0.02)


def test_elevation_map_equals_generator_heights():
    sim = Simulator(SimConfig(terrain="stairs_down", difficulty=0.8, seed=2,
                              elevation=ElevationMapSpec(size=4.0, resolution=0.04)))
    sim.reset(xy=(1.7, -0.4))
    centre, h = sim.elevation_map()
    spec = sim.config.elevation
    assert h.shape == (100, 100)
    np.testing.assert_allclose(centre, [1.7, -0.4], atol=1e-9)
    np.testing.assert_array_equal(h, sim.terrain.height_at(spec.cell_centres(centre)).astype(np.float32))
    assert np.unique(np.round(h, 3)).size > 3  # the map actually covers several steps


def test_elevation_noise_is_configurable():
    sim = Simulator(SimConfig(terrain="flat", elevation_noise_std=0.05))
    _, h = sim.elevation_map()
    assert 0.045 < h.std() < 0.055 and abs(h.mean()) < 0.005


def test_set_terrain_rebuilds_and_respawns_on_top():
    sim = Simulator(SimConfig(terrain="flat"))
    sim.set_terrain("stairs_down", 1.0, 0)
    z = sim.base_state().position[2]
    top = sim.terrain.height_at(np.array(sim.terrain.spawn))
    assert top == pytest.approx(8 * 0.25)
    assert z == pytest.approx(top + R.DEFAULT_BASE_HEIGHT + R.SPAWN_CLEARANCE, abs=0.01)
    with pytest.raises(ValueError):
        sim.set_terrain("moon", 0.5, 0)
    assert sim.terrain.name == "stairs_down"  # a refused request changes nothing


def test_headless_render_shows_the_robot(tmp_path):
    from anymal_prior_sim.render import SceneRenderer, save_png

    sim = Simulator(SimConfig(terrain="stairs_up", difficulty=0.5))
    r = SceneRenderer(sim.model, 160, 120)
    img = r.frame(sim.data)
    r.close()
    assert img.shape == (120, 160, 3) and img.std() > 10  # not a blank frame
    save_png(tmp_path / "x.png", img)
    assert (tmp_path / "x.png").read_bytes()[:4] == b"\x89PNG"
