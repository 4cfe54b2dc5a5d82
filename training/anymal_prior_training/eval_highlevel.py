"""Goal reaching of a high-level teacher or student checkpoint, per terrain type: the paper's protocol.

  python -m anymal_prior_training.eval_highlevel --checkpoint runs/highlevel/a/model_500.pt --out runs/highlevel/a/eval
  python -m anymal_prior_training.eval_highlevel --checkpoint CKPT --out DIR --difficulty 0.0 0.25 0.5 0.75 1.0 --trials 32
  python -m anymal_prior_training.eval_highlevel --student --checkpoint runs/student/a/model_300.pt --out runs/student/a/eval

A student (a distillation checkpoint, ``--student``) sees what it was distilled on: noisy
proprioception and exteroception (``configs/student.yaml``), as the paper evaluates its student.

The paper runs 100 trials per terrain type with the goal 5 m from the start in a random direction,
on its hardest terrains (0.25 m stairs, 24 deg slopes: difficulty 1.0 of our generator). Here each
trial starts at the centre of a ``--tile-size`` tile (12 m, so that a 5 m goal lies 1 m inside its
edge; the obstacle count grows with the area) generated from ``--terrain-seed`` (training's course
uses seed 0), with a random heading and the goal ``--distance`` away in a random direction, one goal
for ``--seconds``, nominal friction and payload, no pushes; the policy acts deterministically (its
mean). A trial succeeds if the robot has not fallen and ends within ``--radius`` of the goal (the
paper gives no radius; 0.5 m is ours). Also measured: the time to first come within the radius, and
the cost of transport (sum |tau qdot| dt over m g times the path walked) of the trials that did not
fall; what ended each fall (the base too low, tilted or touching); and the trials that stood short,
neither fallen nor at the goal with the base within ``STALL_M`` of where it ended for the last
``STALL_S``, with their heading's error to the goal's direction (a robot stuck sideways on stairs
reads about 90 deg); and on step-like terrain where the loaded feet stand: the share of them on an
edge (``envs.foot_edges``), a foot that lands on a step's nose rather than its tread, which perceptive
stepping avoids. Writes ``metrics.json`` and prints the table beside the paper's.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

import numpy as np
import torch
from anymal_prior_sim import robot as R
from anymal_prior_sim.params import ConfigError

from . import config as cfgmod
from .envs.foot_edges import on_edge, step_like
from .envs.swing_fold import UNLOADED_N
from .highlevel import check_action_settings, load_config, make_env
from .lowlevel import runner_config

TERRAINS = ("stairs_up", "stairs_down", "slope_up", "slope_down", "boxes", "boxes_obstacles", "obstacles")
# "Success Rate of High-Level Student Policy in Simulation" (of 100), the paper's appendix table
PAPER = {"stairs_up": 84, "stairs_down": 85, "slope_up": 90, "slope_down": 95, "boxes": 81, "boxes_obstacles": 75,
         "obstacles": 90}


# a trial that ends within STALL_M [m] of everywhere its base was over the last STALL_S [s] stood short
STALL_S, STALL_M = 5.0, 0.25
# The protocol's numbers (module docstring); the command's defaults and every other evaluation read these.
DEFAULTS = {"difficulty": 1.0, "terrain_seed": 1000, "tile_size": 12.0, "trials": 100, "distance": 5.0, "seconds": 20.0,
            "radius": 0.5}


def protocol(terrain: str, difficulty: float, terrain_seed: int, tile_size: float, distance: float, seconds: float) -> dict:
    """The evaluation's environment settings (module docstring): what every evaluation of a
    high-level policy here runs on."""
    return dict(terrain=terrain, difficulty=difficulty, seed=terrain_seed, tile_size=tile_size, curriculum=False,
                spawn_jitter=0.0, goal_distance=[distance, distance], goal_margin=0.0, goal_interval_s=seconds,
                episode_length_s=seconds + 1.0, push_interval_s=0.0, friction_range=[1.0, 1.0], payload_range=[0.0, 0.0])


def protocol_env(config: pathlib.Path, trials: int, settings: dict, seed: int = 0, student: bool = False,
                 overrides: list[str] = ()):
    """(environment of ``trials`` robots with ``settings``, its config): the teacher's, or with
    ``student`` distillation's (noisy student observations). Its starts, headings and goals are the
    trials' (the deployed-path evaluation replays them). ``overrides``: the teacher config's
    ``SECTION.KEY=VALUE`` items (a run's own ``--set``, e.g. ``env.swing_fold``)."""
    if student:
        from . import student as S

        if overrides:
            raise ConfigError("--set is for teacher configs; a student's environment is its config's env_overrides")
        cfg = S.load_config(config, trials)
        cfg["teacher"]["env"].update(settings)
        return S.make_env(cfg, seed), cfg
    cfg = load_config(config, trials, overrides)
    cfg["env"].update(settings)
    return make_env(cfg, seed), cfg


def policy_in_env(checkpoint: pathlib.Path, config: pathlib.Path, trials: int, settings: dict, seed: int = 0,
                  student: bool = False, overrides: list[str] = (), stochastic: bool = False):
    """(environment of ``trials`` robots with ``settings``, deterministic act(obs) of the checkpoint):
    a teacher's PPO checkpoint, or with ``student`` a distillation checkpoint on its noisy observations.
    ``stochastic``: the teacher's actions drawn from its action distribution, as its training rollouts
    draw them (torch seeded with ``seed``), to tell what its exploration noise costs."""
    env, cfg = protocol_env(config, trials, settings, seed, student, overrides)
    if student:
        from . import student as S

        model = S.load_student(checkpoint, cfg, env).eval()
        h = model.initial_state(trials)

        def act(obs):
            nonlocal h
            a, h = model(obs["student"], h)
            return a
        return env, act
    from rsl_rl.runners import OnPolicyRunner

    check_action_settings(checkpoint, cfg)
    runner = OnPolicyRunner(env, runner_config(cfg, "highlevel"), log_dir=None, device="cpu")
    runner.load(str(checkpoint), load_cfg={"actor": True, "critic": False, "optimizer": False, "iteration": False})
    policy = runner.get_inference_policy()
    if not stochastic:
        return env, policy
    torch.manual_seed(seed)
    return env, lambda obs: policy(obs, stochastic_output=True)


def evaluate(checkpoint: pathlib.Path, config: pathlib.Path, terrain: str, trials: int, distance: float,
             seconds: float, radius: float, seed: int = 0, student: bool = False, difficulty: float = 1.0,
             terrain_seed: int = DEFAULTS["terrain_seed"], tile_size: float = DEFAULTS["tile_size"],
             overrides: list[str] = (), stochastic: bool = False) -> dict:
    env, act = policy_in_env(checkpoint, config, trials,
                             protocol(terrain, difficulty, terrain_seed, tile_size, distance, seconds), seed, student,
                             overrides, stochastic)
    obs = env.get_observations()
    fallen = np.zeros(trials, dtype=bool)
    first_reach = np.full(trials, np.nan)
    energy, path = np.zeros(trials), np.zeros(trials)
    # the walk toward the goal: path and time until the goal is first reached, the robot falls or time ends
    approach_path, approach_time = np.zeros(trials), np.zeros(trials)
    mass = float(env.backend.model.body_mass.sum())
    steps = int(round(seconds / env.dt))
    # leg contacts over the last second, to tell what came before a fall: (front shank, hind shank, thigh)
    window = int(round(1.0 / env.dt))
    recent = np.zeros((window, trials, 3), dtype=bool)
    before_fall = {"front_shank": 0, "hind_shank": 0, "thigh": 0, "none": 0}
    causes = {"low": 0, "tilt": 0, "base_contact": 0}
    # planar positions over the last STALL_S seconds: who stands short of the goal at the end
    history = np.repeat(env.state["qpos"][None, :, :2], int(round(STALL_S / env.dt)), 0)
    front = np.array([leg.endswith("F") for leg in R.LEG_NAMES])
    loaded_steps, edge_steps = np.zeros(2), np.zeros(2)  # (front, hind) loaded foot steps, and those on an edge
    edges_counted = bool(step_like(env.terrain.tiles).all())
    with torch.no_grad():
        for t in range(steps - 1):
            xy = env.state["qpos"][:, :2].copy()
            sh, th = env.state["shank_contact"], env.state["thigh_contact"]
            recent[t % window] = np.stack([sh[:, front].any(1), sh[:, ~front].any(1), th.any(1)], -1)
            obs, _, done, extras = env.step(act(obs))
            fell_now = done.numpy() & ~extras["time_outs"].numpy() & ~fallen
            for key in causes:
                causes[key] += int((extras["fall_causes"][key] & fell_now).sum())
            for i in np.flatnonzero(fell_now):  # the state is the reset robot's now: the window ends a step before
                seen = recent[:, i].any(0)
                for key, hit in zip(("front_shank", "hind_shank", "thigh"), seen):
                    before_fall[key] += int(hit)
                before_fall["none"] += int(not seen.any())
            fallen |= fell_now
            s = env.state
            alive = ~fallen
            energy[alive] += np.abs(s["torque"] * s["joint_vel"]).sum(-1)[alive] * env.dt
            step = np.linalg.norm(s["qpos"][:, :2] - xy, axis=-1)
            path[alive] += step[alive]
            walking = alive & np.isnan(first_reach)
            approach_path[walking] += step[walking]
            approach_time[walking] += env.dt
            near = walking & (np.linalg.norm(env.goal - s["qpos"][:, :2], axis=1) < radius)
            first_reach[near] = (t + 1) * env.dt
            history[t % len(history)] = s["qpos"][:, :2]
            if edges_counted:
                loaded = (s["foot_force"] > UNLOADED_N) & alive[:, None]
                edge = loaded & on_edge(lambda xy: env.worlds.height_at(xy, env.tile_of), s["foot_pos"][:, :, :2])
                for k, legs in enumerate((front, ~front)):
                    loaded_steps[k] += loaded[:, legs].sum()
                    edge_steps[k] += edge[:, legs].sum()
    # the distance at the end of the goal's interval, before the environment gives a new goal
    final = np.linalg.norm(env.goal - env.state["qpos"][:, :2], axis=1)
    reached = ~fallen & (final < radius)
    xy = env.state["qpos"][:, :2]
    standing = ~fallen & ~reached & (np.linalg.norm(history - xy, axis=-1).max(0) < STALL_M)
    to_goal = np.arctan2(env.goal[:, 1] - xy[:, 1], env.goal[:, 0] - xy[:, 0])
    heading_error = np.abs(np.degrees(np.angle(np.exp(1j * (to_goal - R.yaw_from_quat_wxyz(env.state["qpos"][:, 3:7]))))))
    cot = energy / np.maximum(mass * 9.8 * path, 1e-9)
    mean = lambda v: float(np.mean(v)) if len(v) else None  # noqa: E731
    return {"terrain": terrain, "difficulty": difficulty, "trials": trials, "success": int(reached.sum()),
            "falls": int(fallen.sum()),
            "final_distance_m": {"mean": mean(final[~fallen]), "min": float(final.min())},
            "time_to_goal_s": mean(first_reach[reached]), "cost_of_transport": mean(cot[~fallen & (path > 0.5)]),
            # mean planar speed on the way to the goal, fallen robots' included (until they fell)
            "approach_speed_m_s": mean(approach_path[approach_time > 0] / approach_time[approach_time > 0]),
            # falls with that leg contact in the second before them (a fall may count under several; "none": no leg contact)
            "falls_after_contact": before_fall,
            # what ended the falls (the termination's three causes; a fall may count under several)
            "fall_causes": causes,
            # trials neither fallen nor at the goal whose base stayed within STALL_M of where it ended
            # for the last STALL_S: stopped short; and how far their heading was off the goal's direction
            "standing_short": int(standing.sum()), "standing_short_distance_m": mean(final[standing]),
            "standing_short_heading_error_deg": mean(heading_error[standing]),
            # of the loaded foot steps of robots not fallen, front and hind legs, the share on an edge
            # (envs/foot_edges.py; None on the slopes, whose rugged raster has edges everywhere)
            "loaded_feet_on_edge": None if not edges_counted else
            {leg: float(e / max(n, 1)) for leg, e, n in zip(("front", "hind"), edge_steps, loaded_steps)}}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--config", default=None, help="default: configs/highlevel_run.yaml, or configs/student.yaml with --student")
    ap.add_argument("--student", action="store_true", help="the checkpoint is a distillation checkpoint")
    ap.add_argument("--out", required=True)
    ap.add_argument("--terrains", nargs="+", default=list(TERRAINS))
    ap.add_argument("--difficulty", type=float, nargs="+", default=[DEFAULTS["difficulty"]],
                    help="terrain difficulties (1.0: the paper's 0.25 m stairs and 24 deg slopes; the curriculum's levels: 0 0.25 0.5 0.75 1)")
    ap.add_argument("--terrain-seed", type=int, default=DEFAULTS["terrain_seed"], help="terrain seed (training's course uses 0)")
    ap.add_argument("--tile-size", type=float, default=DEFAULTS["tile_size"])
    ap.add_argument("--trials", type=int, default=DEFAULTS["trials"])
    ap.add_argument("--distance", type=float, default=DEFAULTS["distance"])
    ap.add_argument("--seconds", type=float, default=DEFAULTS["seconds"])
    ap.add_argument("--radius", type=float, default=DEFAULTS["radius"])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--stochastic", action="store_true",
                    help="a teacher's actions sampled from its action noise, as in training (default: its mean action)")
    ap.add_argument("--set", nargs="*", default=[], metavar="SECTION.KEY=VALUE",
                    help="teacher config overrides: the run's own --set that changes its actions (env.swing_fold)")
    args = ap.parse_args(argv)
    if args.student and args.stochastic:
        ap.error("--stochastic: a teacher's option (the student's loss is on its mean action; it has no learned noise)")
    torch.set_num_threads(args.threads)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.config is None:
        args.config = str(cfgmod.CONFIG_DIR / ("student.yaml" if args.student else "highlevel_run.yaml"))
    rows = [evaluate(pathlib.Path(args.checkpoint), pathlib.Path(args.config), t, args.trials, args.distance,
                     args.seconds, args.radius, student=args.student, difficulty=d, terrain_seed=args.terrain_seed,
                     tile_size=args.tile_size, overrides=args.set, stochastic=args.stochastic)
            for d in args.difficulty for t in args.terrains]
    (out / "metrics.json").write_text(json.dumps({"checkpoint": args.checkpoint, "protocol": vars(args), "terrains": rows}, indent=1))
    print(f"{'terrain':16s} {'difficulty':>10s} {'success':>9s} {'falls':>6s} {'time to goal [s]':>17s} {'speed [m/s]':>11s} {'CoT':>6s} "
          f"{'final distance [m]':>19s} {'paper (student, 1.0)':>21s}  falls after contact (front shank/hind shank/thigh/none)"
          "  fall causes (low/tilt/base contact)  standing short (heading error [deg])  loaded feet on an edge (front/hind)")
    fmt = lambda v, f: "-" if v is None else format(v, f)  # noqa: E731
    for r in rows:
        print(f"{r['terrain']:16s} {r['difficulty']:10.2f} {r['success']:4d}/{r['trials']:<4d} {r['falls']:6d} "
              f"{fmt(r['time_to_goal_s'], '.1f'):>17s} {fmt(r['approach_speed_m_s'], '.2f'):>11s} {fmt(r['cost_of_transport'], '.2f'):>6s} "
              f"{fmt(r['final_distance_m']['mean'], '.2f'):>19s} {PAPER[r['terrain']] if r['terrain'] in PAPER else '-':>17}/100  "
              + f"{'/'.join(str(r['falls_after_contact'][k]) for k in ('front_shank', 'hind_shank', 'thigh', 'none')):>56s}  "
              + f"{'/'.join(str(r['fall_causes'][k]) for k in ('low', 'tilt', 'base_contact')):>35s}  "
              + f"{r['standing_short']} ({fmt(r['standing_short_heading_error_deg'], '.0f')})  "
              + ("-" if r["loaded_feet_on_edge"] is None else "{front:.2f}/{hind:.2f}".format(**r["loaded_feet_on_edge"])))
    return 0


if __name__ == "__main__":
    sys.exit(main())
