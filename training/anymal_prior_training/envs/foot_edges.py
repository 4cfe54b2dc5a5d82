"""Feet on edges: where a loaded foot stands on a step's or box's nose rather than on its tread.

Up stairs a toe that lands on a nose slides off or catches the riser, which is where the teacher's
climb stalls; perceptive stepping puts the feet on the treads. One definition serves the evaluation
(``eval_highlevel``'s ``loaded_feet_on_edge``, what it measures) and the training environment (the
``feet_edge`` reward term, what a run may charge), so the two count the same feet.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from anymal_prior_sim import robot as R
from anymal_prior_sim.terrain import SMOOTH

from .swing_fold import UNLOADED_N

# a foot stands on an edge where the ground under its sphere spans more than EDGE_M [m]; on the
# rugged raster of the generator's smooth tiles (the slopes) that holds anywhere, so edges are
# counted on its step-like tiles only (``step_like``)
EDGE_M = 0.02

HeightAt = Callable[[np.ndarray], np.ndarray]


def on_edge(height_at: HeightAt, foot_xy: np.ndarray, radius: float = R.FOOT_RADIUS, edge: float = EDGE_M) -> np.ndarray:
    """[...] whether the ground within ``radius`` of each foot (``foot_xy`` [..., 2]; its centre and four
    points a radius away along x and y) spans more than ``edge``: the foot is on a step's or box's
    edge, where a step up catches the toe and a loaded foot slides off, not on a tread."""
    offsets = np.array([[0.0, 0.0], [radius, 0.0], [-radius, 0.0], [0.0, radius], [0.0, -radius]])
    h = np.stack([height_at(foot_xy + o) for o in offsets], -1)
    return h.max(-1) - h.min(-1) > edge


def step_like(tiles) -> np.ndarray:
    """[K] whether each tile (``TerrainInfo.tiles``) is made of steps, where edges are counted."""
    return np.array([tile.kind != SMOOTH for tile in tiles])


def loaded_on_edge(height_at: HeightAt, foot_pos: np.ndarray, foot_force: np.ndarray) -> np.ndarray:
    """[N, 4] feet that carry load (touch sensor above ``UNLOADED_N``) and stand on an edge
    (``foot_pos`` [N, 4, 3] world, ``foot_force`` [N, 4], ``LEG_NAMES`` order)."""
    return (np.asarray(foot_force) > UNLOADED_N) & on_edge(height_at, np.asarray(foot_pos)[..., :2])
