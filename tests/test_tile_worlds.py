"""Tile worlds: each robot steps in a world of its own tile of the course, senses that world, and
the terrain curriculum moves robots between the levels of their terrain type."""

import mujoco
import mujoco.batch
import numpy as np
import pytest

from anymal_prior_policy.foot_scan import RingPattern, foot_scan
from anymal_prior_policy.sparse_lidar import SparseCone
from anymal_prior_sim import robot as R
from anymal_prior_sim.mjcf import build_model, build_models_alike
from anymal_prior_sim.raycast import TerrainRaycaster
from anymal_prior_sim.terrain import TerrainParams, generate
from anymal_prior_training.envs.backend import TileWorldBackend
from anymal_prior_training.envs.tile_worlds import Curriculum, CurriculumOutcome, TileWorlds, next_levels


@pytest.fixture(scope="module")
def mixed():
    terrain = generate("mixed", 0.75, 3)
    return terrain, TileWorlds(terrain, R.Timing(), R.Actuation(), threads=1)


def test_a_crop_is_the_course_on_its_tile_and_flat_ground_beyond(mixed):
    terrain, _ = mixed
    rng = np.random.default_rng(0)
    for i, t in enumerate(terrain.tiles):
        crop = terrain.crop(i)
        x0, x1, y0, y1 = t.bounds
        inside = np.stack([rng.uniform(x0, x1, 500), rng.uniform(y0, y1, 500)], -1)
        np.testing.assert_allclose(crop.height_at(inside), terrain.height_at(inside), atol=1e-12)  # the raster, rounding aside
        outside = inside + np.array([t.size, 0.0])
        np.testing.assert_array_equal(crop.height_at(outside), 0.0)
        assert crop.tiles == [t]


def test_models_alike_share_one_mjdata_layout(mixed):
    terrain, worlds = mixed
    assert len({(m.ngeom, m.nbvh) for m in worlds.models}) == 1
    batch = mujoco.batch.Batch(worlds.models[0], len(worlds.models), nthread=1)
    batch.set_models(worlds.models)  # raises unless every model gives MjData the same layout
    with pytest.raises(ValueError, match="heightfields of sizes"):
        build_models_alike([generate("slope_up", 0.5, 0), generate("curriculum", 0.5, 0)])


def test_tile_worlds_sense_what_the_course_shows_on_the_tile(mixed):
    """Foot scans: the course's heights on the robot's tile, 0 beyond it. Sparse cone: the shared
    ray scene gives what the tile's own world gives, and the course's ranges for every bin whose
    course hit lies on the robot's tile."""
    terrain, worlds = mixed
    rng = np.random.default_rng(1)
    n = len(terrain.tiles)
    tile = np.arange(n)
    centres = np.array([t.center for t in terrain.tiles])
    xy = centres + rng.uniform(-3.0, 3.0, (n, 2))
    yaw = rng.uniform(-np.pi, np.pi, n)
    feet = np.concatenate([xy[:, None] + rng.uniform(-0.4, 0.4, (n, 4, 2)), np.full((n, 4, 1), 0.3)], -1)
    rings = RingPattern()
    scan, _ = foot_scan(lambda p: worlds.height_at(p, tile), rings, feet, yaw)
    for i in range(n):
        crop_scan, _ = foot_scan(terrain.crop(i).height_at, rings, feet[i], yaw[i])
        np.testing.assert_allclose(scan[i], crop_scan, atol=1e-12)
    cone = SparseCone()
    rot = np.stack([np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]]) for a in yaw])
    origin = np.concatenate([xy, (terrain.height_at(xy) + 0.75)[:, None]], -1)
    shared = cone.cast_batch(worlds.caster, worlds.ray_origins(origin, tile), rot)
    course = cone.cast_batch(TerrainRaycaster(build_model(terrain), threads=1), origin, rot)
    compared = 0
    hits = origin[:, None] + shared[..., None] * (cone.directions @ np.swapaxes(rot, -1, -2))  # [n, bins, 3]
    for i in range(n):
        alone = cone.cast_batch(TerrainRaycaster(worlds.models[i], threads=1), origin[i:i + 1], rot[i:i + 1])[0]
        np.testing.assert_allclose(shared[i], alone, atol=2e-4)
        x0, x1, y0, y1 = terrain.tiles[i].bounds
        on_tile = (hits[i, :, 0] > x0 + 0.05) & (hits[i, :, 0] < x1 - 0.05) & (hits[i, :, 1] > y0 + 0.05) & (hits[i, :, 1] < y1 - 0.05)
        on_tile &= shared[i] < cone.max_range
        np.testing.assert_allclose(shared[i][on_tile], course[i][on_tile], atol=2e-4)
        compared += on_tile.sum()
    assert compared > 100  # the cone's lowest rings land 3-7 m out: about a third of the hits are on the tile


