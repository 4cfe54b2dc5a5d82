"""The teacher's training worlds: each tile of a course as a world of its own, and the terrain
curriculum over their levels.

A robot can reach only its own tile (its goals lie on it), yet in one model of the whole course it
pays for every geom of all 40 tiles in every contact pass: 64 robots stepped 3.4x faster on tile
worlds than on the course (``tests/benchmarks/bench_highlevel_env.py --worlds both``). Each world is
``Terrain.crop`` of the course, in the course's own frame: the same raster on the tile, flat
ground (height 0) beyond it. Everything a robot senses comes from its world: heights for the foot
scans and the fall test from ``height_at`` (the course's raster, 0 off the robot's tile, which is
the crop's), and the sparse cone from one Embree scene holding every world moved apart by
``shift`` (no ray of the 10 m cone reaches from one world into another).

The curriculum follows legged_gym's game: each terrain type is a column of levels (the course's
difficulties, easiest first); a robot keeps its type, starts on a low level, moves up after an
episode in which it reached every goal it was given, down after a fall or an episode in which it
reached none, and a robot that solves the top level goes to a random level. A share of each type's
robots (``random_share``) can stand outside the game: each of their episodes is on a level drawn
afresh from all levels, so some samples always come from the hard levels the evaluation is on, which
the game's robots rarely reach.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from anymal_prior_sim import robot as R
from anymal_prior_sim.mjcf import build_model, build_models_alike
from anymal_prior_sim.params import ConfigError
from anymal_prior_sim.raycast import TerrainRaycaster
from anymal_prior_sim.terrain import TILE_TYPES, Terrain

WORLD_SPACING = 50.0  # [m] between worlds in the shared ray scene: > a tile, the cone's 10 m and a margin


class TileWorlds:
    """The worlds robots step in, by the tile they are on: one world per tile (``separate``: models
    of one MjData layout, their shared ray scene) or the whole course as one world (what the
    benchmark compares against). Methods take each robot's tile index."""

    def __init__(self, terrain: Terrain, timing: R.Timing, actuation: R.Actuation, threads: int = 0,
                 separate: bool = True):
        self.terrain = terrain
        self.tiles = terrain.tiles
        k = len(self.tiles)
        self.tile_bounds = np.array([t.bounds for t in self.tiles])  # [K, (x0, x1, y0, y1)]
        if separate:
            self.models: list[mujoco.MjModel] = build_models_alike([terrain.crop(i) for i in range(k)], timing, actuation)
            self.world_of_tile = np.arange(k)
            cols = int(np.ceil(np.sqrt(k)))
            place = WORLD_SPACING * np.stack([np.arange(k) % cols, np.arange(k) // cols], -1)
            self.shift = np.zeros((k, 3))
            self.shift[:, :2] = place - np.array([t.center for t in self.tiles])
            self.height_bounds = self.tile_bounds
        else:
            self.models = [build_model(terrain, timing, actuation)]
            self.world_of_tile, self.shift = np.zeros(k, dtype=np.int64), np.zeros((1, 3))
            self.height_bounds = np.tile(np.array([[-np.inf, np.inf, -np.inf, np.inf]]), (k, 1))
        self.caster = TerrainRaycaster(self.models, threads=threads, shifts=self.shift)

    def height_at(self, xy: np.ndarray, tile: np.ndarray) -> np.ndarray:
        """Heights at points [N, ..., 2] of robots on tiles [N], in their worlds: on a tile's own
        world the course's raster on that tile, 0 beyond it."""
        b = self.height_bounds[tile].reshape(len(tile), *([1] * (xy.ndim - 2)), 4)
        x, y = xy[..., 0], xy[..., 1]
        inside = (x >= b[..., 0]) & (x < b[..., 1]) & (y >= b[..., 2]) & (y < b[..., 3])
        return np.where(inside, self.terrain.height_at(xy), 0.0)

    def ray_origins(self, origins: np.ndarray, tile: np.ndarray) -> np.ndarray:
        """Ray origins [N, 3] of robots on tiles [N] in the shared ray scene (``caster``)."""
        return origins + self.shift[self.world_of_tile[tile]]


@dataclass(frozen=True)
class CurriculumOutcome:
    """One episode per robot, at its end: what moves its level."""

    fell: np.ndarray        # [k] bool
    goals: np.ndarray       # [k] goals whose interval ended in the episode
    reached: np.ndarray     # [k] of those, reached


class Curriculum:
    """Terrain types as columns of levels over ``TileWorlds``' tiles (``Tile.name`` and difficulty)."""

    def __init__(self, tiles, num_envs: int, start_level: int, rng: np.random.Generator,
                 shares: dict[str, float] | None = None, random_share: float = 0.0):
        self.types = sorted({t.name for t in tiles}, key=[t.name for t in tiles].index)
        self.columns = [sorted((i for i, t in enumerate(tiles) if t.name == name), key=lambda i: tiles[i].difficulty)
                        for name in self.types]
        if len({len(c) for c in self.columns}) != 1:
            raise ValueError("curriculum: every terrain type needs the same number of levels")
        self.num_levels = len(self.columns[0])
        self.type_of = robots_per_type(self.types, num_envs, shares)  # a robot keeps its terrain type
        self.level = rng.integers(0, min(start_level, self.num_levels - 1) + 1, num_envs)
        self.rng = rng
        self.free = free_robots(self.type_of, random_share)  # robots outside the game: a random level each episode
        self.level[self.free] = rng.integers(0, self.num_levels, int(self.free.sum()))

    @property
    def top(self) -> int:
        return self.num_levels - 1

    def in_game(self, k: int) -> np.ndarray:
        """[N] bool: the robots of type ``k`` whose levels the game moves (not ``free``)."""
        return (self.type_of == k) & ~self.free

    def world(self, ids: np.ndarray) -> np.ndarray:
        """The tile of each robot's type and level."""
        grid = np.array(self.columns)  # [types, levels] -> tile index
        return grid[self.type_of[ids], self.level[ids]]

    def update(self, ids: np.ndarray, outcome: CurriculumOutcome) -> None:
        self.level[ids] = next_levels(self.level[ids], outcome, self.top, self.rng)
        free = ids[self.free[ids]]
        self.level[free] = self.rng.integers(0, self.num_levels, len(free))

    def state(self) -> dict:
        """The game's levels by terrain type, for a checkpoint: a resumed run goes on where this one
        stood instead of climbing from levels 0..start_level again (10-15 minutes of a run here)."""
        return {"num_levels": self.num_levels,
                "levels": {name: self.level[self.in_game(k)].tolist() for k, name in enumerate(self.types)}}

    def restore(self, state: dict) -> list[str]:
        """Levels from ``state()`` of an earlier run: each robot of a type takes a saved level of that
        type (the same ones in order when the counts match, else drawn from them), rescaled when the
        number of levels differs; types the state lacks keep their start levels. Returns the types
        restored. A malformed state is a ValueError naming what is wrong."""
        if not isinstance(state, dict) or not isinstance(state.get("levels"), dict) \
                or not isinstance(state.get("num_levels"), int) or state["num_levels"] < 1:
            raise ValueError(f"curriculum state: expected {{'num_levels': int >= 1, 'levels': {{type: [int]}}}}, got {state!r:.200}")
        old_top, restored = state["num_levels"] - 1, []
        for k, name in enumerate(self.types):
            saved = np.asarray(state["levels"].get(name, []), dtype=np.float64)
            if saved.size == 0:
                continue
            if saved.ndim != 1 or not np.isfinite(saved).all() or saved.min() < 0 or saved.max() > old_top:
                raise ValueError(f"curriculum state: levels of {name!r} must lie in 0..{old_top}, got {saved.tolist()!r:.200}")
            ids = np.flatnonzero(self.in_game(k))
            if len(ids) == 0:
                continue
            picked = saved if len(saved) == len(ids) else self.rng.choice(saved, len(ids))
            scaled = picked * (self.top / old_top) if old_top > 0 else np.zeros(len(ids))
            self.level[ids] = np.clip(np.rint(scaled), 0, self.top).astype(np.int64)
            restored.append(name)
        return restored

    def mean_levels(self) -> dict[str, float]:
        """The game's mean level by type (the free robots' levels are drawn, not earned)."""
        return {name: float(self.level[self.in_game(k)].mean()) for k, name in enumerate(self.types)
                if self.in_game(k).any()}


def free_robots(type_of: np.ndarray, share: float) -> np.ndarray:
    """Which robots [N] bool stand outside the game: ``round(share x n)`` of each type's n robots,
    at least one left in the game where a type has any, spread over the type's robots."""
    if not 0.0 <= share < 1.0:
        raise ConfigError(f"env.curriculum_random_share: expected a share in [0, 1), got {share!r}")
    free = np.zeros(len(type_of), dtype=bool)
    for k in np.unique(type_of):
        ids = np.flatnonzero(type_of == k)
        m = min(int(round(share * len(ids))), len(ids) - 1)
        if m > 0:
            free[ids[np.linspace(0, len(ids) - 1, m).round().astype(np.int64)]] = True
    return free


def robots_per_type(types: list[str], num_envs: int, shares: dict[str, float] | None) -> np.ndarray:
    """The terrain type index of each robot: robots split in proportion to ``shares`` (relative, by
    type name; a type of this course left out gets none, a type the course lacks is ignored), as
    legged_gym's and Isaac Lab's terrain proportions spend robots where the terrain is hard. No
    shares: an equal split, type after type."""
    if not shares:
        return np.arange(num_envs) % len(types)
    unknown = sorted(set(shares) - set(TILE_TYPES))
    if unknown or any(not isinstance(v, (int, float)) or isinstance(v, bool) or v < 0 for v in shares.values()):
        raise ConfigError(f"env.terrain_shares: expected a mapping of terrain types {list(TILE_TYPES)} to shares >= 0, "
                          f"got {shares!r}")
    w = np.array([float(shares.get(t, 0.0)) for t in types])
    if w.sum() <= 0:
        raise ConfigError(f"env.terrain_shares: no share > 0 for a terrain type of this course {types}, got {shares!r}")
    exact = w / w.sum() * num_envs
    count = np.floor(exact).astype(np.int64)
    count[np.argsort(count - exact)[: num_envs - count.sum()]] += 1  # largest remainders
    # interleaved, so that the first robots of any number cover every type with a share
    order = np.argsort(np.concatenate([(np.arange(c) + 0.5) / c for c in count if c]), kind="stable")
    return np.concatenate([np.full(c, k) for k, c in enumerate(count) if c])[order]


def next_levels(level: np.ndarray, outcome: CurriculumOutcome, top: int, rng: np.random.Generator) -> np.ndarray:
    """Up a level after an episode that reached every goal it was given (at least one), down after a
    fall or an episode that reached none; a robot that solved the top level goes to a random level."""
    up = ~outcome.fell & (outcome.goals > 0) & (outcome.reached >= outcome.goals)
    down = outcome.fell | ((outcome.goals > 0) & (outcome.reached == 0))
    out = np.clip(level + up.astype(np.int64) - down.astype(np.int64), 0, top)
    solved = up & (level >= top)
    out[solved] = rng.integers(0, top + 1, int(solved.sum()))
    return out
