"""Inverse kinematics of ANYmal-D's legs on the robot model's own forward kinematics.

Damped least squares, all four legs at once (each leg's three joints move only its own foot, so one
perturbed FK call gives a column for every leg). Joint limits are enforced by projection after every
step; seeding with the previous frame keeps the knee branch of the default pose.
"""

from __future__ import annotations

import numpy as np

from anymal_prior_sim import robot as R


def solve(targets_base: np.ndarray, seed: np.ndarray, iters: int = 50, tol: float = 1e-6,
          damping: float = 1e-4) -> tuple[np.ndarray, np.ndarray]:
    """Joint positions [12] placing the FOOT frames at ``targets_base`` [4, 3] (base frame).

    Returns (q, per-foot position error [4] in m). Unreachable targets give the closest pose.
    """
    q = np.clip(np.asarray(seed, dtype=np.float64).copy(), R.LOWER_Q, R.UPPER_Q)
    eps = 1e-6
    for _ in range(iters):
        p = R.foot_positions_base(q)
        e = targets_base - p
        if np.abs(e).max() < tol:
            break
        jac = np.empty((4, 3, 3))
        for j in range(3):
            dq = np.zeros(12)
            dq[j::3] = eps
            jac[:, :, j] = (R.foot_positions_base(q + dq) - p) / eps
        jt = np.transpose(jac, (0, 2, 1))
        step = np.linalg.solve(jt @ jac + damping * np.eye(3), (jt @ e[..., None]))[..., 0]
        q = np.clip(q + step.reshape(12), R.LOWER_Q, R.UPPER_Q)
    return q, np.linalg.norm(targets_base - R.foot_positions_base(q), axis=1)


def solve_sequence(targets_base: np.ndarray, seed: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Per frame [T, 4, 3] -> (q [T, 12], error [T, 4]); each frame seeded by the previous one."""
    q = R.DEFAULT_Q.copy() if seed is None else seed
    qs, errs = [], []
    for t in range(len(targets_base)):
        q, err = solve(targets_base[t], q)
        qs.append(q)
        errs.append(err)
    return np.array(qs), np.array(errs)
