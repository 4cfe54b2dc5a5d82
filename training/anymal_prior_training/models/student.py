"""The distilled student: a GRU belief encoder and a high-level head (Miki et al. 2022's design).

Input: the ``observations.student_policy`` vector; output: the 28-number high-level action
(``observations.HIGHLEVEL_ACTION``: latent command for the frozen low-level prior, joint residuals).
The hidden state is an explicit input and output so that the exported ONNX graph is stateless and
the runtime (policy node) owns the state: kept across ticks, reset on a new goal, a reset or a stop.
"""

from __future__ import annotations

import torch
from torch import nn


class StudentPolicy(nn.Module):
    def __init__(self, obs_dim: int, action_dim: int = 28, hidden: int = 64, layers: int = 1,
                 head: tuple[int, ...] = (256, 128)):
        super().__init__()
        self.obs_dim, self.action_dim, self.hidden, self.layers = obs_dim, action_dim, hidden, layers
        self.gru = nn.GRU(obs_dim, hidden, num_layers=layers)
        dims = (hidden + obs_dim, *head)
        mlp: list[nn.Module] = []
        for a, b in zip(dims[:-1], dims[1:]):
            mlp += [nn.Linear(a, b), nn.ELU()]
        self.head = nn.Sequential(*mlp, nn.Linear(dims[-1], action_dim))

    def initial_state(self, batch: int = 1) -> torch.Tensor:
        return torch.zeros(self.layers, batch, self.hidden)

    def forward(self, obs: torch.Tensor, h: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """obs [B, D], h [layers, B, H] -> (action [B, A], h')."""
        belief, h_next = self.gru(obs[None], h)
        return self.head(torch.cat([belief[0], obs], -1)), h_next


def export_onnx(model: StudentPolicy, path: str) -> None:
    model.eval()
    torch.onnx.export(model, (torch.zeros(1, model.obs_dim), model.initial_state()), path,
                      input_names=["obs", "h_in"], output_names=["action", "h_out"], opset_version=18, dynamo=False)
