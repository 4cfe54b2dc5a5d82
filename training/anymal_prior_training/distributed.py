"""Distributed PPO through rsl-rl-lib's own multi-GPU machinery, launched with ``torchrun``.

rsl-rl-lib reads WORLD_SIZE / RANK / LOCAL_RANK (set by torchrun), all-reduces the gradients of
every mini-batch and broadcasts the parameters at the start, so every rank holds the same policy.
Its set-up assumes CUDA and NCCL; on CPU (tests here, CPU clusters) the same path runs over gloo,
which is the only thing this subclass changes. Each rank steps its own environments (the config's
``num_envs`` is per rank, as in Isaac Lab) with its own seed.
"""

from __future__ import annotations

import hashlib
import os

import torch
from rsl_rl.runners import OnPolicyRunner


def rank_and_world() -> tuple[int, int, int]:
    """(global rank, local rank, world size) from torchrun's environment; (0, 0, 1) without it."""
    return int(os.getenv("RANK", "0")), int(os.getenv("LOCAL_RANK", "0")), int(os.getenv("WORLD_SIZE", "1"))


def device_for(requested: str) -> str:
    """'cuda' under torchrun means this rank's GPU; anything else is taken as given."""
    _, local, world = rank_and_world()
    return f"cuda:{local}" if requested == "cuda" and world > 1 else requested


class Runner(OnPolicyRunner):
    def _configure_multi_gpu(self) -> None:
        rank, local, world = rank_and_world()
        if world <= 1 or not str(self.device).startswith("cpu"):
            super()._configure_multi_gpu()  # single process, or GPUs with NCCL: rsl-rl-lib as is
            return
        self.gpu_world_size, self.gpu_global_rank, self.gpu_local_rank = world, rank, local
        self.is_distributed = True
        self.cfg["multi_gpu"] = {"global_rank": rank, "local_rank": local, "world_size": world}
        if not torch.distributed.is_initialized():
            torch.distributed.init_process_group(backend="gloo", rank=rank, world_size=world)


def parameter_digest(module: torch.nn.Module) -> str:
    """A short hash of a model's parameters: equal on every rank when the ranks are in sync."""
    h = hashlib.sha256()
    for p in module.parameters():
        h.update(p.detach().cpu().numpy().tobytes())
    return h.hexdigest()[:16]
