"""The low-level training environment: stepping, resets, reward signs and scales, layout, PPO."""

import numpy as np
import pytest
import torch

from anymal_prior_sim import robot as R
from anymal_prior_sim.params import ConfigError
from anymal_prior_training import config as cfgmod
from anymal_prior_training.envs import rewards as RW
from anymal_prior_training.envs.lowlevel_env import LowLevelEnv
from anymal_prior_training.envs.motion_library import MotionLibrary
from anymal_prior_training.fld.data import normalisation, resolve_channels
from anymal_prior_policy.latent import LatentParams
from anymal_prior_training.fld.model import FLD
from anymal_prior_training.lowlevel import load_config, runner_config
from anymal_prior_training.motion import gaits


@pytest.fixture(scope="module")
def fld_and_ck():
    clips = [gaits.generate(g, 1.0, seconds=2.0) for g in ("walk", "trot")]
    ch = resolve_channels("paper")
    mean, std = normalisation(clips, ch)
    torch.manual_seed(0)
    return FLD(21, 31, 4, 8).eval(), {"channels": ch, "mean": mean, "std": std, "clips": clips}


@pytest.fixture(scope="module")
def library(fld_and_ck):
    fld, ck = fld_and_ck
    return MotionLibrary(ck["clips"], fld, ck)


@pytest.fixture()
def env(library):
    cfg = load_config(cfgmod.CONFIG_DIR / "lowlevel.yaml", num_envs=8)
    return LowLevelEnv(cfg, library, seed=1)


def _state(n=3, **over) -> RW.StepData:
    z3, z12 = np.zeros((n, 3)), np.zeros((n, 12))
    ref = {"lin_vel": z3.copy(), "ang_vel": z3.copy(), "gravity": np.tile([0, 0, -1.0], (n, 1)), "joint_pos": z12.copy()}
    s = dict(lin_vel=z3.copy(), ang_vel=z3.copy(), gravity=np.tile([0, 0, -1.0], (n, 1)), joint_pos=z12.copy(),
             joint_acc=z12.copy(), torque=z12.copy(), action=z12.copy(), last_action=z12.copy(),
             foot_vel=np.zeros((n, 4, 3)), last_foot_vel=np.zeros((n, 4, 3)), foot_force=np.zeros((n, 4)),
             thigh_contact=np.zeros((n, 4), bool), shank_contact=np.zeros((n, 4), bool), ref=ref, effort_limit=80.0)
    s.update(over)
    return RW.StepData(**s)


def test_tracking_terms_peak_at_the_reference_and_fall_off():
    s = _state()
    for name, w in (("lin_vel_tracking", 2.0), ("ang_vel_tracking", 0.8), ("joint_pos_tracking", 1.4), ("joint_pos_fine", 2.0),
                    ("gravity_tracking", 0.8)):
        assert np.allclose(RW.TERMS[name](s), 1.0)
    s = _state(lin_vel=np.array([[1.0, 0, 0]] * 3))
    assert RW.lin_vel_tracking(s)[0] == pytest.approx(np.exp(-1.0))
    s = _state(joint_pos=np.full((3, 12), 0.1))
    assert RW.joint_pos_tracking(s, 2.0)[0] == pytest.approx(np.exp(-2 * 12 * 0.01))
    s = _state(ang_vel=np.array([[0, 0, 2.0]] * 3))
    assert RW.ang_vel_tracking(s, 0.8)[0] == pytest.approx(np.exp(-0.8 * 4))
    # the narrow kernel: 0.1 rad on every joint costs it most of the term, the broad one a third
    s = _state(joint_pos=np.full((3, 12), 0.1))
    assert RW.joint_pos_fine(s)[0] == pytest.approx(np.exp(-10 * 12 * 0.01))
    assert RW.joint_pos_fine(s)[0] < 0.5 * RW.joint_pos_tracking(s, 3.0)[0]


