"""Train FLD on a motion dataset.

  python -m anymal_prior_training.fld.train --out runs/fld/synthetic            # built-in gaits (SYNTHETIC)
  python -m anymal_prior_training.fld.train --data data/motions/peng --out runs/fld/peng

Writes <out>/fld.pt (weights, config, state channels, normalisation), <out>/latents.npz (per-clip,
per-frame phase/frequency/amplitude/offset), <out>/metrics.json and TensorBoard logs in <out>/tb.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time

import numpy as np
import torch
from tqdm import tqdm

from anymal_prior_sim.params import Spec

from .. import config as cfgmod
from ..checkpoints import CheckpointError, load_checkpoint
from ..motion import clip as C
from ..motion import gaits
from .data import all_windows, make_windows, normalisation, resolve_channels
from .model import FLD, fld_loss

SCHEMA = {
    "step_time_s": Spec(float, 1e-4, 1.0),
    "latent_channels": Spec(int, 1, 64),
    "propagation_horizon": Spec(int, 0, 500),
    "segment_length": Spec(int, 3, 501),
    "propagation_decay": Spec(float, 0.0, 1.0),
    "learning_rate": Spec(float, 1e-7, 1.0),
    "weight_decay": Spec(float, 0.0, 1.0),
    "num_mini_batches": Spec(int, 1, 10000),
    "hidden_channels": Spec(int, 1, 1024),
    "state_channels": Spec(object),
    "epochs": Spec(int, 1, 1_000_000),
    "holdout_fraction": Spec(float, 0.0, 0.9),
    "window_stride": Spec(int, 1, 1000),
    "seed": Spec(int, 0, 2**31 - 1),
}
FORMAT = "anymal_prior.fld/1"


def train(cfg: dict, clips: list[C.MotionClip], out: pathlib.Path, progress: bool = True) -> dict:
    torch.manual_seed(cfg["seed"])
    out.mkdir(parents=True, exist_ok=True)
    channels = resolve_channels(cfg["state_channels"])
    mean, std = normalisation(clips, channels)
    h, n = cfg["segment_length"], cfg["propagation_horizon"]
    tr = make_windows(clips, channels, mean, std, h, n, cfg["holdout_fraction"], "train", cfg["window_stride"])
    ho = make_windows(clips, channels, mean, std, h, n, cfg["holdout_fraction"], "holdout") \
        if cfg["holdout_fraction"] > 0 else None
    model = FLD(len(channels), h, cfg["latent_channels"], cfg["hidden_channels"], cfg["step_time_s"])
    opt = torch.optim.Adam(model.parameters(), lr=cfg["learning_rate"], weight_decay=cfg["weight_decay"])
    from torch.utils.tensorboard import SummaryWriter

    tb = SummaryWriter(str(out / "tb"))
    history = {"train": [], "holdout": []}
    t0 = time.time()
    bar = tqdm(range(cfg["epochs"]), desc="FLD", disable=not progress)
    for epoch in bar:
        model.train()
        perm = torch.randperm(len(tr.inputs))
        losses = []
        for idx in torch.chunk(perm, cfg["num_mini_batches"]):
            loss = fld_loss(model(tr.inputs[idx], n), tr.targets[idx], cfg["propagation_decay"])
            opt.zero_grad()
            loss.backward()
            opt.step()
            losses.append(loss.item())
        history["train"].append(float(np.mean(losses)))
        tb.add_scalar("loss/train", history["train"][-1], epoch)
        if ho is not None and (epoch % 10 == 0 or epoch == cfg["epochs"] - 1):
            history["holdout"].append((epoch, holdout_loss(model, ho, n, cfg["propagation_decay"])))
            tb.add_scalar("loss/holdout", history["holdout"][-1][1], epoch)
        bar.set_postfix(loss=f"{history['train'][-1]:.4f}")
    wall = time.time() - t0
    tb.close()
    torch.save({"format": FORMAT, "state_dict": model.state_dict(), "config": cfg, "channels": list(channels),
                "mean": mean, "std": std}, out / "fld.pt")
    write_latents(model, clips, channels, mean, std, h, out / "latents.npz")
    metrics = {"train_wall_s": wall, "epochs": cfg["epochs"], "windows_train": len(tr.inputs),
               "windows_holdout": 0 if ho is None else len(ho.inputs), "loss_train_first": history["train"][0],
               "loss_train_last": history["train"][-1], "holdout": history["holdout"],
               "clips": [c.name for c in clips], "synthetic": any(c.synthetic for c in clips)}
    (out / "metrics.json").write_text(json.dumps(metrics, indent=1))
    return metrics


@torch.no_grad()
def holdout_loss(model: FLD, w, n: int, decay: float) -> float:
    model.eval()
    return float(np.mean([fld_loss(model(w.inputs[i : i + 256], n), w.targets[i : i + 256], decay).item()
                          for i in range(0, len(w.inputs), 256)]))


def load_model(path: str | pathlib.Path) -> tuple[FLD, dict]:
    ck = load_checkpoint(path, ("format", "state_dict", "config", "channels"))
    if ck.get("format") != FORMAT:
        raise ValueError(f"{path}: not an FLD checkpoint of format {FORMAT}")
    cfg = ck["config"]
    model = FLD(len(ck["channels"]), cfg["segment_length"], cfg["latent_channels"], cfg["hidden_channels"],
                cfg["step_time_s"])
    try:
        model.load_state_dict(ck["state_dict"])
    except RuntimeError as e:
        raise CheckpointError(f"{path}: weights do not fit the FLD its config describes ({str(e).splitlines()[0]})") from None
    model.eval()
    return model, ck


@torch.no_grad()
def write_latents(model: FLD, clips, channels, mean, std, h: int, path: pathlib.Path) -> None:
    model.eval()
    out = {}
    for c in clips:
        phase, f, a, b = model.encode(all_windows(c, channels, mean, std, h))
        out[c.name] = np.stack([phase.numpy() % 1.0, f.numpy(), a.numpy(), b.numpy()], -1)  # [W, C, 4]
    np.savez(path, gaits=json.dumps({c.name: c.gait for c in clips}), **out)


def load_clips(data: str | None, seconds: float) -> list[C.MotionClip]:
    return C.load_dir(data) if data else gaits.library(seconds)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(cfgmod.CONFIG_DIR / "fld.yaml"))
    ap.add_argument("--data", default=None, help="folder of .npz clips; default: the built-in SYNTHETIC gaits")
    ap.add_argument("--out", required=True)
    ap.add_argument("--epochs", type=int, default=None)
    ap.add_argument("--segment-length", type=int, default=None)
    ap.add_argument("--window-stride", type=int, default=None)
    ap.add_argument("--seconds", type=float, default=8.0, help="length of each synthetic clip")
    args = ap.parse_args(argv)
    over = {k: v for k, v in (("epochs", args.epochs), ("segment_length", args.segment_length),
                              ("window_stride", args.window_stride)) if v is not None}
    cfg = cfgmod.load(args.config, SCHEMA, over)
    clips = load_clips(args.data, args.seconds)
    m = train(cfg, clips, pathlib.Path(args.out))
    print(f"trained {m['epochs']} epochs in {m['train_wall_s']:.0f} s; loss {m['loss_train_first']:.4f} -> "
          f"{m['loss_train_last']:.4f}; holdout {m['holdout'][-1][1] if m['holdout'] else float('nan'):.4f}"
          + ("  (SYNTHETIC gait library)" if m["synthetic"] else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
