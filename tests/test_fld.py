"""FLD: FFT parameter extraction, latent propagation, the latent interface, a short training run."""

import math
import pathlib

import numpy as np
import pytest
import torch

from anymal_prior_sim.params import ConfigError
from anymal_prior_training import config as cfgmod
from anymal_prior_training.fld.evaluate import nearest_centroid_accuracy, per_frame
from anymal_prior_policy.latent import STILL_AMPLITUDE, LatentParams
from anymal_prior_training.fld.model import FLD, fft_params
from anymal_prior_training.fld.train import SCHEMA, load_model, train
from anymal_prior_training.lowlevel import DEFAULT_FLD
from anymal_prior_training.motion import gaits

SHIPPED = pathlib.Path(__file__).resolve().parents[1] / "training" / "artifacts" / "fld_synthetic_h31"


@pytest.mark.parametrize("k, amp, off", [(1, 0.7, 0.2), (2, 1.5, -0.4), (5, 0.05, 3.0)])
def test_fft_recovers_frequency_amplitude_offset(k, amp, off):
    h, dt = 31, 0.02
    f_true = k / (h * dt)  # on an FFT bin
    t = torch.arange(h, dtype=torch.float64) * dt
    z = (amp * torch.sin(2 * math.pi * f_true * t + 0.3) + off)[None, None]
    f, a, b = fft_params(z, dt)
    assert f.item() == pytest.approx(f_true, rel=1e-9)
    assert a.item() == pytest.approx(amp, rel=1e-9)
    assert b.item() == pytest.approx(off, rel=1e-9, abs=1e-12)


def test_propagation_is_a_phase_advance():
    m = FLD(21, 31, 4, 8, 0.02)
    phase, f = torch.rand(3, 4), 1 + torch.rand(3, 4)
    a, b = torch.rand(3, 4), torch.rand(3, 4)
    shifted = m.latent(phase, f, a, b, torch.arange(6))
    for i in range(6):
        torch.testing.assert_close(shifted[:, i], m.latent(phase + i * f * 0.02, f, a, b))


def test_latent_interface_round_trip_and_advance():
    p = LatentParams(np.array([0.9, 0.1]), np.array([2.0, 1.0]), np.array([0.5, 0.2]), np.array([0.0, 1.0]))
    cmd = p.command()
    assert cmd.shape == (8,) and list(cmd[:4]) == [0.9, 2.0, 0.5, 0.0]
    back = LatentParams.from_command(cmd, 2)
    np.testing.assert_allclose(back.advance(0.02, 5).phase, [(0.9 + 0.2) % 1.0, 0.2])
    obs = p.observation(np.zeros((3, 2)), np.ones((3, 2)))
    assert obs.shape == (10,)
    np.testing.assert_allclose(obs[:5], [np.sin(2 * np.pi * 0.9), np.cos(2 * np.pi * 0.9), 2.0, 0.5, 0.0])
    with pytest.raises(ValueError, match="7 values, expected 4 x 2"):
        LatentParams.from_command(np.zeros(7), 2)


def test_a_channel_without_amplitude_is_observed_at_frequency_zero():
    mean, std = np.full((3, 2), 0.5), np.full((3, 2), 2.0)
    still = LatentParams(np.array([0.3, 0.3]), np.array([13.6, 1.2]), np.array([3e-8, 0.5]), np.array([0.1, 0.2]))
    started = LatentParams(still.phase, np.array([0.0, 1.2]), still.amplitude, still.offset)
    np.testing.assert_array_equal(still.observation(mean, std), started.observation(mean, std))
    assert still.observation(mean, std)[2] == pytest.approx((0.0 - 0.5) / 2.0)
    moving = LatentParams(still.phase, still.frequency, np.array([2 * STILL_AMPLITUDE, 0.5]), still.offset)
    assert moving.observation(mean, std)[2] == pytest.approx((13.6 - 0.5) / 2.0)  # a moving channel keeps its f
    assert still.frequency[0] == 13.6  # the latent itself (what propagates) is not changed


def test_a_short_training_run_lowers_the_loss(tmp_path):
    cfg = cfgmod.load(cfgmod.CONFIG_DIR / "fld.yaml", SCHEMA,
                      {"epochs": 6, "propagation_horizon": 4, "hidden_channels": 16, "window_stride": 8,
                       "num_mini_batches": 4, "learning_rate": 3e-3})
    clips = [gaits.generate(g, 1.0, seconds=4.0) for g in ("walk", "trot")]
    m = train(cfg, clips, tmp_path, progress=False)
    assert m["loss_train_last"] < 0.7 * m["loss_train_first"]
    model, ck = load_model(tmp_path / "fld.pt")
    assert ck["channels"][0] == "base_lin_vel_x" and len(ck["channels"]) == 21
    params, rec = per_frame(model, ck, clips[0])
    assert params.shape == (clips[0].num_frames - 30, 4, 4) and np.isfinite(rec).all()
    assert (tmp_path / "latents.npz").exists() and (tmp_path / "tb").is_dir()


def test_config_errors_name_the_key():
    with pytest.raises(ConfigError, match=r"'segment_length': expected int in \[3, 501\], got 1"):
        cfgmod.load(cfgmod.CONFIG_DIR / "fld.yaml", SCHEMA, {"segment_length": 1})
    with pytest.raises(ConfigError, match="unknown parameter"):
        cfgmod.load(cfgmod.CONFIG_DIR / "fld.yaml", SCHEMA, {"segment_lenght": 31})


@pytest.mark.skipif(not (SHIPPED / "fld.pt").exists(), reason="no shipped FLD model")
def test_shipped_model_separates_the_gaits():
    model, ck = load_model(SHIPPED / "fld.pt")
    feats = {}
    for g in gaits.DOG_GAITS:
        c = gaits.generate(g, 1.0, seconds=3.0)
        p, _ = per_frame(model, ck, c)
        feats[g] = p[..., 1:].reshape(len(p), -1)
    assert nearest_centroid_accuracy(feats) > 0.95


STEER = DEFAULT_FLD  # the FLD the shipped prior is trained on


def test_shipped_steering_model_tells_left_from_right():
    """The FLD the prior is trained on must carry the turning direction in (f, a, b)."""
    model, ck = load_model(STEER / "fld.pt")
    feats = {}
    for side, wz in (("left", 0.6), ("right", -0.6)):
        c = gaits.motion("walk", 0.0, 0.0, wz, seconds=4.0, kind="turn")
        p, _ = per_frame(model, ck, c)
        feats[side] = p[..., 1:].reshape(len(p), -1)
    assert nearest_centroid_accuracy(feats) > 0.85
