"""The teacher's curriculum against training wall time, from its runs' rsl-rl logs in order.

  python -m anymal_prior_training.teacher_progress training/artifacts/teacher/logs/s15a.log.gz ... --out progress.png

Each log is one run resumed from the last; wall time adds up across them. Plots the mean
curriculum level of each terrain type (0: easiest; the top level is the paper's difficulty 1.0), the share of
goal intervals that ended within the reach radius and the fall rate of ended episodes, smoothed;
prints the last values.
"""

from __future__ import annotations

import argparse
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
    args = ap.parse_args(argv)
    runs = [parse(pathlib.Path(p)) for p in args.logs]
    offset, parts = 0.0, []
    for r in runs:
        if len(r["elapsed"]):
            parts.append({k: v for k, v in r.items()} | {"wall": r["elapsed"] + offset})
            offset += r["elapsed"][-1]
    run = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    hours = run["wall"] / 3600
    k = np.ones(args.smooth) / args.smooth

    def smooth(v):
        v = np.where(np.isfinite(v), v, np.nan)
        ok = np.isfinite(v)
        fill = np.interp(np.arange(len(v)), np.flatnonzero(ok), v[ok]) if ok.any() else v
        return np.convolve(fill, k, mode="same")

    fig, axes = plt.subplots(1, 2, figsize=(12, 4))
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
    fig.tight_layout()
    print(f"{len(hours)} iterations, {hours[-1]:.2f} h; last {args.smooth}: reached {np.nanmean(run['reached'][-args.smooth:]):.2f}, "
          f"falls {np.nanmean(run['fall'][-args.smooth:]):.2f}")
    if args.out:
        fig.savefig(args.out, dpi=80)
    return 0


if __name__ == "__main__":
    sys.exit(main())
