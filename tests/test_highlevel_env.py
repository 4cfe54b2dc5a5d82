"""The high-level teacher's environment: the frozen prior is the shipped one, a zero latent action
walks the nominal motion, observations follow the layout, goals and terminations as documented."""

import shutil

import numpy as np
import pytest
import torch

from anymal_prior_policy.latent import LatentParams, propagate
from anymal_prior_policy.manifest import ManifestError
from anymal_prior_policy.observations import student_policy, teacher_policy
from anymal_prior_policy.policy_core import Odom, goal_in_base as goal_in_base_one
from anymal_prior_policy.runtime import Proprio
from anymal_prior_sim import robot as R
from anymal_prior_sim.params import ConfigError
from anymal_prior_training import config as cfgmod
from anymal_prior_training.checkpoints import load_checkpoint
from anymal_prior_training.envs.frozen_prior import FrozenPrior
from anymal_prior_training.envs.highlevel_env import HighLevelEnv, goal_in_base
from anymal_prior_training.highlevel import REPO, load_config

PRIOR = REPO / "training" / "artifacts" / "lowlevel"


@pytest.fixture(scope="module")
def prior():
    return FrozenPrior(PRIOR)


def _zero_checkpoint(cfg: dict, prior, path) -> None:
    """A teacher checkpoint whose actor outputs zeros: the nominal latent, no residual."""
    from rsl_rl.runners import OnPolicyRunner

    from anymal_prior_training.lowlevel import runner_config

    from anymal_prior_training.highlevel import keep_run_state

    env = HighLevelEnv(cfg, prior)
    runner = OnPolicyRunner(env, runner_config(cfg, "highlevel"), log_dir=None, device="cpu")
    with torch.no_grad():
        for name, p in runner.alg.actor.named_parameters():
            if name.startswith("mlp.6"):
                p.zero_()
    keep_run_state(runner, env)  # saved as training saves it: with the action settings the tools check
    runner.save(str(path))


def _cfg(**env):
    cfg = load_config(cfgmod.CONFIG_DIR / "highlevel_run.yaml", num_envs=4)
    cfg["env"].update({"terrain": "flat", "push_interval_s": 0.0, "payload_range": [0.0, 0.0], **env})
    return cfg


def test_the_frozen_prior_is_the_deploy_paths_prior(prior):
    rng = np.random.default_rng(0)
    lat = prior.start_latent("synthetic_walk_forward_vx+0.58_vy+0.00_wz+0.00")
    for _ in range(3):
        p = Proprio(rng.normal(0, 0.3, 3), rng.normal(0, 0.3, 3), np.array([0.0, 0.0, -1.0]),
                    R.DEFAULT_Q + rng.normal(0, 0.1, 12), rng.normal(0, 1.0, 12))
        last = rng.normal(0, 0.3, 12)
        want = prior.runtime.act(p, LatentParams(lat.phase[0], lat.frequency[0], lat.amplitude[0], lat.offset[0]), last)
        got = prior.act({"base_lin_vel": p.lin_vel[None], "base_ang_vel": p.ang_vel[None], "projected_gravity": p.gravity[None],
                         "joint_pos": (p.joint_pos - R.DEFAULT_Q)[None], "joint_vel": p.joint_vel[None],
                         "last_action": last[None]}, lat)
        np.testing.assert_allclose(got[0], want, atol=1e-4)


def test_a_checkpoint_that_is_not_the_exports_is_refused(tmp_path):
    shutil.copytree(PRIOR, tmp_path / PRIOR.name, ignore=shutil.ignore_patterns("eval", "logs", "*.png"))
    fld = PRIOR.parent / "fld_steer_h101"  # the manifest names its FLD beside the export
    shutil.copytree(fld, tmp_path / fld.name)
    ck = load_checkpoint(tmp_path / PRIOR.name / "checkpoint.pt")
    FrozenPrior(tmp_path / PRIOR.name)  # the copy loads as it is
    ck["actor_state_dict"]["mlp.6.bias"] += 0.01
    torch.save(ck, tmp_path / PRIOR.name / "checkpoint.pt")
    with pytest.raises(ManifestError, match="not the checkpoint this export was made from"):
        FrozenPrior(tmp_path / PRIOR.name)


