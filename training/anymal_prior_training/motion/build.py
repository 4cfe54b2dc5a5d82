"""Build a motion dataset directory of 50 Hz clips (the format of ``clip.py``).

  python -m anymal_prior_training.motion.build --out data/motions/synthetic            # built-in gaits (SYNTHETIC)
  python -m anymal_prior_training.motion.build --out data/motions/peng --peng-json DIR  # fetched Peng clips
"""

from __future__ import annotations

import argparse
import pathlib
import sys

from . import clip as C
from . import gaits
from .importers import load_peng_json

# Peng et al.'s clip -> (gait label, motion kind) for the steerable library's vocabulary
PENG_CLIPS = {"dog_pace": ("pace", "forward"), "dog_trot": ("trot", "forward"), "dog_spin": ("trot", "turn"),
              "turn": ("walk", "turn"), "hopturn": ("hop", "turn"), "sidesteps": ("walk", "sideways"),
              "dog_backwards_pace": ("pace", "backward"), "dog_backwards_trot": ("trot", "backward"),
              "inplace_steps": ("walk", "in_place")}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--peng-json", default=None, help="folder of fetched Peng clips (see motion.fetch)")
    ap.add_argument("--seconds", type=float, default=4.0, help="length of each synthetic clip")
    args = ap.parse_args(argv)
    out = pathlib.Path(args.out)
    if args.peng_json:
        clips = []
        for f in sorted(pathlib.Path(args.peng_json).glob("*.txt")):
            if f.stem not in PENG_CLIPS:
                print(f"skipping {f.name} (not one of {', '.join(PENG_CLIPS)})")
                continue
            gait, kind = PENG_CLIPS[f.stem]
            c = load_peng_json(f, gait)
            c.extra = dict(c.extra or {}, kind=kind, peak_joint_speed=float(abs(c.joint_vel).max()))
            clips.append(c)
    else:
        clips = gaits.library(args.seconds)
    for c in clips:
        C.save(c, out / f"{c.name}.npz")
        tag = " (SYNTHETIC)" if c.synthetic else ""
        peak = float(abs(c.joint_vel).max())
        note = "" if gaits.feasible(c) else f"  peak joint speed {peak:.1f} rad/s > 0.9 x {gaits.R.VELOCITY_LIMIT}: beyond the motors"
        print(f"{c.name:32s} {c.gait:8s} {c.num_frames:4d} frames{tag}{note}")
    print(f"wrote {len(clips)} clips to {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