def test_penalties_count_what_the_table_says():
    tau = np.zeros((3, 12))
    tau[0, 0] = 90.0
    s = _state(torque=tau)
    assert RW.torque_limits(s)[0] == pytest.approx(10.0) and RW.torque_limits(s)[1] == 0.0
    # with the actuator model the applied torque never exceeds the limit: the term reads the PD demand
    clipped = np.clip(tau, -80.0, 80.0)
    assert RW.torque_limits(_state(torque=clipped, torque_demand=tau))[0] == pytest.approx(10.0)
    assert RW.torques(s)[0] == pytest.approx(8100.0)
    thigh = np.zeros((3, 4), bool)
    thigh[0, :2] = True
    shank = np.zeros((3, 4), bool)
    shank[0, 3] = True
    assert RW.collision(_state(thigh_contact=thigh, shank_contact=shank))[0] == 3
    f = np.full((3, 4), 120.0)
    assert RW.contact_forces(_state(foot_force=f))[0] == pytest.approx(4 * 120.0**2)
    assert RW.contact_forces(_state(foot_force=f), threshold=100.0)[0] == pytest.approx(4 * 20.0**2)
    a = np.zeros((3, 12))
    a[0] = 0.5
    assert RW.action_rate(_state(action=a))[0] == pytest.approx(12 * 0.25)
    fv = np.zeros((3, 4, 3))
    fv[0, 0, 2] = 2.0
    assert RW.feet_acc(_state(foot_vel=fv))[0] == pytest.approx(4.0)


def test_reward_table_applies_weights_and_dt_and_logs_terms():
    table = RW.RewardTable({"torques": {"weight": -2e-5}, "lin_vel_tracking": {"weight": 2.0}}, dt=0.02, num_envs=3)
    tau = np.full((3, 12), 10.0)
    r = table.compute(_state(torque=tau))
    assert r[0] == pytest.approx((2.0 * 1.0 - 2e-5 * 1200.0) * 0.02)
    logs = table.pop_episode_sums(np.array([0]), np.array([0.02]))
    assert logs["Episode_Reward/torques"] == pytest.approx(-2e-5 * 1200.0)
    with pytest.raises(ValueError, match="unknown term"):
        RW.RewardTable({"speed": {"weight": 1.0}}, 0.02, 1)
    with pytest.raises(ValueError, match="rewards.torques: expected a mapping with 'weight'"):
        RW.RewardTable({"torques": -1.0}, 0.02, 1)
    with pytest.raises(ValueError, match=r"rewards.joint_pos_fine: unknown parameter\(s\) \['sigma'\]; known: \['scale'\]"):
        RW.RewardTable({"joint_pos_fine": {"weight": 1.0, "sigma": 2.0}}, 0.02, 1)
    with pytest.raises(ValueError, match=r"rewards.joint_pos_fine.scale: expected a number, got 'ten'"):
        RW.RewardTable({"joint_pos_fine": {"weight": 1.0, "scale": "ten"}}, 0.02, 1)


def test_paper_weights_are_the_default_config():
    cfg = load_config(cfgmod.CONFIG_DIR / "lowlevel.yaml")
    w = {k: v["weight"] for k, v in cfg["rewards"].items()}
    assert w == {"lin_vel_tracking": 2.0, "ang_vel_tracking": 0.8, "joint_pos_tracking": 1.4, "gravity_tracking": 0.8,
                 "action_rate": -0.005, "collision": -1.0, "torque_limits": -0.2, "torques": -2e-5,
                 "joint_acc": -7e-5, "feet_acc": -1e-4, "contact_forces": -0.005}
    p = cfg["ppo"]
    assert (p["hidden_dims"], p["num_steps_per_env"], p["entropy_coef"], p["lam"], p["gamma"], p["desired_kl"],
            p["clip_param"], p["schedule"]) == ([512, 256, 128], 48, 0.002, 0.95, 0.99, 0.01, 0.2, "adaptive")


def test_set_overrides_a_reward_parameter_only_of_a_term_the_file_has():
    cfg = load_config(cfgmod.CONFIG_DIR / "lowlevel_run.yaml", overrides=["rewards.joint_pos_fine.weight=6.0"])
    assert cfg["rewards"]["joint_pos_fine"] == {"weight": 6.0, "scale": 10.0}
    with pytest.raises(ConfigError, match="rewards.TERM.PARAM=VALUE with TERM one of"):
        load_config(cfgmod.CONFIG_DIR / "lowlevel_run.yaml", overrides=["rewards.joint_pos_finer.weight=6.0"])
    with pytest.raises(ConfigError, match="expected env.KEY=VALUE"):
        load_config(cfgmod.CONFIG_DIR / "lowlevel_run.yaml", overrides=["critic.hidden=3"])