def test_a_zero_latent_action_walks_the_nominal_motion(prior):
    env = HighLevelEnv(_cfg(nominal="walk_forward"), prior, seed=1)
    start = env.state["qpos"][:, :2].copy()
    yaw = R.yaw_from_quat_wxyz(env.state["qpos"][:, 3:7])
    nominal = env.nominal
    for _ in range(150):
        _, reward, done, extras = env.step(torch.zeros(4, 28))
        nominal_before, nominal = nominal, propagate(nominal, env.dt)
        np.testing.assert_allclose(extras["latent_command"].numpy(), nominal_before.command(), atol=1e-6)
        assert np.isfinite(reward.numpy()).all()
    assert not done.any()
    moved = env.state["qpos"][:, :2] - start
    forward = moved[:, 0] * np.cos(yaw) + moved[:, 1] * np.sin(yaw)
    assert (forward > 0.8).all(), forward  # 3 s of the 0.58 m/s walk, in each robot's heading


def test_observations_follow_the_teacher_layout(prior):
    env = HighLevelEnv(_cfg(), prior, seed=2)
    obs = env.get_observations()["policy"].numpy()
    layout = teacher_policy(208, 288, prior.channels)
    assert obs.shape == (4, layout.size) and np.isfinite(obs).all()
    student = student_policy(208, 288)
    assert [t.name for t in layout.terms[: len(student.terms)]] == [t.name for t in student.terms]
    q = env.state["qpos"]
    goal = obs[:, layout.slices()["goal"]] / 0.2
    np.testing.assert_allclose(goal, goal_in_base(env.goal, q[:, :2], R.yaw_from_quat_wxyz(q[:, 3:7])), atol=1e-5)
    for i in range(4):  # the deploy path's goal, one robot at a time
        odom = Odom(0.0, q[i, :3], q[i, 3:7], np.zeros(3), np.zeros(3))
        np.testing.assert_allclose(goal[i], goal_in_base_one(env.goal[i], odom), atol=1e-5)
    sparse = obs[:, layout.slices()["sparse_lidar"]] / 0.1
    assert (sparse < 10.0 - 1e-3).any() and (sparse <= 10.0 + 1e-4).all()  # the flat ground in the lower bins


def test_a_fall_ends_the_episode_with_the_termination_penalty(prior):
    env = HighLevelEnv(_cfg(), prior, seed=3)
    qpos, qvel = env.backend.qpos.copy(), np.zeros_like(env.backend.qvel)
    qpos[0, 3:7] = [0.0, 1.0, 0.0, 0.0]  # upside down
    env.backend.set_state(np.array([0]), qpos[:1], qvel[:1])
    env.state = env.backend.read()
    _, reward, done, extras = env.step(torch.zeros(4, 28))
    assert done[0] and not done[1:].any() and not extras["time_outs"][0]
    assert reward[0] < reward[1:].min() - 200.0 * env.dt * 0.9
    assert env.episode_length_buf[0] == 0 and np.abs(env.state["qpos"][0, 4:6]).max() < 0.1  # reset, upright again


def test_goals_come_every_interval(prior):
    env = HighLevelEnv(_cfg(goal_interval_s=0.2), prior, seed=4)
    first = env.goal.copy()
    for _ in range(9):
        env.step(torch.zeros(4, 28))
    np.testing.assert_array_equal(env.goal, first)
    env.step(torch.zeros(4, 28))
    assert (np.linalg.norm(env.goal - first, axis=1) > 0).all()
    d = np.linalg.norm(env.goal - env.state["qpos"][:, :2], axis=1)
    assert (d <= 5.0 + 1e-6).all()


def test_bad_configs_name_the_key(prior):
    with pytest.raises(ConfigError, match="env.nominal_motion"):
        HighLevelEnv(_cfg(nominal_motion="moonwalk"), prior)
    with pytest.raises(ConfigError, match="rewards.TERM.PARAM=VALUE with TERM one of"):
        load_config(cfgmod.CONFIG_DIR / "highlevel_run.yaml", overrides=["rewards.torque.weight=1"])
    with pytest.raises(ConfigError, match="expected env.KEY=VALUE, ppo.KEY=VALUE or rewards.TERM.PARAM=VALUE"):
        load_config(cfgmod.CONFIG_DIR / "highlevel_run.yaml", overrides=["critic.hidden=3"])
    with pytest.raises(ConfigError, match="goal_distance"):
        load_config(cfgmod.CONFIG_DIR / "highlevel_run.yaml", overrides=["env.goal_distance=[1.0]"])


