"""The shipped low-level prior, frozen, for N robots at once (the high-level environment's inner loop).

The export's ONNX graph has a batch of one (the policy node runs one robot), so the environment
runs the same weights in torch from the export's weights-only ``checkpoint.pt``. At load the torch
actor's actions are compared with the ONNX graph's on random observations: a checkpoint that is not
the one the export was made from is refused, not trained on.
"""

from __future__ import annotations

import pathlib

import numpy as np
import torch
from rsl_rl.models import MLPModel
from tensordict import TensorDict

from anymal_prior_policy.latent import LatentParams
from anymal_prior_policy.manifest import ManifestError
from anymal_prior_policy.runtime import LowLevel

from ..checkpoints import load_checkpoint

AGREEMENT_ATOL = 1e-4  # [action units] float32 torch vs ONNX Runtime on the same weights


class FrozenPrior:
    def __init__(self, folder: str | pathlib.Path, threads: int = 1):
        folder = pathlib.Path(folder)
        self.runtime = LowLevel(folder, threads)  # the manifest's checks, the latent statistics, the ONNX graph
        self.channels, self.layout = self.runtime.channels, self.runtime.layout
        self.fab_mean, self.fab_std = self.runtime.fab_mean, self.runtime.fab_std
        self.action_scale, self.clip = self.runtime.action_scale, self.runtime.clip
        sd = load_checkpoint(folder / "checkpoint.pt", ("actor_state_dict",))["actor_state_dict"]
        dims = [sd[f"mlp.{i}.weight"].shape[0] for i in range(0, 6, 2)]
        size = sd["mlp.0.weight"].shape[1]
        if size != self.layout.size:
            raise ManifestError(f"{folder / 'checkpoint.pt'}: actor takes {size} inputs, the manifest's layout {self.layout.size}")
        actor = MLPModel(TensorDict({"policy": torch.zeros(1, size)}, batch_size=[1]), {"actor": ["policy"]}, "actor",
                         sd["mlp.6.weight"].shape[0], dims, "elu", True, {"class_name": "GaussianDistribution", "init_std": 1.0})
        actor.load_state_dict(sd)
        self.net = actor.as_jit().eval()
        self._check_against_onnx(folder)

    @torch.no_grad()
    def _raw(self, obs: np.ndarray) -> np.ndarray:
        return self.net(torch.from_numpy(np.ascontiguousarray(obs, dtype=np.float32))).numpy()

    def _check_against_onnx(self, folder: pathlib.Path) -> None:
        obs = np.random.default_rng(0).normal(size=(8, self.layout.size)).astype(np.float32)
        want = np.concatenate([self.runtime.policy(o[None]) for o in obs])
        err = float(np.abs(self._raw(obs) - want).max())
        if not err <= AGREEMENT_ATOL:
            raise ManifestError(f"{folder / 'checkpoint.pt'}: its actor differs from {folder / 'policy.onnx'} by {err:.2g} "
                                f"(> {AGREEMENT_ATOL:g}); it is not the checkpoint this export was made from")

    def act(self, values: dict[str, np.ndarray], latent: LatentParams) -> np.ndarray:
        """Proprioception and last action [N, ...] (the layout's names) + latents [N, C] -> clipped
        actions [N, 12], exactly what ``LowLevel.act`` gives one robot."""
        obs = self.layout.build({**values, "latent": latent.observation(self.fab_mean, self.fab_std)})
        return np.clip(self._raw(obs).astype(np.float64), -self.clip, self.clip)

    def start_latent(self, motion: str) -> LatentParams:
        """The manifest's start latent of ``motion`` (one robot, [1, C])."""
        command = self.runtime.motions[self.runtime.motion_index(motion)]["start_latent"]
        return LatentParams.from_command(np.asarray(command, dtype=np.float64)[None], self.channels)
