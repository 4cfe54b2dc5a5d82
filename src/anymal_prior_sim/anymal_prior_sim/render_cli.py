"""Render the robot on a terrain to PNG (and optionally MP4), standing under default targets."""

from __future__ import annotations

import argparse
import sys

from .render import SceneRenderer, VideoWriter, save_png
from .simulator import SimConfig, Simulator
from .terrain import TERRAIN_NAMES


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--terrain", choices=TERRAIN_NAMES, default="mixed")
    ap.add_argument("--difficulty", type=float, default=0.5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--seconds", type=float, default=1.0, help="simulated time before the picture")
    ap.add_argument("--png", default="render.png")
    ap.add_argument("--mp4", default="", help="also write a video of the whole run")
    ap.add_argument("--overview", action="store_true", help="camera far out, to show the whole course")
    args = ap.parse_args(argv)
    sim = Simulator(SimConfig(terrain=args.terrain, difficulty=args.difficulty, seed=args.seed))
    r = SceneRenderer(sim.model, distance=18.0 if args.overview else 3.5, elevation=-35.0 if args.overview else -25.0)
    video = VideoWriter(args.mp4, 25) if args.mp4 else None
    steps = int(round(args.seconds / sim.config.timing.control_dt))
    for k in range(steps):
        sim.step_control()
        if video and k % 2 == 0:
            video.add(r.frame(sim.data))
    save_png(args.png, r.frame(sim.data))
    if video:
        video.close()
    r.close()
    print(f"wrote {args.png}" + (f" and {args.mp4}" if video else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