def test_the_backend_steps_each_robot_in_its_own_world(mixed):
    """A robot dropped over a tall obstacle's spot lands on it in the obstacle tile's world and on
    the ground in the flat tile's world, in one batch."""
    terrain, worlds = mixed
    k = [t.name for t in terrain.tiles].index("obstacles")
    flat = [t.name for t in terrain.tiles].index("flat")
    crop = terrain.crop(k)
    cells = np.argwhere(crop.cells > 0.9)
    spot = crop.origin + (cells[len(cells) // 2] + 0.5) * crop.resolution
    top = float(crop.height_at(spot))
    backend = TileWorldBackend(worlds.models, np.array([k, flat]), nthread=1)
    qpos = np.zeros((2, backend.model.nq))
    qpos[:, :2] = spot
    qpos[:, 2] = top + 0.7
    qpos[:, 3] = 1.0
    qpos[:, backend.qadr] = R.DEFAULT_Q
    backend.set_state(np.arange(2), qpos, np.zeros((2, backend.model.nv)))
    for _ in range(100):
        backend.step(np.tile(R.DEFAULT_Q, (2, 1)), 4)
    z = backend.read()["qpos"][:, 2]
    assert z[0] > top and z[1] < 0.8 < top - 0.5, z  # on (or over the edge of) the obstacle; on the ground
    backend.assign(np.array([1]), np.array([k]))
    assert backend.world_of.tolist() == [k, k]


def test_levels_move_up_on_success_down_on_failure():
    rng = np.random.default_rng(0)
    level = np.array([0, 2, 2, 2, 2, 4, 0])
    outcome = CurriculumOutcome(fell=np.array([False, False, True, False, False, False, True]),
                                goals=np.array([2, 2, 2, 2, 0, 2, 1]),
                                reached=np.array([2, 2, 2, 0, 0, 1, 0]))
    new = next_levels(level, outcome, top=4, rng=rng)
    assert new[:5].tolist() == [1, 3, 1, 1, 2]  # up, up, fell, reached none, no goal ended: stays
    assert new[5] == 4 and new[6] == 0          # half reached: stays; fell at the bottom: stays
    solved = [next_levels(np.array([4]), CurriculumOutcome(np.array([False]), np.array([2]), np.array([2])), 4, rng)[0]
              for _ in range(200)]
    assert set(solved) == {0, 1, 2, 3, 4}       # solving the top level sends a robot to a random level


def test_the_curriculum_lays_types_out_as_columns_of_levels():
    terrain = generate("curriculum", 0.5, 0)
    cur = Curriculum(terrain.tiles, 16, start_level=1, rng=np.random.default_rng(0))
    assert cur.num_levels == 5 and len(cur.types) == 8 and set(cur.level) <= {0, 1}
    for i in range(16):
        t = terrain.tiles[cur.world(np.array([i]))[0]]
        assert t.name == cur.types[cur.type_of[i]] and t.difficulty == [0.0, 0.25, 0.5, 0.75, 1.0][cur.level[i]]
    cur.level[:] = 4
    assert cur.mean_levels()["stairs_up"] == 4.0


def test_free_robots_take_a_random_level_each_episode_outside_the_game():
    from anymal_prior_training.envs.tile_worlds import free_robots

    terrain = generate("curriculum", 0.5, 0)
    cur = Curriculum(terrain.tiles, 64, start_level=0, rng=np.random.default_rng(0), random_share=0.25)
    for k in range(len(cur.types)):  # 8 robots a type: 2 free, 6 in the game
        assert cur.free[cur.type_of == k].sum() == 2
    game, free = np.flatnonzero(~cur.free), np.flatnonzero(cur.free)
    assert set(cur.level[game]) == {0}
    seen = set()
    for _ in range(40):  # every episode a free robot fails, yet its level is drawn from all five
        ids = np.arange(64)
        cur.update(ids, CurriculumOutcome(np.ones(64, bool), np.full(64, 2), np.zeros(64, np.int64)))
        seen |= set(cur.level[free].tolist())
        assert set(cur.level[game]) == {0}  # the game's robots fell: they stay at the bottom
    assert seen == {0, 1, 2, 3, 4}
    cur.update(game, CurriculumOutcome(np.zeros(len(game), bool), np.full(len(game), 2), np.full(len(game), 2)))
    assert set(cur.level[game]) == {1} and cur.mean_levels()["boxes"] == 1.0  # the mean is the game's alone
    assert all(len(v) == 6 for v in cur.state()["levels"].values())  # a checkpoint saves the game's levels
    back = Curriculum(terrain.tiles, 64, start_level=0, rng=np.random.default_rng(1), random_share=0.25)
    back.restore(cur.state())
    assert set(back.level[~back.free]) == {1}
    assert free_robots(np.zeros(3, np.int64), 0.9).sum() == 2  # one robot of a type stays in the game
    assert not free_robots(np.arange(8) % 8, 0.25).any()       # 1 robot a type: round(0.25) = 0 free
    with pytest.raises(ValueError, match="curriculum_random_share"):
        free_robots(np.zeros(3, np.int64), 1.0)


def test_robots_per_type_follows_shares_and_interleaves():
    from anymal_prior_training.envs.tile_worlds import robots_per_type

    types = ["flat", "stairs_up", "boxes"]
    even = robots_per_type(types, 7, None)
    assert list(even) == [0, 1, 2, 0, 1, 2, 0]
    split = robots_per_type(types, 10, {"flat": 1.0, "stairs_up": 3.0})
    assert np.bincount(split, minlength=3).tolist() == [3, 7, 0]  # boxes left out: none
    assert set(split[:3]) == {0, 1}                                # the first robots cover both types
    assert list(robots_per_type(types, 3, {"flat": 1.0, "obstacles": 5.0})) == [0, 0, 0]  # not on this course
    with pytest.raises(ValueError, match="terrain_shares"):
        robots_per_type(types, 10, {"stairs": 1.0})
    with pytest.raises(ValueError, match="terrain_shares"):
        robots_per_type(types, 10, {"flat": -1.0})
    with pytest.raises(ValueError, match="no share > 0"):
        robots_per_type(types, 10, {"obstacles": 1.0})


def test_a_curriculum_state_restores_levels_by_type():
    terrain = generate("curriculum", 0.5, 0)
    cur = Curriculum(terrain.tiles, 16, start_level=1, rng=np.random.default_rng(0))
    cur.level[:] = np.arange(16) % 5
    state = cur.state()
    same = Curriculum(terrain.tiles, 16, start_level=0, rng=np.random.default_rng(1))
    assert same.restore(state) == cur.types and same.level.tolist() == cur.level.tolist()  # counts match: in order
    more = Curriculum(terrain.tiles, 40, start_level=0, rng=np.random.default_rng(2))
    more.restore(state)
    for k, name in enumerate(cur.types):  # other counts: drawn from that type's saved levels
        assert set(more.level[more.type_of == k]) <= set(state["levels"][name])
    finer = Curriculum(generate("curriculum", 0.5, 0, TerrainParams(curriculum_levels=9)).tiles, 16, 0, np.random.default_rng(3))
    finer.restore(state)
    assert finer.level.tolist() == (2 * cur.level).tolist()  # 5 levels -> 9: the same difficulty
    partial = {"num_levels": 5, "levels": {"stairs_up": [4, 4]}}
    assert same.restore(partial) == ["stairs_up"] and set(same.level[same.type_of == cur.types.index("stairs_up")]) == {4}
    with pytest.raises(ValueError, match="levels of 'boxes' must lie in 0..4"):
        same.restore({"num_levels": 5, "levels": {"boxes": [7]}})
    with pytest.raises(ValueError, match="curriculum state"):
        same.restore({"levels": [1, 2]})
