"""Six evenly spaced frames of a video side by side in one PNG (a glance at a run without a player).

  python scripts/frame_strip.py run.mp4 strip.png [--frames 6]
"""

from __future__ import annotations

import argparse
import sys

import imageio.v3 as iio
import numpy as np


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("video")
    ap.add_argument("png")
    ap.add_argument("--frames", type=int, default=6)
    args = ap.parse_args()
    frames = np.stack(list(iio.imiter(args.video)))
    if not len(frames):
        print(f"{args.video}: no frames", file=sys.stderr)
        return 1
    pick = np.linspace(0, len(frames) - 1, args.frames).round().astype(int)
    strip = np.concatenate([frames[i][::2, ::2] for i in pick], axis=1)
    iio.imwrite(args.png, strip)
    return 0


if __name__ == "__main__":
    sys.exit(main())