def test_set_overrides_a_reward_term_of_the_table_in_use():
    path = cfgmod.CONFIG_DIR / "highlevel_run.yaml"
    cfg = load_config(path, overrides=["rewards.joint_residual.weight=-0.02"])
    assert cfg["rewards"]["joint_residual"] == {"weight": -0.02}
    assert load_config(path)["rewards"]["joint_residual"] == {"weight": -0.1}
    minimal = load_config(path, minimal_rewards=True, overrides=["rewards.joint_residual.weight=-0.05"])
    assert minimal["rewards"]["joint_residual"] == {"weight": -0.05}
    with pytest.raises(ConfigError, match="TERM one of"):  # the minimal table has no torques term
        load_config(path, minimal_rewards=True, overrides=["rewards.torques.weight=-1e-5"])


def test_goal_reaching_evaluation_counts_successes_and_falls(prior, tmp_path):
    """eval_highlevel on a checkpoint whose actor outputs zeros (the goal-steered nominal)."""
    from anymal_prior_training.eval_highlevel import evaluate

    _zero_checkpoint(_cfg(), prior, tmp_path / "zero.pt")
    config = cfgmod.CONFIG_DIR / "highlevel_run.yaml"
    near = evaluate(tmp_path / "zero.pt", config, "flat", trials=4, distance=0.3, seconds=1.0, radius=1.0)
    assert (near["success"], near["falls"]) == (4, 0)  # 0.3 m away: it turns to it and stands, well within 1 m
    far = evaluate(tmp_path / "zero.pt", config, "flat", trials=4, distance=4.0, seconds=1.0, radius=0.5)
    assert far["success"] == 0 and far["final_distance_m"]["mean"] > 3.0


def test_the_goal_steered_nominal_is_motion_controls_choice(prior):
    """A zero action runs, robot by robot, the latent the policy node's motion control runs for
    the same state and goal (``PolicyCore`` on the same prior's ONNX runtime)."""
    from anymal_prior_policy.policy_core import CoreParams, Joints, PolicyCore

    env = HighLevelEnv(_cfg(nominal="goal_steered", goal_interval_s=100.0, episode_length_s=100.0,
                            goal_distance=[2.0, 4.0]), prior, seed=5)
    cores = [PolicyCore(prior.runtime, CoreParams(control="motion")) for _ in range(4)]
    motions = set()
    for t in range(60):
        q, v = env.state["qpos"], env.state["qvel"]
        want = []
        for i, core in enumerate(cores):
            odom = Odom(t * env.dt, q[i, :3], q[i, 3:7], np.zeros(3), np.zeros(3))
            if t == 0:
                assert core.set_goal(env.goal[i], odom) == ""
            res = core.tick(Joints(t * env.dt, env.state["joint_pos"][i], env.state["joint_vel"][i]), odom)
            want.append(res.latent_command)
            motions.add(res.motion)
        _, _, done, extras = env.step(torch.zeros(4, 28))
        assert not done.any()
        np.testing.assert_allclose(extras["latent_command"].numpy(), np.array(want), atol=1e-6)
    assert len(motions) > 1  # turned toward the goals, then walked: the choice changed on the way


def test_a_zero_action_walks_to_a_3m_goal_on_flat_ground(prior):
    env = HighLevelEnv(_cfg(nominal="goal_steered", goal_interval_s=100.0, episode_length_s=100.0,
                            goal_distance=[3.0, 3.0], goal_margin=0.0, tile_size=20.0), prior, seed=6)
    start = env.state["qpos"][:, :2].copy()
    np.testing.assert_allclose(np.linalg.norm(env.goal - start, axis=1), 3.0, atol=1e-9)
    for _ in range(int(15.0 / env.dt)):
        _, _, done, _ = env.step(torch.zeros(4, 28))
        assert not done.any()
    final = np.linalg.norm(env.goal - env.state["qpos"][:, :2], axis=1)
    assert (final < 0.5).all(), final


def test_goals_lie_on_the_robots_tile_and_off_the_high_obstacles(prior):
    env = HighLevelEnv(_cfg(terrain="obstacles", difficulty=1.0, goal_distance=[1.0, 5.0], spawn_jitter=0.25), prior, seed=7)
    for _ in range(20):
        env.reset_envs(np.arange(4))
        x0, x1, y0, y1 = env.worlds.tile_bounds[env.tile_of].T
        m = env.cfg["env"]["goal_margin"]
        g = env.goal
        assert ((g[:, 0] >= x0 + m - 1e-9) & (g[:, 0] <= x1 - m + 1e-9) & (g[:, 1] >= y0 + m - 1e-9) & (g[:, 1] <= y1 - m + 1e-9)).all()
        assert (env.terrain.height_at(g) < 0.5).all()


