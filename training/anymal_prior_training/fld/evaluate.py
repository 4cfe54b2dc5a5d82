"""Evaluate a trained FLD: numbers and the plots a person would rather look at.

  python -m anymal_prior_training.fld.evaluate --run runs/fld/synthetic_h31 [--data DIR]

Writes <run>/eval/: recon_<gait>.png (reconstruction vs ground truth per channel), latent_space.png
(f, a, b per latent channel coloured by gait), phase.png (phase over time), and metrics.json:
per-channel RMSE on held-out windows (physical units), the stride frequency the latent recovers vs
the clip's own (synthetic clips know theirs), and how separable the gaits are in (f, a, b).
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
import torch  # noqa: E402

from .data import all_windows, make_windows  # noqa: E402
from .train import load_clips, load_model  # noqa: E402


@torch.no_grad()
def holdout_rmse(model, ck, clips) -> tuple[dict[str, float], dict[str, float]]:
    """(RMSE per state channel in physical units, RMSE of the joint positions per gait [rad])."""
    cfg = ck["config"]
    w = make_windows(clips, tuple(ck["channels"]), ck["mean"], ck["std"], cfg["segment_length"],
                     cfg["propagation_horizon"], cfg["holdout_fraction"], "holdout")
    recon = torch.cat([model(w.inputs[i : i + 256], cfg["propagation_horizon"]) for i in range(0, len(w.inputs), 256)])
    err = (recon - w.targets).numpy() * ck["std"][None, None, :, None]  # physical units
    rmse = np.sqrt((err**2).mean(axis=(0, 1, 3)))
    joints = [k for k, c in enumerate(ck["channels"]) if c.startswith("joint_pos")]
    gait_of = np.array([clips[i].gait for i in w.clip_index])
    by_gait = {g: float(np.sqrt((err[gait_of == g][:, :, joints] ** 2).mean())) for g in sorted(set(gait_of))}
    return dict(zip(ck["channels"], rmse.astype(float).tolist())), by_gait


@torch.no_grad()
def per_frame(model, ck, clip) -> tuple[np.ndarray, np.ndarray]:
    """(params [W, C, 4] = phase, f, a, b; centre-frame reconstruction [W, D] in physical units)."""
    h = ck["config"]["segment_length"]
    x = all_windows(clip, tuple(ck["channels"]), ck["mean"], ck["std"], h)
    phase, f, a, b = model.encode(x)
    rec = model.decode(model.latent(phase, f, a, b))[:, :, h // 2].numpy() * ck["std"] + ck["mean"]
    return np.stack([phase.numpy() % 1.0, f.numpy(), a.numpy(), b.numpy()], -1), rec


def nearest_centroid_accuracy(feats: dict[str, np.ndarray]) -> float:
    """Gaits as classes, (f, a, b) of all channels as features; centroids from even windows, tested on odd."""
    x_tr = {g: v[::2] for g, v in feats.items()}
    mu, sd = np.concatenate(list(x_tr.values())).mean(0), np.concatenate(list(x_tr.values())).std(0) + 1e-9
    cent = {g: ((v - mu) / sd).mean(0) for g, v in x_tr.items()}
    hits = total = 0
    for g, v in feats.items():
        z = (v[1::2] - mu) / sd
        names = list(cent)
        d = np.stack([np.linalg.norm(z - cent[n], axis=1) for n in names], 1)
        hits += int((np.array(names)[d.argmin(1)] == g).sum())
        total += len(z)
    return hits / max(total, 1)


def evaluate(run: pathlib.Path, data: str | None = None, seconds: float = 8.0) -> dict:
    model, ck = load_model(run / "fld.pt")
    clips = load_clips(data, seconds)
    out = run / "eval"
    out.mkdir(exist_ok=True)
    synthetic = any(c.synthetic for c in clips)
    tag = " (SYNTHETIC gait library)" if synthetic else ""
    h = ck["config"]["segment_length"]
    per_channel, per_gait = holdout_rmse(model, ck, clips)
    metrics: dict = {"segment_length": h, "holdout_rmse": per_channel, "holdout_joint_rmse_by_gait": per_gait,
                     "synthetic": synthetic}
    params, freq_err, feats = {}, {}, {}
    for c in clips:
        p, rec = per_frame(model, ck, c)
        params[c.name] = (c, p, rec)
        feats.setdefault(c.gait, []).append(p[..., 1:].reshape(len(p), -1))
        true_f = c.extra.get("frequency")
        if true_f:
            # the stride frequency shows as the dominant latent frequency (or a harmonic of it)
            dom = np.median(p[:, :, 1], axis=0)
            freq_err[c.name] = {"true_hz": true_f, "latent_hz": dom.round(3).tolist()}
    metrics["frequency"] = freq_err
    metrics["gait_separability_nearest_centroid"] = nearest_centroid_accuracy({g: np.concatenate(v) for g, v in feats.items()})
    channels = ck["channels"]
    # reconstruction vs ground truth, one clip per gait (the middle speed)
    for gait in sorted({c.gait for c in clips}):
        names = [n for n, (c, _, _) in params.items() if c.gait == gait]
        c, p, rec = params[names[len(names) // 2]]
        truth = c.state(tuple(channels))[h // 2 : h // 2 + len(rec)]
        cols = 4
        rows = int(np.ceil(len(channels) / cols))
        fig, axes = plt.subplots(rows, cols, figsize=(16, 2.2 * rows), sharex=True)
        t = np.arange(len(rec)) / c.fps
        for k, ax in enumerate(axes.ravel()):
            if k >= len(channels):
                ax.axis("off")
                continue
            ax.plot(t, truth[:, k], "k--", lw=1, label="reference")
            ax.plot(t, rec[:, k], "C1", lw=1, label="FLD reconstruction")
            ax.set_title(channels[k], fontsize=8)
        axes.ravel()[0].legend(fontsize=7)
        fig.suptitle(f"{c.name}: reconstruction vs ground truth, segment {h}{tag}")
        fig.tight_layout()
        fig.savefig(out / f"recon_{gait}.png", dpi=80)
        plt.close(fig)
    # latent space
    nch = ck["config"]["latent_channels"]
    fig, axes = plt.subplots(2, nch, figsize=(4 * nch, 7))
    gaits = sorted({c.gait for c in clips})
    for gi, gait in enumerate(gaits):
        p = np.concatenate([pp for c, pp, _ in params.values() if c.gait == gait])
        for ch in range(nch):
            axes[0, ch].scatter(p[:, ch, 1], p[:, ch, 2], s=2, color=f"C{gi}", label=gait)
            axes[1, ch].scatter(p[:, ch, 2], p[:, ch, 3], s=2, color=f"C{gi}", label=gait)
    for ch in range(nch):
        axes[0, ch].set(xlabel="frequency f [Hz]", ylabel="amplitude a", title=f"latent channel {ch}")
        axes[1, ch].set(xlabel="amplitude a", ylabel="offset b")
    axes[0, 0].legend(markerscale=5)
    fig.suptitle(f"FLD latent parameters by gait{tag}")
    fig.tight_layout()
    fig.savefig(out / "latent_space.png", dpi=80)
    plt.close(fig)
    # latent space by motion type and by the reference's yaw rate (the steering the prior must carry)
    kinds = sorted({(c.extra or {}).get("kind", "") or "forward" for c, _, _ in params.values()})
    fig, axes = plt.subplots(2, nch, figsize=(4 * nch, 7))
    for ki, kind in enumerate(kinds):
        p = np.concatenate([pp for c, pp, _ in params.values() if ((c.extra or {}).get("kind", "") or "forward") == kind])
        for ch in range(nch):
            axes[0, ch].scatter(p[:, ch, 1], p[:, ch, 3], s=2, color=f"C{ki % 10}", label=kind)
    yaw = np.concatenate([np.full(len(pp), c.base_ang_vel[:, 2].mean()) for c, pp, _ in params.values()])
    allp = np.concatenate([pp for _, pp, _ in params.values()])
    for ch in range(nch):
        sc = axes[1, ch].scatter(allp[:, ch, 2], allp[:, ch, 3], s=2, c=yaw, cmap="coolwarm", vmin=-1.2, vmax=1.2)
        axes[0, ch].set(xlabel="frequency f [Hz]", ylabel="offset b", title=f"latent channel {ch}: by motion type")
        axes[1, ch].set(xlabel="amplitude a", ylabel="offset b", title="by reference yaw rate")
    fig.colorbar(sc, ax=axes[1, :].tolist(), label="yaw rate [rad/s]")
    axes[0, 0].legend(markerscale=5, fontsize=7)
    fig.suptitle(f"FLD latent parameters by motion type and yaw rate{tag}")
    fig.savefig(out / "latent_space_motion.png", dpi=80)
    plt.close(fig)
    # can the latent tell left from right? nearest centroid on (f, a, b) of the turning clips
    turn = {}
    for c, pp, _ in params.values():
        w = float(c.base_ang_vel[:, 2].mean())
        if abs(w) > 0.1:
            turn.setdefault("left" if w > 0 else "right", []).append(pp[..., 1:].reshape(len(pp), -1))
    if len(turn) == 2:
        metrics["yaw_sign_separability_nearest_centroid"] = nearest_centroid_accuracy({k: np.concatenate(v) for k, v in turn.items()})
    # phase over time
    fig, axes = plt.subplots(len(gaits), 1, figsize=(10, 2.2 * len(gaits)), sharex=True, squeeze=False)
    for gi, gait in enumerate(gaits):
        names = [n for n, (c, _, _) in params.items() if c.gait == gait]
        c, p, _ = params[names[len(names) // 2]]
        t = np.arange(len(p)) / c.fps
        for ch in range(nch):
            axes[gi, 0].plot(t, p[:, ch, 0], lw=1, label=f"channel {ch}")
        axes[gi, 0].set(ylabel="phase [cycles]", title=c.name)
    axes[0, 0].legend(fontsize=7, ncol=nch)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(f"FLD phase over time{tag}")
    fig.tight_layout()
    fig.savefig(out / "phase.png", dpi=80)
    plt.close(fig)
    (out / "metrics.json").write_text(json.dumps(metrics, indent=1))
    return metrics


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", required=True)
    ap.add_argument("--data", default=None)
    ap.add_argument("--seconds", type=float, default=8.0)
    args = ap.parse_args(argv)
    m = evaluate(pathlib.Path(args.run), args.data, args.seconds)
    rm = m["holdout_rmse"]
    print(f"segment {m['segment_length']}: held-out RMSE mean {np.mean(list(rm.values())):.4f}; "
          f"gait separability {m['gait_separability_nearest_centroid']:.3f}")
    for k, v in rm.items():
        print(f"  {k:24s} {v:.4f}")
    print("  joint-position RMSE by gait [rad]: " + ", ".join(f"{g} {v:.4f}" for g, v in m["holdout_joint_rmse_by_gait"].items()))
    for name, fr in m["frequency"].items():
        print(f"  {name:28s} stride {fr['true_hz']:.2f} Hz, latent {fr['latent_hz']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
