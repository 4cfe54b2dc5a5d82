"""Benchmark: where the teacher's training goals lie on the stairs and slope tiles, against the
evaluation's, by the environment's own goal placement (``HighLevelEnv._new_goals``).

The evaluation puts every goal 5 m from the tile's centre, so on a pyramid it lies at the end of the
flight or past it (stairs: the top ring 2.1 m past the 2 m platform's edge; slopes: the 3 m run).
Training draws ``env.goal_distance`` from a start on the platform and keeps the first draw that fits
the tile ``goal_margin`` inside its edges, which favours the short draws. A curriculum level is won
on the goals training gives, so this prints how many of them ask for the whole flight ("whole
flight": the goal at the flight's end or past it) and the mean share of the flight between the
platform and the goal ("flight share"). First goals of an episode only: the second starts where the
policy ended the first.

Run: source scripts/env.sh && python tests/benchmarks/goal_coverage.py [--set env.KEY=VALUE ...] [--resets 40]
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
import torch

from anymal_prior_training import config as cfgmod
from anymal_prior_training.eval_highlevel import DEFAULTS, protocol, protocol_env
from anymal_prior_training.highlevel import load_config, make_env

PYRAMIDS = ("stairs_up", "stairs_down", "slope_up", "slope_down")


def flight(name: str, p) -> tuple[float, float]:
    """[m] (start, length) of a pyramid tile's stairs or slope, as Chebyshev distance from its centre.
    The stairs' ring ``max_steps`` (the top, or the bottom going down) begins ``max_steps - 1`` step
    widths out (``terrain._stairs``: ring k from (k - 1) widths past the platform)."""
    return p.platform / 2, (p.max_steps - 1) * p.step_width if name.startswith("stairs") else p.slope_run


def first_goals(env, resets: int) -> dict[str, list[tuple[float, float]]]:
    """Per pyramid type: (goal distance from the start, Chebyshev distance from the tile's centre)
    of each robot's first goal over ``resets`` resets of every robot."""
    out: dict[str, list[tuple[float, float]]] = {name: [] for name in PYRAMIDS}
    ids = np.arange(env.num_envs)
    for _ in range(resets):
        env.reset_envs(ids)
        bounds = env.worlds.tile_bounds[env.tile_of]
        centre = np.stack([bounds[:, :2].mean(1), bounds[:, 2:].mean(1)], -1)
        cheb = np.abs(env.goal - centre).max(1)
        dist = np.linalg.norm(env.goal - env.state["qpos"][:, :2], axis=1)
        for i in ids:
            name = env.terrain.tiles[env.tile_of[i]].name
            if name in out:
                out[name].append((float(dist[i]), float(cheb[i])))
    return out


def report(label: str, goals: dict[str, list[tuple[float, float]]], p) -> None:
    for name, rows in goals.items():
        if not rows:
            continue
        d, c = np.array(rows).T
        start, length = flight(name, p)
        climbed = np.clip((c - start) / length, 0.0, 1.0)  # the share of the flight between the platform and the goal
        print(f"{label:10s} {name:12s} {len(rows):6d} {d.mean():10.2f} {np.mean(climbed >= 1.0 - 1e-9):14.2f} {climbed.mean():14.2f}")


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--num-envs", type=int, default=128)
    ap.add_argument("--resets", type=int, default=40)
    ap.add_argument("--set", nargs="*", default=[], metavar="SECTION.KEY=VALUE", help="the run's config overrides")
    args = ap.parse_args()
    torch.set_num_threads(1)
    print(f"{'goals':10s} {'terrain':12s} {'goals':>6s} {'dist [m]':>10s} {'whole flight':>14s} {'flight share':>14s}")
    cfg = load_config(cfgmod.CONFIG_DIR / "highlevel_run.yaml", args.num_envs, args.set)
    env = make_env(cfg)
    report("training", first_goals(env, args.resets), env.terrain_params)
    for name in PYRAMIDS:
        settings = protocol(name, 1.0, DEFAULTS["terrain_seed"], DEFAULTS["tile_size"], DEFAULTS["distance"], DEFAULTS["seconds"])
        ev, _ = protocol_env(cfgmod.CONFIG_DIR / "highlevel_run.yaml", 32, settings, overrides=args.set)
        report("evaluation", first_goals(ev, 1), ev.terrain_params)
    return 0


if __name__ == "__main__":
    sys.exit(main())
