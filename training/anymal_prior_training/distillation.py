"""Distilling the teacher into the student with rsl-rl's ``Distillation`` (DAgger: the student acts,
the teacher labels the states it visits): the two pieces rsl-rl lacks for our action.

The teacher acts around a nominal latent the environment propagates; the student outputs the
absolute command the policy node runs. ``TeacherInStudentUnits`` is the teacher's actor (its PPO
weights load unchanged; ``EncodedTeacherInStudentUnits`` for a teacher trained with
``ppo.encoders``) whose output is turned into the student's form with ``absolute_action`` and the
``nominal`` observation group. ``LatentDistillation`` measures the error in the teacher's
own units (phase in ``phase_scale`` cycles, f, a, b in the dataset's std, residuals in
``residual_scale``) and takes the phase error the short way round the cycle: a command of phase
0.99 and one of 0.01 are 0.02 apart, not 0.98.
"""

from __future__ import annotations

import torch
from rsl_rl.algorithms import Distillation
from rsl_rl.models import MLPModel, RNNModel

from .envs.highlevel_env import LATENT_SIZE, RESIDUAL_SIZE, absolute_action
from .models.encoded_mlp import EncodedMLPModel, resolve
from .models.student import with_last_phase


class _InStudentUnits:
    """The teacher's PPO actor (``MLPModel`` or ``EncodedMLPModel``, the class it is mixed into)
    whose mean action is turned into the student's form."""

    def __init__(self, obs, obs_groups, obs_set, output_dim, *, fab_std: list, phase_scale: float,
                 residual_scale: float, clip_actions: float, **kwargs) -> None:
        super().__init__(obs, obs_groups, obs_set, output_dim, **kwargs)
        # plain attributes, not buffers: the state dict stays the PPO actor's, loaded strictly
        self.fab_std = torch.tensor(fab_std, dtype=torch.float32)
        self.phase_scale, self.residual_scale, self.clip_actions = phase_scale, residual_scale, clip_actions

    def forward(self, obs, masks=None, hidden_state=None, stochastic_output: bool = False) -> torch.Tensor:
        rel = super().forward(obs).clamp(-self.clip_actions, self.clip_actions)  # the mean, as the env clips
        return absolute_action(rel, obs["nominal"], self.fab_std, self.phase_scale, self.residual_scale)


class TeacherInStudentUnits(_InStudentUnits, MLPModel):
    """A teacher trained with ``ppo.encoders: {}`` (the plain MLP)."""


class EncodedTeacherInStudentUnits(_InStudentUnits, EncodedMLPModel):
    """A teacher trained with encoders (``ppo.encoders``, models/encoded_mlp.py)."""


class StudentRNN(RNNModel):
    """rsl-rl's GRU model whose phase outputs are shifts from the phase the student ran last (which
    it observes): an absolute phase is the angle of a (sin, cos) pair, which a network can only
    approximate with a jump somewhere round the cycle, where the shift is a small smooth number.
    ``models.student.StudentPolicy`` exports the same function (``with_last_phase``)."""

    def __init__(self, obs, obs_groups, obs_set, output_dim, *, latent_start: int, channels: int, **kwargs) -> None:
        super().__init__(obs, obs_groups, obs_set, output_dim, **kwargs)
        self.latent_start, self.channels = latent_start, channels

    def forward(self, obs, masks=None, hidden_state=None, stochastic_output: bool = False) -> torch.Tensor:
        out = super().forward(obs, masks, hidden_state, stochastic_output)
        raw = torch.cat([obs[g] for g in self.obs_groups], dim=-1)
        return with_last_phase(out, raw, self.latent_start, self.channels)


def action_scale(fab_std, phase_scale: float, residual_scale: float) -> torch.Tensor:
    """[28]: one unit of the teacher's action, per entry of the student's."""
    c = len(fab_std[0])
    per_channel = torch.tensor([[phase_scale, *(fab_std[k][i] for k in range(3))] for i in range(c)], dtype=torch.float32)
    return torch.cat([per_channel.reshape(-1), torch.full((RESIDUAL_SIZE,), float(residual_scale))])


def latent_loss(pred: torch.Tensor, target: torch.Tensor, scale: torch.Tensor) -> torch.Tensor:
    d = pred - target
    phase = torch.zeros(d.shape[-1], dtype=torch.bool)
    phase[0:LATENT_SIZE:4] = True
    d = torch.where(phase, torch.remainder(d + 0.5, 1.0) - 0.5, d)
    return ((d / scale) ** 2).mean()


class LatentDistillation(Distillation):
    def __init__(self, *args, fab_std: list, phase_scale: float, residual_scale: float, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        scale = action_scale(fab_std, phase_scale, residual_scale)
        self.loss_fn = lambda pred, target: latent_loss(pred, target, scale)


def distillation_config(cfg: dict, fab_std: list, latent_start: int) -> dict:
    """rsl-rl's runner configuration from our student config (``configs/student.yaml``) and the
    teacher's (``configs/highlevel_run.yaml``)."""
    s, t, e = cfg["student"], cfg["teacher"]["ppo"], cfg["teacher"]["env"]
    units = {"fab_std": fab_std, "phase_scale": e["latent_phase_scale"], "residual_scale": e["residual_scale"]}
    return {
        "num_steps_per_env": s["num_steps_per_env"], "save_interval": s["save_interval"],
        "experiment_name": "student", "logger": "tensorboard",
        "obs_groups": {"student": ["student"], "teacher": ["teacher"]},
        "algorithm": {"class_name": f"{__name__}:LatentDistillation", "num_learning_epochs": s["num_learning_epochs"],
                      "gradient_length": s["gradient_length"], "learning_rate": s["learning_rate"],
                      "max_grad_norm": s["max_grad_norm"], **units},
        "student": {"class_name": f"{__name__}:StudentRNN", "latent_start": latent_start, "channels": len(fab_std[0]),
                    "hidden_dims": s["head_dims"], "activation": "elu",
                    "obs_normalization": True, "rnn_type": "gru", "rnn_hidden_dim": s["gru_hidden"],
                    "rnn_num_layers": s["gru_layers"],
                    # rsl-rl's runner logs the policy's std: a fixed Gaussian, the rollout's exploration
                    "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": s["action_noise_std"]}},
        "teacher": {"class_name": f"{__name__}:TeacherInStudentUnits", "hidden_dims": t["hidden_dims"],
                    "activation": "elu", "obs_normalization": True,
                    "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": t["init_noise_std"]},
                    "clip_actions": e["clip_actions"], **units,
                    # the teacher config's ppo.encoders: the architecture the teacher checkpoint was trained with
                    **({"class_name": f"{__name__}:EncodedTeacherInStudentUnits", "encoders": resolve(t["encoders"])}
                       if t.get("encoders") else {})},
    }
