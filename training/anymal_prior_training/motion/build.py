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

PENG_GAITS = {"dog_pace": "pace", "dog_trot": "trot", "dog_spin": "spin", "dog_backwards_pace": "pace_backward",
              "dog_backwards_trot": "trot_backward"}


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
            gait = PENG_GAITS.get(f.stem, f.stem)
            clips.append(load_peng_json(f, gait))
    else:
        clips = gaits.library(args.seconds)
    for c in clips:
        C.save(c, out / f"{c.name}.npz")
        tag = " (SYNTHETIC)" if c.synthetic else ""
        print(f"{c.name:32s} {c.gait:8s} {c.num_frames:4d} frames{tag}")
    print(f"wrote {len(clips)} clips to {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