def test_the_teacher_export_acts_as_its_checkpoint(prior, tmp_path):
    """highlevel export: the ONNX graph gives the actor's mean action; the manifest names the prior
    it was trained on and the units of its action."""
    import json

    import onnxruntime as ort
    from rsl_rl.runners import OnPolicyRunner

    from anymal_prior_training.highlevel import TEACHER_FORMAT, export, keep_run_state
    from anymal_prior_training.lowlevel import runner_config

    cfg = _cfg()
    env = HighLevelEnv(cfg, prior)
    runner = OnPolicyRunner(env, runner_config(cfg, "highlevel"), log_dir=None, device="cpu")
    keep_run_state(runner, env)  # saved as training saves it: with the action settings export checks
    runner.save(str(tmp_path / "model_0.pt"))
    m = export(tmp_path / "model_0.pt", tmp_path / "teacher", cfg)
    assert m["format"] == TEACHER_FORMAT and m["observation_size"] == env.layout.size
    assert m["lowlevel"]["policy_sha256"] == prior.runtime.manifest["files"]["policy"]["sha256"]
    assert json.loads((tmp_path / "teacher" / "manifest.json").read_text())["action"]["nominal"] == cfg["env"]["nominal"]
    obs = env.get_observations()["policy"][:1]
    sess = ort.InferenceSession(str(tmp_path / "teacher" / "policy.onnx"))
    got = sess.run(None, {sess.get_inputs()[0].name: obs.numpy()})[0]
    want = runner.get_inference_policy()(env.get_observations())[:1].detach().numpy()
    np.testing.assert_allclose(got, want, atol=1e-5)


def test_paper_figures_measure_a_zero_action_policy(prior, tmp_path):
    """The CoT figure's robots follow the moving goal at the nominal's speed; without the swing fold
    a zero action adds no residual at any level, with it the figure counts the fold the robot runs."""
    from anymal_prior_training.paper_figures import cost_of_transport, residuals

    plain = ["env.swing_fold=0.0"]
    _zero_checkpoint(_cfg(swing_fold=0.0), prior, tmp_path / "zero.pt")
    config = cfgmod.CONFIG_DIR / "highlevel_run.yaml"
    cot = cost_of_transport(tmp_path / "zero.pt", config, False, 1.0, trials=2, seconds=4.0, overrides=plain)
    assert cot["falls"] == 0 and 0.4 < cot["speed_m_s"] < 0.8 and 0.3 < cot["cost_of_transport"] < 2.0, cot
    res = residuals(tmp_path / "zero.pt", config, False, "slope_up", 0.0, trials=2, seconds=1.0, overrides=plain)
    assert res["mean_abs_rad"] == 0.0 and set(res["std_rad"]) == set(R.JOINT_NAMES)
    _zero_checkpoint(_cfg(swing_fold=0.3), prior, tmp_path / "fold.pt")
    folded = residuals(tmp_path / "fold.pt", config, False, "slope_up", 0.0, trials=2, seconds=1.0,
                       overrides=["env.swing_fold=0.3"])
    assert folded["mean_abs_rad"] > 0.0  # the fold on the feet in the air


@pytest.mark.parametrize("key, std", [("residual_noise_std", 1.25), ("latent_noise_std", 0.6)])
def test_a_start_noise_std_sets_only_its_own_entries(prior, key, std):
    from rsl_rl.runners import OnPolicyRunner

    from anymal_prior_training.envs.highlevel_env import LATENT_SIZE
    from anymal_prior_training.highlevel import set_start_noise
    from anymal_prior_training.lowlevel import runner_config

    assert load_config(cfgmod.CONFIG_DIR / "highlevel_run.yaml", 4)["ppo"]["latent_noise_std"] == 0.0  # off: keep the std
    cfg = _cfg()
    runner = OnPolicyRunner(HighLevelEnv(cfg, prior), runner_config(cfg, "highlevel"), log_dir=None, device="cpu")
    before = runner.alg.actor.distribution.std_param.detach().clone()
    set_start_noise(runner, {"residual_noise_std": 0.0, "latent_noise_std": 0.0})  # 0 keeps the std
    assert torch.equal(runner.alg.actor.distribution.std_param.detach(), before)
    set_start_noise(runner, {"residual_noise_std": 0.0, "latent_noise_std": 0.0, key: std})
    now = runner.alg.actor.distribution.std_param.detach()
    own, other = (slice(LATENT_SIZE, None), slice(0, LATENT_SIZE)) if key == "residual_noise_std" else \
        (slice(0, LATENT_SIZE), slice(LATENT_SIZE, None))
    assert torch.allclose(now[own], torch.full_like(now[own], std))
    assert torch.equal(now[other], before[other])


