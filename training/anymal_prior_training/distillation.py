"""Distilling the teacher into the student with rsl-rl's ``Distillation`` (DAgger: the student acts,
the teacher labels the states it visits): the two pieces rsl-rl lacks for our action.

The teacher acts around a nominal latent the environment propagates; the student outputs the
absolute command the policy node runs. ``TeacherInStudentUnits`` is the teacher's actor (its PPO
weights load unchanged; ``EncodedTeacherInStudentUnits`` for a teacher trained with
``ppo.encoders``) whose output is turned into the student's form with ``absolute_action`` and the
``nominal`` observation group. ``LatentDistillation`` measures the error in the teacher's
own units (phase in ``phase_scale`` cycles, f, a, b in the dataset's std, residuals in
``residual_scale``) and takes the phase error the short way round the cycle: a command of phase
0.99 and one of 0.01 are 0.02 apart, not 0.98. With ``reconstruction_weight`` > 0 a decoder on the
student's belief (the GRU's output) reconstructs the noiseless exteroception and the privileged
state the teacher observes (``RECONSTRUCTED``), Miki et al. 2022's auxiliary loss; the decoder is
training's only: the export drops it.
"""

from __future__ import annotations

import torch
from rsl_rl.algorithms import Distillation
from rsl_rl.models import MLPModel, RNNModel
from rsl_rl.modules import MLP

from .envs.highlevel_env import LATENT_SIZE, RESIDUAL_SIZE, absolute_action
from .models.encoded_mlp import EncodedMLPModel, resolve
from .models.student import with_last_phase

# the teacher's observation terms the belief decoder reconstructs: the noiseless exteroception and
# the privileged state (observations.teacher_policy)
RECONSTRUCTED = ("foot_scan", "sparse_lidar", "foot_force", "leg_contact", "friction", "payload", "push")
DECODER_PREFIX = "decoder."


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

    def __init__(self, obs, obs_groups, obs_set, output_dim, *, latent_start: int, channels: int,
                 reconstruction: dict | None = None, **kwargs) -> None:
        super().__init__(obs, obs_groups, obs_set, output_dim, **kwargs)
        self.latent_start, self.channels = latent_start, channels
        self.decoder = None
        self.reconstructed: tuple[torch.Tensor, torch.Tensor] | None = None  # (decoded, target) of the last forward
        if reconstruction:  # {"index": teacher observation entries, "dims": decoder hidden sizes}
            self.register_buffer("reconstruction_index", torch.as_tensor(reconstruction["index"], dtype=torch.long),
                                 persistent=False)
            self.decoder = MLP(self.rnn.rnn.hidden_size, len(reconstruction["index"]), list(reconstruction["dims"]), "elu")

    def get_latent(self, obs, masks=None, hidden_state=None) -> torch.Tensor:
        belief = super().get_latent(obs, masks, hidden_state)
        if self.decoder is not None and torch.is_grad_enabled():  # the update's forward, not the rollout's
            self.reconstructed = (self.decoder(belief), obs["teacher"][..., self.reconstruction_index])
        return belief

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
    def __init__(self, *args, fab_std: list, phase_scale: float, residual_scale: float,
                 reconstruction_weight: float = 0.0, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        scale = action_scale(fab_std, phase_scale, residual_scale)
        self.reconstruction_weight = reconstruction_weight
        self._sums = {"behavior": 0.0, "reconstruction": 0.0, "n": 0}

        def loss(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
            behavior = latent_loss(pred, target, scale)
            self._sums["behavior"] += behavior.item()
            self._sums["n"] += 1
            rec = getattr(self.student, "reconstructed", None)
            if self.reconstruction_weight <= 0 or rec is None:
                return behavior
            self.student.reconstructed = None
            r = torch.nn.functional.mse_loss(*rec)
            self._sums["reconstruction"] += r.item()
            return behavior + self.reconstruction_weight * r
        self.loss_fn = loss

    def update(self) -> dict[str, float]:
        """rsl-rl's update; its "behavior" is the behaviour loss alone, "reconstruction" the decoder's."""
        self._sums.update(behavior=0.0, reconstruction=0.0, n=0)
        out = super().update()
        n = max(1, self._sums["n"])
        out["behavior"] = self._sums["behavior"] / n
        if self.reconstruction_weight > 0:
            out["reconstruction"] = self._sums["reconstruction"] / n
        return out


def load_student_state(model: torch.nn.Module, state: dict) -> bool:
    """Load a distillation checkpoint's student into ``model``: exactly, except that a belief decoder
    may be on one side only (a student distilled without reconstruction resumed with it, or the
    reverse: the decoder starts fresh, or is dropped); anything else missing or unexpected is an
    error. True when ``model``'s decoder was not in ``state``."""
    missing, unexpected = model.load_state_dict(state, strict=False)
    other = [k for k in missing + unexpected if not k.startswith(DECODER_PREFIX)]
    if other:
        raise ValueError(f"student checkpoint does not fit the configured student: missing {missing}, unexpected {unexpected}")
    return bool(missing)


def distillation_config(cfg: dict, fab_std: list, latent_start: int, reconstruction_index: list[int] | None = None) -> dict:
    """rsl-rl's runner configuration from our student config (``configs/student.yaml``) and the
    teacher's (``configs/highlevel_run.yaml``); ``reconstruction_index``: the teacher observation's
    entries the belief decoder reconstructs (with ``student.reconstruction_weight`` > 0)."""
    s, t, e = cfg["student"], cfg["teacher"]["ppo"], cfg["teacher"]["env"]
    w = s.get("reconstruction_weight", 0.0)
    if w > 0 and not reconstruction_index:
        raise ValueError("student.reconstruction_weight > 0 needs the teacher observation's entries to reconstruct")
    reconstruction = {"index": list(reconstruction_index), "dims": s["reconstruction_dims"]} if w > 0 else None
    units = {"fab_std": fab_std, "phase_scale": e["latent_phase_scale"], "residual_scale": e["residual_scale"]}
    return {
        "num_steps_per_env": s["num_steps_per_env"], "save_interval": s["save_interval"],
        "experiment_name": "student", "logger": "tensorboard",
        "obs_groups": {"student": ["student"], "teacher": ["teacher"]},
        "algorithm": {"class_name": f"{__name__}:LatentDistillation", "num_learning_epochs": s["num_learning_epochs"],
                      "gradient_length": s["gradient_length"], "learning_rate": s["learning_rate"],
                      "max_grad_norm": s["max_grad_norm"], "reconstruction_weight": w, **units},
        "student": {"class_name": f"{__name__}:StudentRNN", "latent_start": latent_start, "channels": len(fab_std[0]),
                    "hidden_dims": s["head_dims"], "activation": "elu",
                    "obs_normalization": True, "rnn_type": "gru", "rnn_hidden_dim": s["gru_hidden"],
                    "rnn_num_layers": s["gru_layers"], "reconstruction": reconstruction,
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
