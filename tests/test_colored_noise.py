"""The teacher's time-correlated exploration noise (models/colored_noise.py): rollout samples keep
the Gaussian's marginal and take the asked lag-1 correlation, the update's samples leave the state
alone, the log-probability is the Gaussian's, and the config selects it and refuses bad values."""

import math

import pytest
import torch

from anymal_prior_training.models.colored_noise import ColoredGaussianDistribution, correlation_time
from anymal_prior_sim.params import ConfigError


def _rollout(dist, mean, steps):
    out = []
    with torch.inference_mode():
        for _ in range(steps):
            dist.update(mean)
            out.append(dist.sample())
    return torch.stack(out)  # [steps, envs, dims]


def _lag1(x):
    a, b = x[:-1] - x.mean(), x[1:] - x.mean()
    return float((a * b).mean() / (x.var() + 1e-12))


@pytest.mark.parametrize("c", [0.0, 0.9])
def test_rollout_samples_keep_the_marginal_and_take_the_correlation(c):
    torch.manual_seed(0)
    dist = ColoredGaussianDistribution(3, init_std=0.5, correlation=c)
    mean = torch.tensor([[0.0, 1.0, -2.0]]).repeat(2048, 1)
    x = _rollout(dist, mean, 120)[20:]  # past the start
    assert torch.allclose(x.mean((0, 1)), mean[0], atol=0.03)
    assert torch.allclose(x.std((0, 1)), torch.full((3,), 0.5), rtol=0.03)
    assert abs(_lag1(x - mean) - c) < 0.02


def test_update_samples_are_white_and_leave_the_rollout_state():
    torch.manual_seed(1)
    dist = ColoredGaussianDistribution(2, init_std=1.0, correlation=0.95)
    mean = torch.zeros(64, 2)
    _rollout(dist, mean, 5)
    state = dist._noise.clone()
    dist.update(torch.zeros(256, 2, requires_grad=True))  # an update's mini-batch, autograd on
    dist.sample()
    assert torch.equal(dist._noise, state)
    nxt = _rollout(dist, mean, 1)[0]
    # the next rollout sample goes on from the kept state: mostly the same noise
    assert float(torch.corrcoef(torch.stack([nxt.flatten(), state.flatten()]))[0, 1]) > 0.8


def test_log_prob_and_state_dict_are_the_gaussians():
    from rsl_rl.modules.distribution import GaussianDistribution

    torch.manual_seed(2)
    colored, plain = ColoredGaussianDistribution(4, init_std=0.3, correlation=0.8), GaussianDistribution(4, init_std=0.3)
    assert colored.state_dict().keys() == plain.state_dict().keys()
    mean = torch.randn(16, 4)
    colored.update(mean)
    plain.update(mean)
    a = torch.randn(16, 4)
    assert torch.allclose(colored.log_prob(a), plain.log_prob(a))
    assert correlation_time(0.0, 0.02) == 0.0 and math.isclose(correlation_time(0.9, 0.02), 0.02 / -math.log(0.9))
    with pytest.raises(ValueError, match="correlation"):
        ColoredGaussianDistribution(4, correlation=1.0)


def test_the_config_key_selects_the_distribution_and_refuses_bad_values():
    from anymal_prior_training.highlevel import load_config
    from anymal_prior_training.lowlevel import runner_config

    cfg = load_config("training/configs/highlevel_run.yaml", 4)
    assert runner_config(cfg, "highlevel")["actor"]["distribution_cfg"]["class_name"] == "GaussianDistribution"
    cfg = load_config("training/configs/highlevel_run.yaml", 4, ["ppo.noise_correlation=0.9"])
    d = runner_config(cfg, "highlevel")["actor"]["distribution_cfg"]
    assert d["class_name"].endswith(":ColoredGaussianDistribution") and d["correlation"] == 0.9
    with pytest.raises(ConfigError, match="noise_correlation"):
        load_config("training/configs/highlevel_run.yaml", 4, ["ppo.noise_correlation=1.5"])


def test_correlated_from_leaves_the_entries_before_it_white():
    torch.manual_seed(2)
    dist = ColoredGaussianDistribution(4, init_std=0.5, correlation=0.9, correlated_from=2)
    mean = torch.zeros(2048, 4)
    x = _rollout(dist, mean, 120)[20:]
    assert abs(_lag1(x[..., :2])) < 0.02 and abs(_lag1(x[..., 2:]) - 0.9) < 0.02
    assert torch.allclose(x.std((0, 1)), torch.full((4,), 0.5), rtol=0.03)  # the marginal either way
    with pytest.raises(ValueError, match="correlated_from"):
        ColoredGaussianDistribution(4, correlation=0.9, correlated_from=4)
    from anymal_prior_training.highlevel import load_config
    from anymal_prior_training.lowlevel import runner_config

    cfg = load_config("training/configs/highlevel_run.yaml", 4, ["ppo.noise_correlation=0.9", "ppo.noise_correlated_from=16"])
    assert runner_config(cfg, "highlevel")["actor"]["distribution_cfg"]["correlated_from"] == 16
