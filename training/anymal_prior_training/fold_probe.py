"""Does a simple residual make the frozen prior climb steps? A probe of the teacher's action space.

The teacher's stairs stall at the first curriculum levels (3-5 cm steps), where the prior alone
trips: a front foot catches a step edge late in its swing and the base dives onto the step. Before
blaming PPO, this asks whether the residuals the teacher can output change that at all: the zero
action (the goal-steered nominal) plus a hand-written residual, on the evaluation's protocol
(``eval_highlevel.protocol``: held-out tile, 5 m goal, 20 s), counting goals and falls. The
hand-written fold adds to the config's own nominal, ``env.swing_fold``: 0.3 rad in
``configs/highlevel_run.yaml``, where ``--fold 0`` is the zero action of the runs trained with the
fold and ``--fold 0.3`` folds 0.6 rad in all; ``--set env.swing_fold=0.0`` probes the bare prior.

Residual patterns (``--fold`` k [rad], per leg):
  - ``swing``: ``envs.swing_fold``: while a foot carries no load, its knee folds by k and its hip
    turns by k/2 the other way; in stance the residual is zero. The teacher sees foot forces, so
    this is a policy in its class.
  - ``always``: the same fold on every leg all the time (a lower, shorter-legged stance).
  - ``front_swing``: ``swing`` on the front legs only.
``--reach`` r [rad] adds, on the same legs at the same times, a hip turn of r that swings the foot
forward (``reach_direction``): a lift and a longer stride, what a step up takes.
``--no-collision PART ...`` (``HIP``, ``THIGH``, ``SHANK``) takes those links' collision geoms out of
every robot's world: does a leg catching a step edge stop the climb, or the feet's placement?

    python -m anymal_prior_training.fold_probe --terrains stairs_up stairs_down --difficulty 0.1 0.25 --fold 0 0.15 0.3
"""

from __future__ import annotations

import argparse
import functools
import json
import pathlib

import numpy as np
import torch

from anymal_prior_sim import robot as R

from . import config as cfgmod
from .envs.swing_fold import fold_direction, swing_fold, unloaded
from .eval_highlevel import DEFAULTS, protocol, protocol_env

PATTERNS = ("swing", "always", "front_swing")
LINK_PARTS = ("HIP", "THIGH", "SHANK")  # the leg links with collision geoms ({leg}_{PART}_collision, anymal_prior_sim.mjcf)


@functools.cache
def reach_direction() -> np.ndarray:
    """[4, 12] per leg: the hip (HFE) turn, one radian, that moves that leg's foot forward from the
    default pose (its sign by forward kinematics)."""
    out = np.zeros((len(R.LEG_NAMES), len(R.JOINT_NAMES)))
    base = R.foot_positions_base(R.DEFAULT_Q)
    for k, leg in enumerate(R.LEG_NAMES):
        i = R.JOINT_NAMES.index(f"{leg}_HFE")
        q = R.DEFAULT_Q.copy()
        q[i] += 0.1
        out[k, i] = np.sign(R.foot_positions_base(q)[k, 0] - base[k, 0])
    out.flags.writeable = False  # cached: one array for every call
    return out


def residual_action(pattern: str, fold: float, foot_force: np.ndarray, action_scale: float,
                    residual_scale: float, reach: float = 0.0) -> np.ndarray:
    """[N, 12] residual action (the teacher's units) for ``pattern`` given foot forces [N, 4]."""
    if pattern == "always":
        foot_force = np.zeros_like(foot_force)  # every foot counts as unloaded
    legs = np.array([leg.endswith("F") for leg in R.LEG_NAMES], float) if pattern == "front_swing" else None
    res = swing_fold(foot_force, fold, action_scale, legs)
    if reach:
        res = res + (unloaded(foot_force, legs) @ reach_direction()) * (reach / action_scale)
    return res / residual_scale


def collisions_off(backend, parts: tuple[str, ...]) -> int:
    """Take the collision geoms of the leg links ``parts`` out of every world of a ``TileWorldBackend``
    (the worlds robots are assigned from and each robot's own copy); returns how many geoms a world lost."""
    unknown = sorted(set(parts) - set(LINK_PARTS))
    if unknown:
        raise ValueError(f"--no-collision: unknown part(s) {unknown}; expected some of {list(LINK_PARTS)}")
    ids = [backend.worlds[0].geom(f"{leg}_{part}_collision").id for leg in R.LEG_NAMES for part in parts]
    for m in [*backend.worlds, *backend.models]:
        m.geom_contype[ids] = 0
        m.geom_conaffinity[ids] = 0
    backend.batch.set_models(backend.models)
    return len(ids)


