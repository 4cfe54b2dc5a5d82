"""Terrain generator: determinism, the paper's extremes, and exact height queries (vs MuJoCo rays)."""

import mujoco
import numpy as np
import pytest

from anymal_prior_sim import mjcf
from anymal_prior_sim.mjcf import build_model
from anymal_prior_sim.terrain import TERRAIN_NAMES, TILE_TYPES, TerrainParams, generate


def test_same_seed_same_terrain_other_seed_differs():
    a, b, c = generate("boxes_obstacles", 0.7, 5), generate("boxes_obstacles", 0.7, 5), generate("boxes_obstacles", 0.7, 6)
    np.testing.assert_array_equal(a.cells, b.cells)
    assert not np.array_equal(a.cells, c.cells)


@pytest.mark.parametrize("name", ["stairs_up", "stairs_down"])
def test_stairs_reach_025_m_steps_at_full_difficulty(name):
    t = generate(name, 1.0)
    row = t.cells[:, t.shape[1] // 2]
    steps = np.abs(np.diff(row))
    assert np.isclose(steps.max(), 0.25) and np.all((steps == 0) | np.isclose(steps, 0.25))
    assert np.isclose(np.abs(np.diff(generate(name, 0.0).cells[:, 50])).max(), 0.05)


@pytest.mark.parametrize("name, sign", [("slope_up", 1), ("slope_down", -1)])
def test_slopes_are_24_degrees_with_a_rugged_surface(name, sign):
    p = TerrainParams()
    t = generate(name, 1.0)
    n = t.verts.shape[0]
    mid = t.verts[:, n // 2]
    k0 = n // 2 + round(p.platform / 2 / p.resolution)
    k1 = k0 + round(p.slope_run / p.resolution)
    fit = np.polyfit(np.arange(k0, k1 + 1) * p.resolution, mid[k0 : k1 + 1], 1)[0]
    assert abs(np.degrees(np.arctan(sign * fit)) - 24.0) < 0.5
    rough = t.verts[n // 2 - 5 : n // 2 + 5, n // 2 - 5 : n // 2 + 5]  # the flat platform
    assert 0.005 < rough.std() < p.rugged_amplitude


def test_obstacles_are_high_and_leave_the_spawn_clear():
    t = generate("obstacles", 1.0, 2)
    assert t.cells.max() >= 1.0
    assert np.count_nonzero(t.cells >= 1.0) > 0
    centre = t.height_at(np.array([[x, y] for x in np.linspace(-1, 1, 9) for y in np.linspace(-1, 1, 9)]))
    assert np.all(centre == 0)


def test_courses_lay_out_every_type():
    mixed = generate("mixed", 0.5)
    assert sorted(t.name for t in mixed.tiles) == sorted(TILE_TYPES)
    cur = generate("curriculum", 0.0)
    assert len(cur.tiles) == len(TILE_TYPES) * TerrainParams().curriculum_levels
    assert {t.difficulty for t in cur.tiles} == {0.0, 0.25, 0.5, 0.75, 1.0}


def test_boxes_rebuild_the_raster():
    t = generate("mixed", 0.8, 1)
    raster = np.zeros_like(t.cells)
    res = t.resolution
    for cx, cy, cz, hx, hy, hz in t.boxes:
        i0, i1 = round((cx - hx - t.origin[0]) / res), round((cx + hx - t.origin[0]) / res)
        j0, j1 = round((cy - hy - t.origin[1]) / res), round((cy + hy - t.origin[1]) / res)
        assert np.all(raster[i0:i1, j0:j1] == 0), "boxes overlap"
        raster[i0:i1, j0:j1] = 2 * hz
    np.testing.assert_allclose(raster, np.where(t.smooth, 0, t.cells), atol=1e-12)


@pytest.mark.parametrize("name", ["stairs_down", "boxes_obstacles", "slope_up", "mixed"])
def test_height_queries_match_vertical_rays(name):
    t = generate(name, 0.9, 4)
    m = build_model(t)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    rng = np.random.default_rng(1)
    x0, x1, y0, y1 = t.extent
    xy = np.stack([rng.uniform(x0 - 1, x1 + 1, 400), rng.uniform(y0 - 1, y1 + 1, 400)], 1)
    h = t.height_at(xy)
    gid = np.zeros(1, np.int32)
    groups = {"ray meshes": mjcf.RAY_GEOMGROUP, "contact geometry": np.array([1, 0, 1, 0, 0, 0], np.uint8)}
    for what, group in groups.items():
        rays = np.array([10.0 - mujoco.mj_ray(m, d, np.array([x, y, 10.0]), np.array([0, 0, -1.0]), group, 1, -1, gid)
                         for x, y in xy])
        np.testing.assert_allclose(rays, h, atol=2e-5, err_msg=what)


def test_height_grid_is_height_at_of_the_same_grid():
    """The elevation map reads height_grid; it must be height_at exactly, on and off the raster and
    on both kinds of cell (steps and the slopes' interpolated cells)."""
    rng = np.random.default_rng(2)
    for name in ("slope_down", "mixed", "boxes_obstacles"):
        t = generate(name, 0.8, 3)
        x0, x1, y0, y1 = t.extent
        for _ in range(3):
            xs = np.sort(rng.uniform(x0 - 1, x1 + 1, 37))
            ys = rng.uniform(y0 - 1, y1 + 1, 23)  # unsorted: the grid need not be monotonic
            gx, gy = np.meshgrid(xs, ys, indexing="ij")
            want = t.height_at(np.stack([gx, gy], -1))
            got = t.height_grid(xs, ys)
            assert got.shape == (37, 23)
            np.testing.assert_array_equal(got, want)
        assert (want != 0).any() and (want == 0).any()  # on the raster and off it
    assert generate("slope_down", 0.8, 3).smooth.all()  # the interpolated cells were among them


@pytest.mark.parametrize("bad, match", [(("hills", 0.5), "unknown terrain"), (("flat", 1.5), r"\[0, 1\]")])
def test_bad_terrain_requests_are_refused(bad, match):
    with pytest.raises(ValueError, match=match):
        generate(*bad)


def test_params_must_fit_the_grid():
    with pytest.raises(ValueError, match="step_width"):
        TerrainParams(step_width=0.33)


def test_every_name_builds():
    for name in TERRAIN_NAMES:
        assert build_model(generate(name, 0.5)).ngeom > 0
