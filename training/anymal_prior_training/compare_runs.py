"""Return against wall time for training runs, from rsl-rl's printed log (what decides PPO settings here).

  python -m anymal_prior_training.compare_runs runs/lowlevel/steer_e5.log runs/lowlevel/steer_e2.log --out plot.png
  python -m anymal_prior_training.compare_runs training/artifacts/student_wip/logs/s14c.log.gz --windows 0:50 1500:1600

Prints, per run, iterations done, mean collection and learning time per iteration, and the mean
reward and episode length reached at the same wall time as the shortest run; plots both curves.
``--windows A:B``: the mean reward (and, where the log has them, the distillation's behaviour loss,
the teacher's reached and fall rates, curriculum levels and the reward terms ``TERMS_SHOWN``) over logged iterations A to B-1 of
each run, as a Python slice (``--windows=-100:``: the last 100). Logs may be gzipped.
"""

from __future__ import annotations

import argparse
import gzip
import pathlib
import re
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from anymal_prior_sim.terrain import TILE_TYPES as TYPES  # noqa: E402

TERMS_SHOWN = ("heading_velocity", "feet_edge")
FIELDS = {"reward": r"Mean reward:\s+(-?[\d.]+)", "length": r"Mean episode length:\s+([\d.]+)",
          "collection": r"Collection time:\s+([\d.]+)s", "learning": r"Learning time:\s+([\d.]+)s",
          "elapsed": r"Time elapsed:\s+(\d+):(\d+):(\d+)"}
OPTIONAL = {"behavior": r"Mean behavior loss:\s+([\d.]+)",  # distillation's; NaN where absent
            "reconstruction": r"Mean reconstruction loss:\s+([\d.]+)",  # with student.reconstruction_weight > 0
            "reached": r"Episode/reached_rate:\s+([\d.]+)", "fall": r"Episode/fall_rate:\s+([\d.]+)",  # the teacher's
            **{f"level/{t}": rf"Curriculum/{t}:\s+([\d.]+)" for t in
               TYPES},
            # per-episode falls and per-goal reached shares by terrain type (logs from 2026-12-23 on)
            **{f"falls/{t}": rf"Falls/{t}:\s+([\d.]+)" for t in TYPES},
            **{f"reached/{t}": rf"Reached/{t}:\s+([\d.]+)" for t in TYPES},
            # reward terms a run's change is read against (weighted, per second of episode)
            **{f"term/{n}": rf"Episode_Reward/{n}:\s+(-?[\d.]+)" for n in TERMS_SHOWN}}

# what a window prints beside the mean reward, where the log has it: (key, label, decimals)
WINDOW_EXTRAS = [("behavior", "behaviour loss", 4), ("reconstruction", "reconstruction loss", 4),
                 ("reached", "reached", 2), ("fall", "falls", 2),
                 *((k, k, 2) for k in OPTIONAL if k.startswith(("level/", "falls/", "reached/", "term/")))]


def parse(path: pathlib.Path) -> dict[str, np.ndarray]:
    raw = gzip.decompress(path.read_bytes()) if path.suffix == ".gz" else path.read_bytes()
    text = raw.decode(errors="replace")
    blocks = text.split("Learning iteration")[1:]
    out: dict[str, list] = {k: [] for k in (*FIELDS, *OPTIONAL, "iteration")}
    for b in blocks:
        head = re.match(r"\D*(\d+)", b)  # "Learning iteration N/M": the run's own iteration count
        vals = {"iteration": float(head.group(1)) if head else float("nan")}
        for k, rx in FIELDS.items():
            m = re.search(rx, b)
            if m is None:
                break
            vals[k] = (int(m.group(1)) * 3600 + int(m.group(2)) * 60 + int(m.group(3))) if k == "elapsed" else float(m.group(1))
        else:
            for k, rx in OPTIONAL.items():
                m = re.search(rx, b)
                vals[k] = float(m.group(1)) if m else float("nan")
            for k, v in vals.items():
                out[k].append(v)
    arrays = {k: np.array(v, dtype=float) for k, v in out.items()}
    arrays["elapsed"] = running_time(arrays["elapsed"])
    return arrays


def running_time(elapsed: np.ndarray) -> np.ndarray:
    """Wall time that keeps adding up across restarts: a log that holds several runs, each resumed
    from the last (a process restarted mid-run), starts its clock again at each; each restart goes
    on from the time the run before it had reached."""
    out, offset = elapsed.astype(float).copy(), 0.0
    for i in range(1, len(out)):
        if elapsed[i] < elapsed[i - 1]:
            offset += elapsed[i - 1]
        out[i] = elapsed[i] + offset
    return out


def window(text: str) -> tuple[int | None, int | None]:
    """An ``A:B`` slice of logged iterations; a bare number is refused, as it is no slice (``-100``
    could mean the last 100 or the 100th from the end alone)."""
    parts = text.split(":")
    try:
        if len(parts) != 2:
            raise ValueError
        a, b = (int(x) if x.strip() else None for x in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--windows: expected A:B, a Python slice of integers (-100: for the last 100), got {text!r}") from None
    return a, b


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("logs", nargs="+")
    ap.add_argument("--out", default=None)
    ap.add_argument("--smooth", type=int, default=10)
    ap.add_argument("--windows", nargs="*", default=[], metavar="A:B", type=window,
                    help="logged iterations A..B-1, as Python slices (--windows=-100: for the last 100)")
    args = ap.parse_args(argv)
    runs = {pathlib.Path(p).stem: parse(pathlib.Path(p)) for p in args.logs}
    for name, r in runs.items():
        for a, b in args.windows:
            w = f"{'' if a is None else a}:{'' if b is None else b}"
            if a is not None and a >= len(r["reward"]):
                continue
            extra = "".join(f", {label} {np.nanmean(r[k][a:b]):.{digits}f}" for k, label, digits in WINDOW_EXTRAS
                            if np.isfinite(r[k][a:b]).any())
            print(f"{name} [{w}): mean reward {r['reward'][a:b].mean():.2f}{extra}")
    horizon = min(r["elapsed"][-1] for r in runs.values() if len(r["elapsed"]))
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for name, r in runs.items():
        k = np.ones(args.smooth) / args.smooth
        rew = np.convolve(r["reward"], k, mode="valid")
        ln = np.convolve(r["length"], k, mode="valid")
        t = r["elapsed"][args.smooth - 1:] / 60
        at = np.searchsorted(r["elapsed"], horizon)
        i = min(max(at - args.smooth // 2, 0), len(rew) - 1)
        print(f"{name}: {len(r['reward'])} iterations, collection {r['collection'].mean():.2f} s + learning "
              f"{r['learning'].mean():.2f} s per iteration; at {horizon / 60:.1f} min: mean reward {rew[i]:.2f}, "
              f"episode length {ln[i]:.0f} steps (smoothed over {args.smooth})")
        axes[0].plot(t, rew, label=name)
        axes[1].plot(t, ln, label=name)
    axes[0].set(xlabel="wall time [min]", ylabel="mean reward per episode", title="return against wall time")
    axes[1].set(xlabel="wall time [min]", ylabel="mean episode length [steps]", title="episode length")
    axes[0].legend()
    fig.tight_layout()
    if args.out:
        fig.savefig(args.out, dpi=80)
    return 0


if __name__ == "__main__":
    sys.exit(main())