def run(config: pathlib.Path, terrain: str, difficulty: float, pattern: str, fold: float, trials: int,
        overrides: list[str] = (), reach: float = 0.0, no_collision: tuple[str, ...] = ()) -> dict:
    settings = protocol(terrain, difficulty, DEFAULTS["terrain_seed"], DEFAULTS["tile_size"], DEFAULTS["distance"],
                        DEFAULTS["seconds"])
    env, cfg = protocol_env(config, trials, settings, overrides=overrides)
    if no_collision:
        collisions_off(env.backend, tuple(no_collision))
    e = cfg["env"]
    fallen = np.zeros(trials, dtype=bool)
    action = np.zeros((trials, 28), dtype=np.float32)
    with torch.no_grad():
        for _ in range(int(round(DEFAULTS["seconds"] / env.dt)) - 1):
            action[:, 16:] = residual_action(pattern, fold, env.state["foot_force"], R.Actuation().action_scale,
                                               e["residual_scale"], reach)
            _, _, done, extras = env.step(torch.from_numpy(action))
            fallen |= done.numpy() & ~extras["time_outs"].numpy()
    final = np.linalg.norm(env.goal - env.state["qpos"][:, :2], axis=1)
    reached = ~fallen & (final < DEFAULTS["radius"])
    # the fold is read around the config's own swing fold (env.swing_fold), as the teacher's residual is
    return {"terrain": terrain, "difficulty": difficulty, "pattern": pattern, "fold_rad": fold, "reach_rad": reach,
            "nominal_swing_fold_rad": float(e["swing_fold"]), "no_collision": list(no_collision), "trials": trials,
            "success": int(reached.sum()), "falls": int(fallen.sum()),
            "final_distance_m": float(final[~fallen].mean()) if (~fallen).any() else None}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(cfgmod.CONFIG_DIR / "highlevel_run.yaml"))
    ap.add_argument("--terrains", nargs="+", default=["stairs_up", "stairs_down"])
    ap.add_argument("--difficulty", type=float, nargs="+", default=[0.1, 0.25])
    ap.add_argument("--patterns", nargs="+", choices=PATTERNS, default=["swing"])
    ap.add_argument("--fold", type=float, nargs="+", default=[0.0, 0.15, 0.3])
    ap.add_argument("--reach", type=float, nargs="+", default=[0.0], help="[rad] hip turns that swing the foot forward, with each fold")
    ap.add_argument("--no-collision", nargs="+", default=[], choices=LINK_PARTS, metavar="PART",
                    help=f"leg links without collisions in every world ({', '.join(LINK_PARTS)})")
    ap.add_argument("--trials", type=int, default=32)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--out", default=None, help="write the rows as JSON here")
    ap.add_argument("--set", nargs="*", default=[], metavar="SECTION.KEY=VALUE",
                    help="config overrides, e.g. env.swing_fold=0.0 for the bare prior's nominal")
    a = ap.parse_args(argv)
    torch.set_num_threads(a.threads)
    base = R.foot_positions_base(R.DEFAULT_Q)
    for fold in a.fold:  # where the fold puts each foot, from the default pose (forward kinematics)
        moved = R.foot_positions_base(R.DEFAULT_Q + fold * fold_direction()) - base
        print(f"fold {fold:4.2f} rad from the default pose: feet up {np.round(100 * moved[:, 2], 1).tolist()} cm, "
              f"forward {np.round(100 * moved[:, 0], 1).tolist()} cm ({', '.join(R.LEG_NAMES)})", flush=True)
    rows = []
    for terrain in a.terrains:
        for difficulty in a.difficulty:
            for pattern in a.patterns:
                for fold, reach in ((f, r) for f in a.fold for r in a.reach):
                    if fold == 0.0 and reach == 0.0 and pattern != a.patterns[0]:
                        continue  # the zero action once per terrain and difficulty
                    r = run(pathlib.Path(a.config), terrain, difficulty, pattern, fold, a.trials, a.set, reach,
                            tuple(a.no_collision))
                    rows.append(r)
                    print(f"{terrain:12s} d{difficulty:<5g} {pattern:12s} fold {fold:4.2f} rad reach {reach:4.2f} rad "
                          f"(+ the config's swing fold {r['nominal_swing_fold_rad']:.2f})"
                          f"{' without ' + '/'.join(a.no_collision) + ' collisions' if a.no_collision else ''}: "
                          f"{r['success']:3d} of {r['trials']} reached, {r['falls']:3d} fell, standing ones end "
                          f"{r['final_distance_m'] if r['final_distance_m'] is not None else float('nan'):.2f} m from the goal", flush=True)
    if a.out:
        pathlib.Path(a.out).parent.mkdir(parents=True, exist_ok=True)
        pathlib.Path(a.out).write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