def test_terrain_shares_split_the_curriculum_robots(prior):
    cfg = _cfg(terrain="curriculum", curriculum=True, curriculum_levels=2, tile_size=4.0,
               terrain_shares={"stairs_up": 3.0, "flat": 1.0})
    cfg["env"]["num_envs"] = 8
    env = HighLevelEnv(cfg, prior)
    names = [env.curriculum.types[k] for k in env.curriculum.type_of]
    assert sorted(names) == ["flat"] * 2 + ["stairs_up"] * 6
    cfg["env"]["terrain_shares"] = {"stairs": 1.0}
    with pytest.raises(ConfigError, match="env.terrain_shares"):
        HighLevelEnv(cfg, prior)


def test_a_resumed_run_goes_on_at_the_saved_curriculum_levels(tmp_path, capsys):
    from anymal_prior_training import highlevel as H

    small = ["--config", str(cfgmod.CONFIG_DIR / "highlevel_run.yaml"), "--iterations", "1", "--num-envs", "4",
             "--threads", "1", "--set", "env.tile_size=4.0", "env.curriculum_levels=3", "env.start_level=0",
             "env.terrain_shares={}", "ppo.num_steps_per_env=4", "ppo.save_interval=1"]
    assert H.main(["train", "--out", str(tmp_path / "a"), *small]) == 0
    first = sorted((tmp_path / "a").glob("model_*.pt"))[-1]
    ck = torch.load(first, weights_only=False)
    levels = ck["infos"]["curriculum"]["levels"]
    assert ck["infos"]["curriculum"]["num_levels"] == 3 and sum(levels.values(), []) == [0] * 4  # start level 0
    ck["infos"]["curriculum"]["levels"] = {name: [2] for name in levels}  # as if the run had climbed to the top
    torch.save(ck, tmp_path / "climbed.pt")
    assert H.main(["train", "--out", str(tmp_path / "b"), "--resume", str(tmp_path / "climbed.pt"), *small]) == 0
    assert "curriculum levels of" in capsys.readouterr().out
    resumed = torch.load(sorted((tmp_path / "b").glob("model_*.pt"))[-1], weights_only=False)
    assert sum(resumed["infos"]["curriculum"]["levels"].values(), []) == [2] * 4  # 4 steps end no episode


def test_falls_and_reached_goals_are_logged_by_terrain_type(prior):
    cfg = _cfg(terrain="curriculum", curriculum=True, curriculum_levels=2, tile_size=4.0,
               terrain_shares={"stairs_up": 1.0, "flat": 1.0})
    env = HighLevelEnv(cfg, prior, seed=3)
    kind = [env.curriculum.types[k] for k in env.curriculum.type_of]
    fallen = kind.index("stairs_up")
    qpos, qvel = env.backend.qpos.copy(), np.zeros_like(env.backend.qvel)
    qpos[fallen, 3:7] = [0.0, 1.0, 0.0, 0.0]  # upside down
    env.backend.set_state(np.array([fallen]), qpos[fallen:fallen + 1], qvel[:1])
    env.state = env.backend.read()
    _, _, done, extras = env.step(torch.zeros(4, 28))
    assert done.numpy().tolist() == [i == fallen for i in range(4)]
    log = extras["log"]
    assert log["Falls/stairs_up"].tolist() == [1.0] and "Falls/flat" not in log  # one episode ended, a stairs robot's
    # a goal interval that ends counts as reached or not, by the robot's type
    env.goal_start[:] = env.episode_length_buf.numpy() - env.goal_steps
    env.goal[:] = env.state["qpos"][:, :2]  # every robot on its goal
    _, _, _, extras = env.step(torch.zeros(4, 28))
    assert extras["log"]["Reached/flat"].tolist() == [1.0, 1.0] and extras["log"]["Reached/stairs_up"].tolist() == [1.0, 1.0]
