"""The swing fold: a nominal joint residual that lifts unloaded feet, so a zero residual action clears low steps.

The frozen prior learned its swing from dogs on flat ground; its feet skim the floor late in the
swing, so 3-5 cm steps trip it (a front foot catches the edge, the base dives onto the step). The
teacher's residuals can lift a foot, but only with a fold of about 0.3 rad at knee and hip, timed to
the swing: three standard deviations of its exploration noise, consistently, on two joints per leg.
Measured by ``fold_probe`` on the evaluation's stairs_up tiles (32 trials): the zero action reaches
0 of 32 goals at difficulty 0.1 and 22 fall; with this fold at 0.3 rad 15 reach and 2 fall.

So the environment can run this fold as the residual's nominal (``env.swing_fold``), as the
goal-steered nominal does for the latent: the teacher's residual action is read around it and the
residual penalty still sees the whole residual the robot runs. The teacher observes foot forces,
so the fold is a function of what it sees; the student, which outputs absolute residuals, is taught
the fold as part of its teacher's residual.
"""

from __future__ import annotations

import numpy as np

from anymal_prior_sim import robot as R

# below this normal force [N] on its touch sensor a foot counts as in the air (the sensor reads 0 off contact)
UNLOADED_N = 1.0


def fold_direction() -> np.ndarray:
    """[12] joint offset per radian of fold, ``JOINT_NAMES`` order: the knee deeper into its default
    bend (the sign of its default angle), the hip half as much the other way, which raises the foot
    about straight up (thigh and shank are about as long)."""
    d = np.zeros(len(R.JOINT_NAMES))
    for i, name in enumerate(R.JOINT_NAMES):
        leg, joint = name.split("_")
        knee = np.sign(R.DEFAULT_JOINT_POS[f"{leg}_KFE"])
        if joint == "KFE":
            d[i] = knee
        elif joint == "HFE":
            d[i] = -0.5 * knee
    return d


# [4, 12] each leg's row: the fold's direction on that leg's joints, zero elsewhere (built once: the
# environment folds every step)
_FOLD_BY_LEG = np.array([[name.startswith(f"{leg}_") for name in R.JOINT_NAMES] for leg in R.LEG_NAMES], float) \
    * fold_direction()


def swing_fold(foot_force: np.ndarray, fold_rad: float, action_scale: float, legs: np.ndarray | None = None) -> np.ndarray:
    """[N, 12] residual in the prior's action units: ``fold_rad`` of fold on each leg whose foot
    carries less than ``UNLOADED_N`` (foot forces [N, 4], ``LEG_NAMES`` order), zero on loaded legs;
    ``legs`` [4] (1/0) limits it to some legs."""
    return (unloaded(foot_force, legs) @ _FOLD_BY_LEG) * (fold_rad / action_scale)


def unloaded(foot_force: np.ndarray, legs: np.ndarray | None = None) -> np.ndarray:
    """[N, 4] 1 where a foot carries less than ``UNLOADED_N`` (and its leg is among ``legs``), else 0."""
    gate = (np.asarray(foot_force) < UNLOADED_N).astype(float)
    return gate if legs is None else gate * legs
