"""Seeded terrains of the paper's evaluation, and fast exact height queries on them.

One raster is the truth for every consumer. Step-like tiles (stairs, boxes, obstacles) are
cell-constant on a grid whose edges all fall on cell boundaries, so a nearest-cell lookup is exact;
in MuJoCo they become merged boxes (rays and contacts against boxes are cheap). Smooth tiles (rugged
slopes) are vertex rasters, a MuJoCo heightfield for contact plus a non-colliding mesh copy for rays
(rays against a heightfield cost ~100x a mesh: see shared/notes/mujoco-measurements.md); the lookup
interpolates on MuJoCo's own triangle split, along the (i, j)-(i+1, j+1) diagonal, so it matches
ray casts exactly. All heights are >= 0 and stand on a ground plane at z = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Callable, Sequence

import numpy as np

TILE_TYPES: tuple[str, ...] = (
    "flat", "stairs_up", "stairs_down", "slope_up", "slope_down", "boxes", "boxes_obstacles", "obstacles",
)
COURSES: tuple[str, ...] = ("mixed", "curriculum")
TERRAIN_NAMES: tuple[str, ...] = TILE_TYPES + COURSES

STEPS, SMOOTH = "steps", "smooth"


@dataclass(frozen=True)
class TerrainParams:
    """Geometry of the generator. Lengths must be multiples of ``resolution`` (checked)."""

    tile_size: float = 10.0
    resolution: float = 0.1
    platform: float = 2.0          # flat spawn square at each tile centre
    step_width: float = 0.3
    max_steps: int = 8
    step_height: tuple[float, float] = (0.05, 0.25)   # at difficulty 0 and 1
    slope_deg: tuple[float, float] = (0.0, 24.0)
    slope_run: float = 3.0         # horizontal length of the slope before the flat rim
    rugged_amplitude: float = 0.03  # uniform roughness on slopes [m]
    box_size: float = 0.5
    box_height: tuple[float, float] = (0.04, 0.20)
    obstacle_count: tuple[int, int] = (4, 12)
    obstacle_height: tuple[float, float] = (1.0, 2.0)
    obstacle_footprint: tuple[float, float] = (0.4, 1.0)
    curriculum_levels: int = 5

    def __post_init__(self) -> None:
        for name in ("tile_size", "platform", "step_width", "box_size", "slope_run"):
            cells = getattr(self, name) / self.resolution
            if abs(cells - round(cells)) > 1e-9 or round(cells) <= 0:
                raise ValueError(f"terrain parameter '{name}' = {getattr(self, name)} must be a positive "
                                 f"multiple of resolution {self.resolution}")
        if round(self.tile_size / self.resolution) % 2:
            raise ValueError("terrain parameter 'tile_size' must be an even number of cells")


TILE_SIZE_RANGE = (2.0, 100.0)  # [m] tiles a caller may ask for (/sim/set_terrain)
MAX_OBSTACLES = 10_000


def tile_geometry(tile_size: float = 0.0, obstacle_count: Sequence[int] = ()) -> TerrainParams:
    """The generator's geometry with tiles of ``tile_size`` [m] holding ``obstacle_count`` (at
    difficulty 0, at 1) high obstacles; 0 and empty keep the defaults. What /sim/set_terrain takes:
    a ValueError names the field, the expected range and the value."""
    default = TerrainParams()
    lo, hi = TILE_SIZE_RANGE
    if not (tile_size == 0.0 or (math.isfinite(tile_size) and lo <= tile_size <= hi)):
        raise ValueError(f"tile_size: expected 0 (the default, {default.tile_size:g} m) or a size in [{lo:g}, {hi:g}] m, "
                         f"got {tile_size!r}")
    cells = tile_size / default.resolution
    if tile_size and (abs(cells - round(cells)) > 1e-9 or round(cells) % 2):
        raise ValueError(f"tile_size: expected an even number of {default.resolution:g} m cells, got {tile_size!r}")
    count = tuple(int(c) for c in obstacle_count)
    if count and (len(count) != 2 or not 0 <= count[0] <= count[1] <= MAX_OBSTACLES):
        raise ValueError(f"obstacle_count: expected empty (the default, {list(default.obstacle_count)}) or [min, max] "
                         f"with 0 <= min <= max <= {MAX_OBSTACLES}, got {list(count)}")
    return replace(default, tile_size=float(tile_size or default.tile_size), obstacle_count=count or default.obstacle_count)


@dataclass(frozen=True)
class TileInfo:
    """Where a tile lies and what it is: evaluation and spawning read this."""

    name: str
    difficulty: float
    center: tuple[float, float]
    size: float
    kind: str

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        h = self.size / 2
        return self.center[0] - h, self.center[0] + h, self.center[1] - h, self.center[1] + h


@dataclass
class Terrain:
    """A generated terrain: raster truth, its MuJoCo geometry, and tile metadata."""

    name: str
    difficulty: float
    seed: int
    resolution: float
    origin: np.ndarray          # world xy of raster corner (cell (0, 0) lower-left)
    cells: np.ndarray           # [nx, ny] cell-constant heights (STEPS cells)
    verts: np.ndarray           # [nx+1, ny+1] vertex heights (SMOOTH cells)
    smooth: np.ndarray          # [nx, ny] bool, cell interpolates verts
    tiles: list[TileInfo]
    boxes: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))  # [M, (cx, cy, cz, hx, hy, hz)]
    hfields: list[tuple[int, int, int, int]] = field(default_factory=list)  # (i0, j0, ni, nj) in cells

    @property
    def shape(self) -> tuple[int, int]:
        return self.cells.shape

    @property
    def extent(self) -> tuple[float, float, float, float]:
        nx, ny = self.shape
        return (self.origin[0], self.origin[0] + nx * self.resolution,
                self.origin[1], self.origin[1] + ny * self.resolution)

    @property
    def spawn(self) -> tuple[float, float]:
        return self.tiles[0].center

    def height_at(self, xy: np.ndarray) -> np.ndarray:
        """Terrain height at world points [..., 2] -> [...]; 0 outside the raster (ground plane)."""
        xy = np.asarray(xy, dtype=np.float64)
        if xy.ndim == 1:
            return self.height_at(xy[None])[0]
        return self._height_uv((xy[..., 0] - self.origin[0]) / self.resolution,
                               (xy[..., 1] - self.origin[1]) / self.resolution)

    def height_grid(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """``height_at`` of the grid ``meshgrid(xs, ys, indexing="ij")`` -> [len(xs), len(ys)], the
        same values: a separable grid needs its indices and bounds tests once per row and column,
        which halves the cost of the bridge's elevation map against ``height_at`` of the [n, n, 2] grid."""
        u = (np.asarray(xs, dtype=np.float64) - self.origin[0]) / self.resolution
        v = (np.asarray(ys, dtype=np.float64) - self.origin[1]) / self.resolution
        return self._height_uv(u[:, None], v[None, :])

    def _height_uv(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Heights at raster coordinates u, v (cell units from the origin; broadcast together)."""
        nx, ny = self.shape
        i, j = np.floor(u).astype(np.int64), np.floor(v).astype(np.int64)
        inside = ((i >= 0) & (i < nx)) & ((j >= 0) & (j < ny))
        i, j = np.clip(i, 0, nx - 1), np.clip(j, 0, ny - 1)
        h = self.cells[i, j]
        sm = self.smooth[i, j] & inside
        if np.any(sm):
            full = lambda a: np.broadcast_to(a, sm.shape)[sm]  # noqa: E731 - the smooth cells' values
            fu, fv = full(u - i), full(v - j)
            ii, jj = full(i), full(j)
            h00, h10 = self.verts[ii, jj], self.verts[ii + 1, jj]
            h01, h11 = self.verts[ii, jj + 1], self.verts[ii + 1, jj + 1]
            lower = fu >= fv  # MuJoCo's split along the (i, j)-(i+1, j+1) diagonal
            hs = np.where(lower, h00 + fu * (h10 - h00) + fv * (h11 - h10),
                          h00 + fv * (h01 - h00) + fu * (h11 - h01))
            h = h.copy()
            h[sm] = hs
        return np.where(inside, h, 0.0)

    def crop(self, index: int) -> "Terrain":
        """Tile ``index`` alone, in this terrain's world frame: the same raster inside the tile,
        the ground plane (height 0) outside it. A robot that can only reach one tile steps in the
        crop's model at a fraction of the whole course's cost (the course's geoms are all tested
        in every contact pass)."""
        t = self.tiles[index]
        n = round(t.size / self.resolution)
        i0 = round((t.center[0] - t.size / 2 - self.origin[0]) / self.resolution)
        j0 = round((t.center[1] - t.size / 2 - self.origin[1]) / self.resolution)
        cells = self.cells[i0 : i0 + n, j0 : j0 + n].copy()
        verts = self.verts[i0 : i0 + n + 1, j0 : j0 + n + 1].copy()
        smooth = self.smooth[i0 : i0 + n, j0 : j0 + n].copy()
        origin = self.origin + np.array([i0, j0]) * self.resolution
        hfields = [(0, 0, n, n)] if smooth.any() else []
        if smooth.any() and not smooth.all():
            raise ValueError(f"tile {index} mixes smooth and step cells; crops hold one kind per tile")
        boxes = cells_to_boxes(np.where(smooth, 0.0, cells), origin, self.resolution)
        return Terrain(f"{self.name}[{index}]", t.difficulty, self.seed, self.resolution, origin, cells, verts,
                       smooth, [t], boxes, hfields)

    def tile_at(self, xy: np.ndarray) -> TileInfo | None:
        x, y = float(xy[0]), float(xy[1])
        for t in self.tiles:
            x0, x1, y0, y1 = t.bounds
            if x0 <= x < x1 and y0 <= y < y1:
                return t
        return None


# --- tile generators: (cells per side, params, difficulty, rng) -> (kind, heights) --------------

def _cell_centres(n: int, res: float) -> tuple[np.ndarray, np.ndarray]:
    c = (np.arange(n) + 0.5) * res - n * res / 2
    return np.meshgrid(c, c, indexing="ij")


def _lerp(bounds: tuple[float, float], d: float) -> float:
    return bounds[0] + (bounds[1] - bounds[0]) * d


def _flat(n: int, p: TerrainParams, d: float, rng: np.random.Generator) -> tuple[str, np.ndarray]:
    return STEPS, np.zeros((n, n))


def _stairs(up: bool) -> Callable:
    def gen(n: int, p: TerrainParams, d: float, rng: np.random.Generator) -> tuple[str, np.ndarray]:
        x, y = _cell_centres(n, p.resolution)
        cheb = np.maximum(np.abs(x), np.abs(y))
        ring = np.where(cheb < p.platform / 2, 0, np.floor((cheb - p.platform / 2) / p.step_width) + 1)
        ring = np.minimum(ring, p.max_steps)
        h = _lerp(p.step_height, d)
        # up: the robot starts in a pit and climbs out; down: it starts on top and descends.
        return STEPS, (ring if up else p.max_steps - ring) * h
    return gen


def _slope(up: bool) -> Callable:
    def gen(n: int, p: TerrainParams, d: float, rng: np.random.Generator) -> tuple[str, np.ndarray]:
        c = np.arange(n + 1) * p.resolution - n * p.resolution / 2
        x, y = np.meshgrid(c, c, indexing="ij")
        s = np.clip(np.maximum(np.abs(x), np.abs(y)) - p.platform / 2, 0.0, p.slope_run)
        grad = np.tan(np.deg2rad(_lerp(p.slope_deg, d)))
        h = grad * (s if up else p.slope_run - s)
        h = h + p.rugged_amplitude * rng.uniform(0.0, 1.0, size=h.shape)
        return SMOOTH, h
    return gen


def _box_field(n: int, p: TerrainParams, d: float, rng: np.random.Generator) -> np.ndarray:
    k = round(p.box_size / p.resolution)
    m = n // k
    block = rng.uniform(0.0, _lerp(p.box_height, d), size=(m, m))
    block = np.round(block, 3)
    h = np.zeros((n, n))
    h[: m * k, : m * k] = np.kron(block, np.ones((k, k)))
    x, y = _cell_centres(n, p.resolution)
    h[np.maximum(np.abs(x), np.abs(y)) < p.platform / 2] = 0.0
    return h


def _add_obstacles(h: np.ndarray, p: TerrainParams, d: float, rng: np.random.Generator) -> np.ndarray:
    n = h.shape[0]
    res = p.resolution
    x, y = _cell_centres(n, res)
    count = int(round(_lerp(p.obstacle_count, d)))
    placed = 0
    for _ in range(50 * max(count, 1)):
        if placed >= count:
            break
        fx, fy = (round(rng.uniform(*p.obstacle_footprint) / res) for _ in range(2))
        i0, j0 = int(rng.integers(0, n - fx)), int(rng.integers(0, n - fy))
        cx, cy = x[i0 : i0 + fx, 0], y[0, j0 : j0 + fy]
        # keep the spawn platform and a margin around it clear
        if np.max(np.abs(cx)) < p.platform / 2 + 0.5 or np.max(np.abs(cy)) < p.platform / 2 + 0.5:
            if np.min(np.abs(cx)) < p.platform / 2 + 0.5 and np.min(np.abs(cy)) < p.platform / 2 + 0.5:
                continue
        h[i0 : i0 + fx, j0 : j0 + fy] = round(rng.uniform(*p.obstacle_height), 3)
        placed += 1
    return h


def _boxes(n: int, p: TerrainParams, d: float, rng: np.random.Generator) -> tuple[str, np.ndarray]:
    return STEPS, _box_field(n, p, d, rng)


def _boxes_obstacles(n: int, p: TerrainParams, d: float, rng: np.random.Generator) -> tuple[str, np.ndarray]:
    return STEPS, _add_obstacles(_box_field(n, p, d, rng), p, d, rng)


def _obstacles(n: int, p: TerrainParams, d: float, rng: np.random.Generator) -> tuple[str, np.ndarray]:
    return STEPS, _add_obstacles(np.zeros((n, n)), p, d, rng)


TILE_GENERATORS: dict[str, Callable] = {
    "flat": _flat,
    "stairs_up": _stairs(up=True),
    "stairs_down": _stairs(up=False),
    "slope_up": _slope(up=True),
    "slope_down": _slope(up=False),
    "boxes": _boxes,
    "boxes_obstacles": _boxes_obstacles,
    "obstacles": _obstacles,
}


def layout(name: str, difficulty: float, params: TerrainParams) -> list[list[tuple[str, float]]]:
    """Grid of (tile type, difficulty), rows along +y. The spawn tile is [0][0]."""
    if name in TILE_TYPES:
        return [[(name, difficulty)]]
    if name == "mixed":
        t = TILE_TYPES
        return [[(t[c], difficulty) for c in range(r * 4, r * 4 + 4)] for r in range(2)]
    if name == "curriculum":
        levels = np.linspace(0.0, 1.0, params.curriculum_levels)
        return [[(t, float(lv)) for t in TILE_TYPES] for lv in levels]
    raise ValueError(f"unknown terrain '{name}'; expected one of {', '.join(TERRAIN_NAMES)}")


def generate(name: str = "mixed", difficulty: float = 0.5, seed: int = 0,
             params: TerrainParams | None = None) -> Terrain:
    """Build a terrain. The same (name, difficulty, seed, params) always gives the same terrain."""
    params = params or TerrainParams()
    if not 0.0 <= float(difficulty) <= 1.0:
        raise ValueError(f"terrain difficulty must be in [0, 1], got {difficulty}")
    rng = np.random.default_rng(seed)
    grid = layout(name, float(difficulty), params)
    n = round(params.tile_size / params.resolution)
    rows, cols = len(grid), len(grid[0])
    res = params.resolution
    cells = np.zeros((cols * n, rows * n))
    verts = np.zeros((cols * n + 1, rows * n + 1))
    smooth = np.zeros_like(cells, dtype=bool)
    tiles: list[TileInfo] = []
    hfields: list[tuple[int, int, int, int]] = []
    # The spawn tile is centred on the world origin.
    origin = np.array([-params.tile_size / 2, -params.tile_size / 2])
    for r, row in enumerate(grid):
        for c, (tname, d) in enumerate(row):
            kind, h = TILE_GENERATORS[tname](n, params, d, rng)
            i0, j0 = c * n, r * n
            if kind == SMOOTH:
                verts[i0 : i0 + n + 1, j0 : j0 + n + 1] = h
                smooth[i0 : i0 + n, j0 : j0 + n] = True
                hfields.append((i0, j0, n, n))
            else:
                cells[i0 : i0 + n, j0 : j0 + n] = h
            centre = (float(origin[0] + (c + 0.5) * params.tile_size), float(origin[1] + (r + 0.5) * params.tile_size))
            tiles.append(TileInfo(tname, d, centre, params.tile_size, kind))
    boxes = cells_to_boxes(np.where(smooth, 0.0, cells), origin, res)
    return Terrain(name, float(difficulty), int(seed), res, origin, cells, verts, smooth, tiles, boxes, hfields)


def cells_to_boxes(cells: np.ndarray, origin: np.ndarray, res: float) -> np.ndarray:
    """Merge equal-height cells into few boxes standing on z = 0 (greedy maximal rectangles)."""
    nx, ny = cells.shape
    used = cells <= 0.0
    out = []
    for i in range(nx):
        row_free = ~used[i]
        if not row_free.any():
            continue
        for j in np.flatnonzero(row_free):
            if used[i, j]:
                continue
            h = cells[i, j]
            j1 = j
            while j1 + 1 < ny and not used[i, j1 + 1] and cells[i, j1 + 1] == h:
                j1 += 1
            i1 = i
            while i1 + 1 < nx and not used[i1 + 1, j : j1 + 1].any() and np.all(cells[i1 + 1, j : j1 + 1] == h):
                i1 += 1
            used[i : i1 + 1, j : j1 + 1] = True
            hx, hy = (i1 - i + 1) * res / 2, (j1 - j + 1) * res / 2
            out.append((origin[0] + i * res + hx, origin[1] + j * res + hy, h / 2, hx, hy, h / 2))
    return np.array(out, dtype=np.float64).reshape(-1, 6)
