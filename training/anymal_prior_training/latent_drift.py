"""How far a propagated latent drifts from its motion, with the encoder's FFT frequencies held and
with the clip's phase rate (``MotionLibrary.start_latent``). No policy: latents only.

  python -m anymal_prior_training.latent_drift --data data/motions/synthetic_steer [--fld RUN]

The first column is the per-frame floor: the decoder's joint positions from the encoder's latent of
every frame against that frame, which is what the FLD can tell the policy at best; comparing it
between FLD runs (``--fld``) compares segment lengths without training a policy on each.

Per library motion, a latent is started at frame 0 and propagated for ``--seconds`` (phase += f dt,
f, a, b held, no noise); each step the reference frame is the one whose encoded phases it names
(``MotionLibrary.match_phase``, as in training), and the FLD decoder's joint positions from the
latent are compared with that frame's (RMSE after the first second). This is the evaluation's
``latent_floor_rad`` for the propagated latent, without a robot in the loop.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from anymal_prior_policy.latent import propagate

from .lowlevel import DEFAULT_FLD, make_library


def drift(lib, clip: int, frequency: np.ndarray, seconds: float, dt: float) -> float:
    lat = lib.start_latent(np.array([clip]), np.array([0]))
    lat.frequency = frequency[None].copy()
    frame, errs = np.array([0]), []
    for t in range(int(round(seconds / dt))):
        lat = propagate(lat, dt)
        frame = lib.match_phase(np.array([clip]), frame + 1, lat.phase, lat.amplitude)
        if t * dt >= 1.0:
            errs.append(lib.decoded_joint_pos(lat) - lib.reference(np.array([clip]), frame)["joint_pos"])
    return float(np.sqrt(np.mean(np.square(errs))))


def per_frame(lib, clip: int) -> float:
    frames = np.arange(lib.period[clip])
    clips = np.full_like(frames, clip)
    err = lib.decoded_joint_pos(lib.latent_at(clips, frames)) - lib.reference(clips, frames)["joint_pos"]
    return float(np.sqrt(np.mean(np.square(err))))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=None, help="motion clips folder, as eval_lowlevel takes it")
    ap.add_argument("--fld", type=Path, default=DEFAULT_FLD, help="FLD run folder (fld.pt); default: the shipped one")
    ap.add_argument("--seconds", type=float, default=10.0)
    args = ap.parse_args(argv)
    lib = make_library(args.fld, args.data)
    dt = 1.0 / lib.clips[0].fps
    print("motion | decoder vs frame [rad]: per-frame latent | propagated, FFT frequencies held / phase rate")
    for k, name in enumerate(lib.names):
        fft = lib.latent_at(np.array([k]), np.array([0])).frequency[0]
        print(f"{name:50s} {per_frame(lib, k):.3f} | {drift(lib, k, fft, args.seconds, dt):.3f} / {drift(lib, k, lib.phase_rate[k], args.seconds, dt):.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
