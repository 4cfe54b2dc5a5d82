"""The teacher's curriculum against training wall time, from its runs' rsl-rl logs in order.

  python -m anymal_prior_training.teacher_progress training/artifacts/teacher/logs/s15a.log.gz ... --out progress.png

Each log is one run resumed from the last; wall time adds up across them. Plots the mean
curriculum level of each terrain type (0: easiest; the top level is the paper's difficulty 1.0), the share of
goal intervals that ended within the reach radius and the fall rate of ended episodes, smoothed;
prints the last values.

``--evals ITER=METRICS ...`` adds the evaluation's goal success against the same wall time: each
``eval_highlevel`` metrics.json of the checkpoint at iteration ITER, the goals reached of the
trials at each difficulty it holds (all terrain types together), placed at the wall time when the
logs first reached ITER; one line per difficulty, and a table printed.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .compare_runs import parse  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("logs", nargs="+")
    ap.add_argument("--out", default=None)
    ap.add_argument("--smooth", type=int, default=20)
    ap.add_argument("--evals", nargs="*", default=[], metavar="ITER=METRICS",
                    help="eval_highlevel metrics.json of the checkpoint at iteration ITER")
    args = ap.parse_args(argv)
    evals = merge_evals([parse_eval(item) for item in args.evals])
    runs = [parse(pathlib.Path(p)) for p in args.logs]
    offset, parts = 0.0, []
    for r in runs:
        if len(r["elapsed"]):
            parts.append({k: v for k, v in r.items()} | {"wall": r["elapsed"] + offset})
            offset += r["elapsed"][-1]
    run = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    hours = run["wall"] / 3600
    width = max(1, min(args.smooth, len(hours)))  # a window longer than the logs would lengthen the curve
    k = np.ones(width) / width

    def smooth(v):
        v = np.where(np.isfinite(v), v, np.nan)
        ok = np.isfinite(v)
        fill = np.interp(np.arange(len(v)), np.flatnonzero(ok), v[ok]) if ok.any() else v
        return np.convolve(fill, k, mode="same")

    fig, axes = plt.subplots(1, 3 if evals else 2, figsize=(18 if evals else 12, 4))
    levels = sorted(key for key in run if key.startswith("level/"))
    for key in levels:
        axes[0].plot(hours, smooth(run[key]), label=key.split("/")[1])
        print(f"{key.split('/')[1]:16s} mean level {np.nanmean(run[key][-args.smooth:]):.2f}")
    axes[0].set(xlabel="training wall time [h]", ylabel="mean curriculum level", title="terrain curriculum (top level = difficulty 1.0)")
    axes[0].legend(fontsize=7)
    axes[1].plot(hours, smooth(run["reached"]), label="goals reached (of intervals ended)")
    axes[1].plot(hours, smooth(run["fall"]), label="falls (of episodes ended)")
    axes[1].set(xlabel="training wall time [h]", ylabel="share", ylim=(0, 1), title="goals and falls in training")
    axes[1].legend(fontsize=8)
    if evals:
        plot_evals(axes[2], evals, run["iteration"], hours)
    fig.tight_layout()
    print(f"{len(hours)} iterations, {hours[-1]:.2f} h; last {args.smooth}: reached {np.nanmean(run['reached'][-args.smooth:]):.2f}, "
          f"falls {np.nanmean(run['fall'][-args.smooth:]):.2f}")
    if args.out:
        fig.savefig(args.out, dpi=80)
    return 0


def parse_eval(item: str) -> tuple[int, dict[float, tuple[int, int]]]:
    """``ITER=METRICS`` -> (ITER, {difficulty: (goals reached, trials)}) over the file's terrain types."""
    it, sep, path = item.partition("=")
    if not sep or not it.strip().isdigit():
        raise SystemExit(f"--evals: expected ITER=METRICS (an iteration and an eval_highlevel metrics.json), got {item!r}")
    rows = json.loads(pathlib.Path(path).read_text())["terrains"]
    out: dict[float, list[int]] = {}
    for r in rows:
        acc = out.setdefault(float(r["difficulty"]), [0, 0])
        acc[0] += int(r["success"])
        acc[1] += int(r["trials"])
    return int(it), {d: (s, n) for d, (s, n) in sorted(out.items())}


def merge_evals(evals: list) -> list:
    """Several files of one iteration (the paper's protocol and lower levels) join; where two hold
    the same difficulty, the one with more trials counts (one measurement a point, the most precise)."""
    merged: dict[int, dict[float, tuple[int, int]]] = {}
    for it, by_difficulty in evals:
        for d, (s, n) in by_difficulty.items():
            have = merged.setdefault(it, {}).get(d)
            if have is None or n > have[1]:
                merged[it][d] = (s, n)
    return [(it, dict(sorted(by.items()))) for it, by in sorted(merged.items())]


def plot_evals(ax, evals: list, iterations: np.ndarray, hours: np.ndarray) -> None:
    """Goal success at each evaluated checkpoint against the wall time when training first reached it."""
    points: dict[float, list[tuple[float, float]]] = {}
    print(f"{'iteration':>9s} {'wall [h]':>8s}  goals reached of trials, by difficulty")
    for it, by_difficulty in sorted(evals):
        reached = np.flatnonzero(iterations >= it)
        if not len(reached):
            raise SystemExit(f"--evals: iteration {it} lies beyond the logs (last {int(np.nanmax(iterations))})")
        h = float(hours[reached[0]])
        print(f"{it:9d} {h:8.2f}  " + ", ".join(f"{d:g}: {s}/{n}" for d, (s, n) in by_difficulty.items()))
        for d, (s, n) in by_difficulty.items():
            points.setdefault(d, []).append((h, s / n))
    for d, pts in sorted(points.items()):
        x, y = zip(*pts)
        ax.plot(x, y, marker="o", label=f"difficulty {d:g}")
    ax.set(xlabel="training wall time [h]", ylabel="goals reached (all terrain types)", ylim=(0, 1),
           title="evaluation: goal success")
    ax.legend(fontsize=8)


if __name__ == "__main__":
    sys.exit(main())
