"""The evaluation's split of joint error into a held offset and the motion's own error."""

import numpy as np
import pytest

from anymal_prior_sim import robot as R
from anymal_prior_training.eval_lowlevel import SPLIT_KEYS, _error_split


def _rec(q: np.ndarray, ref: np.ndarray, dec: np.ndarray | None = None, sat: np.ndarray | None = None) -> dict:
    t = len(q)
    dec = np.full_like(q, np.nan) if dec is None else dec
    sat = np.zeros_like(q) if sat is None else sat
    return {"q": q[:, None], "q_ref": ref[:, None], "q_dec": dec[:, None], "saturated": sat[:, None],
            "fell": np.zeros((t, 1), bool)}


def test_an_offset_pose_is_bias_and_a_damped_swing_is_a_low_amplitude_ratio():
    t = np.arange(400) * 0.02
    ref = np.stack([0.3 * np.sin(2 * np.pi * t)] * 6 + [np.zeros_like(t)] * 6, -1)  # 6 moving, 6 still joints
    q = 0.5 * ref + 0.1  # half the swing, 0.1 rad off everywhere
    out = _error_split(_rec(q, ref), 0, settle=50)
    assert out["joint_bias_rad"] == pytest.approx(0.1, abs=1e-6)
    assert out["joint_amplitude_ratio"] == pytest.approx(0.5, abs=1e-6)  # still joints are left out
    swing = np.sqrt(((0.5 * ref[50:, :6]) ** 2).mean() * 6 / 12)
    assert out["joint_rmse_unbiased_rad"] == pytest.approx(swing, rel=1e-3)


def test_a_robot_that_fell_throughout_has_no_split():
    rec = _rec(np.zeros((100, 12)), np.zeros((100, 12)))
    rec["fell"][:] = True
    assert _error_split(rec, 0, settle=10)["joint_bias_rad"] is None


def test_the_latent_floor_is_the_decoders_distance_to_the_reference():
    t = np.arange(300) * 0.02
    ref = np.tile(0.3 * np.sin(2 * np.pi * t)[:, None], (1, 12))
    dec = ref + 0.05                    # what the latent says: 0.05 rad off the clip everywhere
    q = ref + 0.05 + 0.02 * np.cos(t)[:, None]
    out = _error_split(_rec(q, ref, dec), 0, settle=50)
    assert out["latent_floor_rad"] == pytest.approx(0.05, abs=1e-9)
    assert out["joint_rmse_to_decoded_rad"] == pytest.approx(np.sqrt(((0.02 * np.cos(t[50:])) ** 2).mean()), rel=1e-9)
    assert _error_split(_rec(q, ref), 0, settle=50)["latent_floor_rad"] is None  # no decoder: no floor


def test_saturation_and_peak_speed_are_measured_after_the_first_second():
    t = np.arange(300) * 0.02
    ref = np.tile(0.3 * np.sin(2 * np.pi * t)[:, None], (1, 12))  # peak 0.6 pi rad/s
    sat = np.zeros((300, 12))
    sat[:50] = 1.0          # clipped throughout the settling second: not counted
    sat[50:, 2] = 0.5       # one knee clipped on half its physics steps afterwards
    out = _error_split(_rec(ref, ref, sat=sat), 0, settle=50)
    assert out["torque_saturated"] == pytest.approx(0.5 / 12)
    assert out["torque_saturated_worst_joint"] == pytest.approx(0.5)
    assert out["reference_peak_joint_speed_ratio"] == pytest.approx(0.6 * np.pi / R.VELOCITY_LIMIT, rel=1e-2)
    assert out["peak_joint_speed_ratio"] == out["reference_peak_joint_speed_ratio"]
    assert tuple(out) == SPLIT_KEYS  # the keys a fallen robot gets as None are the same ones
