"""Training windows for FLD: normalised state segments of H + N frames from the clips."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ..motion.clip import STATE_CHANNELS, MotionClip


@dataclass
class Windows:
    inputs: torch.Tensor     # [W, D, H] first window of each sample
    targets: torch.Tensor    # [W, N+1, D, H] the windows shifted by 0..N
    clip_index: np.ndarray   # [W]
    start: np.ndarray        # [W] first frame


def resolve_channels(spec) -> tuple[str, ...]:
    return STATE_CHANNELS if spec == "paper" else tuple(spec)


def normalisation(clips: list[MotionClip], channels: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    s = np.concatenate([c.state(channels) for c in clips])
    return s.mean(0), np.maximum(s.std(0), 1e-3)  # constant channels (e.g. gravity z) stay finite


def make_windows(clips: list[MotionClip], channels: tuple[str, ...], mean: np.ndarray, std: np.ndarray, h: int,
                 n: int, holdout_fraction: float, part: str, stride: int = 1) -> Windows:
    """``part`` 'train': windows entirely before each clip's held-out tail; 'holdout': inside it."""
    ins, tgts, ci, st = [], [], [], []
    for k, c in enumerate(clips):
        s = ((c.state(channels) - mean) / std).astype(np.float32)
        t = len(s)
        cut = int(round(t * (1 - holdout_fraction)))
        lo, hi = (0, cut) if part == "train" else (cut, t)
        for start in range(lo, hi - (h + n) + 1, stride):
            seg = s[start : start + h + n]
            tg = np.stack([seg[i : i + h].T for i in range(n + 1)])
            ins.append(tg[0])
            tgts.append(tg)
            ci.append(k)
            st.append(start)
    if not ins:
        raise ValueError(f"no {part} windows: clips need >= {h + n} frames in that part")
    return Windows(torch.from_numpy(np.stack(ins)), torch.from_numpy(np.stack(tgts)), np.array(ci), np.array(st))


def all_windows(clip: MotionClip, channels, mean, std, h: int) -> torch.Tensor:
    """Every window of a clip [T - H + 1, D, H] (for per-frame latent parameters)."""
    s = ((clip.state(channels) - mean) / std).astype(np.float32)
    return torch.from_numpy(np.stack([s[i : i + h].T for i in range(len(s) - h + 1)]))
