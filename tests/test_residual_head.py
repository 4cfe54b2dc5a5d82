"""The residual head's learning rate (``ppo.residual_head_lr_scale``): its rows step ``scale`` times as
far as the shared rate takes them, and nothing else changes."""

from types import SimpleNamespace

import pytest
import torch
from torch import nn

from anymal_prior_sim.params import ConfigError
from anymal_prior_training.envs.highlevel_env import LATENT_SIZE
from anymal_prior_training.residual_head import scale_residual_head_lr

OUT = LATENT_SIZE + 12


def _runner(out: int = OUT) -> SimpleNamespace:
    torch.manual_seed(0)
    actor = nn.Module()
    actor.mlp = nn.Sequential(nn.Linear(6, 8), nn.ELU(), nn.Linear(8, out))  # rsl-rl's MLPModel keeps its head in .mlp
    params = list(actor.mlp.parameters())
    return SimpleNamespace(alg=SimpleNamespace(actor=actor, optimizer=torch.optim.Adam(params, lr=1e-3)), params=params)


def _steps(runner: SimpleNamespace, n: int = 3) -> list[torch.Tensor]:
    before = [p.detach().clone() for p in runner.params]
    x = torch.linspace(-1.0, 1.0, 5 * 6).reshape(5, 6)
    for k in range(n):
        runner.alg.optimizer.zero_grad()
        (runner.alg.actor.mlp(x) * torch.arange(OUT) * (k + 1)).pow(2).sum().backward()
        runner.alg.optimizer.step()
    return [p.detach() - b for p, b in zip(runner.params, before)]


def test_the_residual_rows_step_scale_times_as_far_and_nothing_else_moves_otherwise():
    plain, scaled = _runner(), _runner()
    scale_residual_head_lr(scaled, 4.0)
    d_plain, d_scaled = _steps(plain, 1), _steps(scaled, 1)
    w, b = 2, 3  # the output layer's weight and bias
    for i in (w, b):
        torch.testing.assert_close(d_scaled[i][LATENT_SIZE:], 4.0 * d_plain[i][LATENT_SIZE:])
        torch.testing.assert_close(d_scaled[i][:LATENT_SIZE], d_plain[i][:LATENT_SIZE])
        assert d_plain[i][LATENT_SIZE:].abs().max() > 0  # the residual rows did move
    for i in (0, 1):  # the hidden layer
        torch.testing.assert_close(d_scaled[i], d_plain[i])


def test_a_scale_of_one_leaves_the_optimizer_alone():
    plain, one = _runner(), _runner()
    scale_residual_head_lr(one, 1.0)
    for a, b in zip(_steps(plain), _steps(one)):
        assert torch.equal(a, b)


def test_an_actor_without_residual_rows_is_refused():
    with pytest.raises(ConfigError, match="ppo.residual_head_lr_scale"):
        scale_residual_head_lr(_runner(out=LATENT_SIZE), 4.0)