def _encode_window(lib: MotionLibrary, fld: FLD, ck: dict, clip: int, frame: int) -> LatentParams:
    """An independent encoding: the reference window centred on ``frame`` cut from the periodic clip
    by hand, normalised and fed to the encoder (not through MotionLibrary's precomputation)."""
    c = lib.clips[clip]
    state = (c.state(ck["channels"])[:-1] - ck["mean"]) / ck["std"]  # one period (last frame = first)
    idx = (frame - fld.h // 2 + np.arange(fld.h)) % len(state)
    with torch.no_grad():
        ph, f, a, b = fld.encode(torch.from_numpy(state[idx].T[None].astype(np.float32)))
    return LatentParams(ph.numpy() % 1.0, f.numpy(), a.numpy(), b.numpy())


def _phase_rate_by_hand(lib: MotionLibrary, fld: FLD, ck: dict, clip: int) -> np.ndarray:
    """Cycles per second the hand-encoded phase of every frame goes round over the clip's loop."""
    p = lib.period[clip]
    ph = np.concatenate([_encode_window(lib, fld, ck, clip, k).phase for k in range(p + 1)])  # frame p = frame 0
    turns = (np.unwrap(2 * np.pi * ph, axis=0)[-1] - np.unwrap(2 * np.pi * ph, axis=0)[0]) / (2 * np.pi)
    np.testing.assert_allclose(turns, np.round(turns), atol=1e-4)  # a looping clip: whole turns
    return np.round(turns) * lib.clips[clip].fps / p


def test_start_latents_hold_the_clips_phase_rate_not_the_fft_frequency(library, fld_and_ck):
    fld, ck = fld_and_ck
    for clip in range(len(library)):
        want = _phase_rate_by_hand(library, fld, ck, clip)
        lat = library.start_latent(np.array([clip]), np.array([7]))
        np.testing.assert_allclose(lat.frequency[0], want, atol=1e-9)
        enc = library.latent_at(np.array([clip]), np.array([7]))
        np.testing.assert_allclose(lat.phase, enc.phase)
        np.testing.assert_allclose(lat.amplitude, enc.amplitude)
    # whole turns, the wrap from the last frame to the first counted, backwards and still phases too
    from anymal_prior_training.envs.motion_library import _phase_cycles
    k = np.arange(90) / 90
    rng = np.random.default_rng(0)
    ph = np.stack([(3 * k + 0.01 * rng.standard_normal(90)) % 1, (-2 * k) % 1, (0.4 + 0.02 * rng.standard_normal(90)) % 1], -1)
    np.testing.assert_array_equal(_phase_cycles(ph), [3, -2, 0])


def test_reset_starts_on_the_reference_and_observations_follow_the_layout(env, library, fld_and_ck):
    fld, ck = fld_and_ck
    obs = env.get_observations()
    assert obs["policy"].shape == (8, env.policy_layout.size) and obs["critic"].shape == (8, env.critic_layout.size)
    sl = env.policy_layout.slices()
    ref = env.lib.reference(env.clip, env.frame)
    np.testing.assert_allclose(obs["policy"][:, sl["joint_pos"]].numpy(), ref["joint_pos"] - R.DEFAULT_Q, atol=1e-5)
    per_frame = np.flatnonzero(~env.propagated)
    assert len(per_frame) and env.propagated.any()  # the seed gives both kinds
    for i in per_frame:
        want = _encode_window(library, fld, ck, env.clip[i], env.frame[i]).observation(library.fab_mean, library.fab_std)
        np.testing.assert_allclose(obs["policy"][i, sl["latent"]].numpy(), want[0], atol=1e-4)
    g = obs["policy"][:, sl["projected_gravity"]].numpy()
    np.testing.assert_allclose(np.linalg.norm(g, axis=1), 1.0, atol=1e-5)


def test_propagated_latents_advance_by_f_dt_and_pick_the_matching_frame(library, fld_and_ck):
    fld, ck = fld_and_ck
    cfg = load_config(cfgmod.CONFIG_DIR / "lowlevel_run.yaml", num_envs=6)
    cfg["env"].update(propagated_fraction=1.0, latent_noise_phase=0.0, latent_noise_fab=0.0, switch_interval_s=[0.0, 0.0])
    env = LowLevelEnv(cfg, library, seed=3)
    start = [_encode_window(library, fld, ck, env.clip[i], env.frame[i]) for i in range(6)]
    for i, lat in enumerate(start):  # the start latent's frequency is the clip's phase rate
        lat.frequency = _phase_rate_by_hand(library, fld, ck, env.clip[i])[None]
    steps = 10
    for _ in range(steps):
        env.step(torch.zeros(6, 12))
    sl = env.policy_layout.slices()
    obs = env.get_observations()["policy"][:, sl["latent"]].numpy()
    for i in range(6):
        if env.episode_length_buf[i] != steps:
            continue  # fell and was reset: nothing to compare
        want = start[i].advance(env.dt, steps)  # the documented propagation, held f, a, b
        np.testing.assert_allclose(obs[i], want.observation(library.fab_mean, library.fab_std)[0], atol=1e-4)

    # the reference is the frame whose encoded phase the latent names: ask for frame k's own phases
    clip = np.array([0, 0, 1, 1])
    k = np.array([3, 20, 7, 30])
    lat = library.latent_at(clip, k)
    guess = k + np.array([5, -6, 2, -8])
    np.testing.assert_array_equal(library.match_phase(clip, guess, lat.phase, lat.amplitude), k)


class _CentreIsChannelIndex(torch.nn.Module):
    """A stand-in FLD decoder whose reconstruction of channel d is d (normalised units)."""

    def __init__(self, fld: FLD, dims: int):
        super().__init__()
        self.h, self.dims = fld.h, dims

    def latent(self, phase, f, a, b):
        return torch.zeros(len(phase), 4, self.h)

    def decode(self, z):
        return torch.arange(self.dims, dtype=torch.float32)[None, :, None].expand(len(z), self.dims, self.h)


def test_decoded_joint_positions_pick_the_joint_channels_by_name_in_physical_units(library, fld_and_ck):
    fld, ck = fld_and_ck
    chans = list(ck["channels"])
    stub = _CentreIsChannelIndex(fld, len(chans))
    lib = MotionLibrary.__new__(MotionLibrary)
    lib.__dict__.update(library.__dict__, _fld=stub)
    got = lib.decoded_joint_pos(library.latent_at(np.array([0, 1]), np.array([0, 5])))
    d = np.array([chans.index(f"joint_pos_{j}") for j in R.JOINT_NAMES])
    np.testing.assert_allclose(got, np.tile(d * ck["std"][d] + ck["mean"][d], (2, 1)), rtol=1e-6)


def test_motions_switch_mid_episode_without_a_reset(library):
    cfg = load_config(cfgmod.CONFIG_DIR / "lowlevel_run.yaml", num_envs=8)
    cfg["env"]["switch_interval_s"] = [0.1, 0.1]
    env = LowLevelEnv(cfg, library, seed=2)
    clips, switched = env.clip.copy(), False
    for _ in range(30):
        _, _, done, _ = env.step(torch.zeros(8, 12))
        switched |= bool(((env.clip != clips) & ~done.numpy() & (env.episode_length_buf.numpy() > 5)).any())
        clips = env.clip.copy()
    assert switched


def test_steps_auto_resets_and_reports_time_outs(env):
    env.max_episode_length = 5
    seen_timeout = False
    for _ in range(12):
        obs, rew, done, extras = env.step(torch.zeros(8, 12))
        assert rew.shape == (8,) and done.dtype == torch.bool and torch.isfinite(rew).all()
        seen_timeout |= bool(extras["time_outs"].any())
        assert (env.episode_length_buf <= 5).all()
    assert seen_timeout


def test_falling_robot_terminates(env):
    # throw every robot on its back
    qpos, qvel = env.backend.qpos.copy(), env.backend.qvel.copy()
    qpos[:, 2], qpos[:, 3:7] = 0.3, [0.0, 1.0, 0.0, 0.0]
    env.backend.set_state(np.arange(8), qpos, qvel)
    _, _, done, extras = env.step(torch.zeros(8, 12))
    assert done.all() and extras["log"]["Episode/fall_rate"] == 1.0 and not extras["time_outs"].any()


def test_the_backend_counts_the_physics_steps_the_motor_envelope_clipped(env):
    """torque_saturated is the share of a control step's physics steps whose PD torque the motor's
    speed-torque envelope cut (the evaluation's measure of what the motor could not give)."""
    q = env.backend.qpos[:, env.backend.qadr].copy()
    far = q.copy()
    far[:4] += 2.0                              # 160 N m demanded from robots 0-3: over the 80 N m limit
    env.backend.step(far, env.timing.decimation)
    sat = env.backend.read()["torque_saturated"]
    assert sat.shape == (8, 12) and (sat[:4] == 1.0).all()
    lo, hi = env.actuation.torque_bounds(np.zeros(12))
    assert (sat[4:] == 0.0).all() and hi.max() < 160.0  # held where they stand: nothing clipped


def test_focus_clips_take_their_share_of_the_draws_and_a_name_matching_none_is_refused(library):
    cfg = load_config(cfgmod.CONFIG_DIR / "lowlevel_run.yaml", num_envs=8,
                      overrides=["env.focus_clips=[trot]", "env.focus_fraction=1.0"])
    env = LowLevelEnv(cfg, library, seed=2)
    trot = [k for k, c in enumerate(library.clips) if "trot" in c.name]
    assert len(trot) == 1 and len(library.clips) == 2
    for _ in range(5):
        env.reset_envs(np.arange(8))
        assert (env.clip == trot[0]).all()
    cfg["env"]["focus_fraction"] = 0.0  # off: both clips drawn again
    env = LowLevelEnv(cfg, library, seed=2)
    drawn = set()
    for _ in range(5):
        env.reset_envs(np.arange(8))
        drawn |= set(env.clip.tolist())
    assert drawn == {0, 1}
    cfg["env"]["focus_clips"] = ["trot", "gallop"]
    with pytest.raises(ConfigError, match="gallop"):
        LowLevelEnv(cfg, library, seed=2)


def _deviation_rates(cfg, library, steps: int) -> list[float]:
    cfg["env"].update(push_max_vel=0.0, switch_interval_s=[0.0, 0.0])
    env = LowLevelEnv(cfg, library, seed=3)
    rates = []
    for _ in range(steps):  # zero actions: the robots stop while the references walk on at 1 m/s
        _, _, _, extras = env.step(torch.zeros(8, 12))
        rates.append(extras["log"].get("Episode/deviation_rate", 0.0))
    return rates


def test_standing_through_a_moving_reference_ends_the_episode(library):
    run = _deviation_rates(load_config(cfgmod.CONFIG_DIR / "lowlevel_run.yaml", num_envs=8), library, 100)
    assert max(run) > 0.0  # 1 m behind the reference within 2 s
    paper = _deviation_rates(load_config(cfgmod.CONFIG_DIR / "lowlevel.yaml", num_envs=8), library, 100)
    assert max(paper) == 0.0  # the paper's config has no such termination


def test_a_few_ppo_iterations_run(env, tmp_path):
    from rsl_rl.runners import OnPolicyRunner

    cfg = load_config(cfgmod.CONFIG_DIR / "lowlevel_run.yaml", num_envs=8)
    cfg["ppo"]["num_steps_per_env"] = 8
    rc = runner_config(cfg)
    runner = OnPolicyRunner(env, rc, log_dir=str(tmp_path), device="cpu")
    runner.learn(2)
    assert (tmp_path / "model_1.pt").exists()
    policy = runner.get_inference_policy()
    with torch.no_grad():
        a = policy(env.get_observations())
    assert a.shape == (8, 12) and torch.isfinite(a).all()
