"""Distillation of the teacher into the student: the teacher's actions turned into the student's
form run the very same robot, the loss takes the phase the short way round, the exported student
is the trained rsl-rl model, and the runtime student feeds itself its last latent command."""

import json

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from anymal_prior_policy.latent import LatentParams
from anymal_prior_policy.observations import student_policy
from anymal_prior_policy.runtime import LowLevel, Student
from anymal_prior_training import config as cfgmod
from anymal_prior_training import student as S
from anymal_prior_training.distillation import action_scale, latent_loss
from anymal_prior_training.envs.frozen_prior import FrozenPrior
from anymal_prior_training.envs.highlevel_env import HighLevelEnv, absolute_action
from anymal_prior_training.highlevel import REPO
from anymal_prior_training.models.student import StudentPolicy

PRIOR = REPO / "training" / "artifacts" / "lowlevel"
TEACHER = REPO / "training" / "artifacts" / "highlevel_wip" / "checkpoint.pt"


@pytest.fixture(scope="module")
def prior():
    return FrozenPrior(PRIOR)


def _cfg(num_envs=4):
    cfg = S.load_config(cfgmod.CONFIG_DIR / "student.yaml", num_envs=num_envs)
    cfg["teacher"]["env"].update({"terrain": "flat", "push_interval_s": 0.0, "payload_range": [0.0, 0.0]})
    return cfg


def test_absolute_action_is_the_same_in_numpy_and_torch(prior):
    rng = np.random.default_rng(0)
    a, nom = rng.normal(size=(5, 28)), rng.normal(size=(5, 16))
    want = absolute_action(a, nom, prior.fab_std, 0.05, 0.2)
    got = absolute_action(torch.tensor(a), torch.tensor(nom), torch.tensor(prior.fab_std), 0.05, 0.2)
    np.testing.assert_allclose(got.numpy(), want, atol=1e-12)
    np.testing.assert_allclose(want[:, 16:], 0.2 * a[:, 16:])
    np.testing.assert_allclose(want[:, 0:16:4], nom[:, 0:16:4] + 0.05 * a[:, 0:16:4])
    # a nominal with a residual part (the swing fold): the residual is read around it
    res = rng.normal(size=(5, 12))
    with_res = absolute_action(a, np.concatenate([nom, res], -1), prior.fab_std, 0.05, 0.2)
    np.testing.assert_allclose(with_res[:, :16], want[:, :16])
    np.testing.assert_allclose(with_res[:, 16:], res + 0.2 * a[:, 16:])


@pytest.mark.parametrize("fold", [0.0, 0.3])
def test_the_teachers_action_in_student_form_moves_the_robot_the_same(prior, fold):
    cfg = _cfg()
    cfg["teacher"]["env"]["swing_fold"] = fold  # the residual's nominal: none, or the swing fold
    teacher_env = HighLevelEnv(cfg["teacher"], prior, seed=4)
    student_env = S.make_env(cfg, seed=4)
    rng = np.random.default_rng(1)
    folded = 0.0
    for _ in range(5):
        nominal = student_env.get_observations()["nominal"].numpy().astype(np.float64)
        np.testing.assert_allclose(nominal[:, :16], teacher_env.nominal.command(), atol=1e-6)
        np.testing.assert_allclose(nominal[:, 16:], teacher_env.nominal_residual(), atol=1e-6)
        folded = max(folded, np.abs(nominal[:, 16:]).max())
        a = rng.normal(0, 0.5, (4, 28))
        a[:, 0:16:4] = 0.0  # no phase shift: the two nominals stay one (below, with one they part)
        teacher_env.step(torch.tensor(a, dtype=torch.float32))
        student_env.step(torch.tensor(absolute_action(a, nominal, prior.fab_std, 0.05, 0.2), dtype=torch.float32))
        np.testing.assert_allclose(student_env.command, teacher_env.command, atol=1e-5)
        np.testing.assert_allclose(student_env.state["qpos"], teacher_env.state["qpos"], atol=1e-4)
    # a phase shift: the student's nominal goes on from the phase it ran, the teacher's runs free
    nominal = student_env.get_observations()["nominal"].numpy().astype(np.float64)
    assert (folded > 0.0) == (fold > 0.0)  # with a fold, some foot was off the ground and folded
    a = np.zeros((4, 28))
    a[:, 0:16:4] = 2.0  # 0.1 cycles
    full = absolute_action(a, nominal, prior.fab_std, 0.05, 0.2)
    ran = full[:, :16]
    student_env.step(torch.tensor(full, dtype=torch.float32))
    teacher_env.step(torch.tensor(a, dtype=torch.float32))
    f = nominal[:, 1:16:4]
    np.testing.assert_allclose(student_env.nominal.phase, (ran[:, 0:16:4] + f * student_env.dt) % 1.0, atol=1e-6)
    np.testing.assert_allclose(teacher_env.nominal.phase, (nominal[:, 0:16:4] + f * teacher_env.dt) % 1.0, atol=1e-6)
    obs = student_env.get_observations()
    assert set(obs.keys()) == {"teacher", "student", "nominal"}
    layout = student_policy(208, 288, prior.channels)
    assert obs["student"].shape == (4, layout.size)
    clean = obs["teacher"][:, : layout.size].numpy()
    noisy = obs["student"].numpy()
    sl = layout.slices()
    assert not np.allclose(noisy[:, sl["joint_vel"]], clean[:, sl["joint_vel"]])  # the student's is noisy
    np.testing.assert_array_equal(noisy[:, sl["goal"]], clean[:, sl["goal"]])      # the goal is not
    np.testing.assert_array_equal(noisy[:, sl["latent"]], clean[:, sl["latent"]])  # nor its own last command


def test_the_loss_takes_the_phase_the_short_way_round(prior):
    scale = action_scale(prior.fab_std.tolist(), 0.05, 0.2)
    t = torch.zeros(1, 28)
    near = t.clone()
    near[0, 0] = 0.99  # phase of channel 0: 0.01 cycles from 0 the short way
    far = t.clone()
    far[0, 0] = 0.5
    assert latent_loss(near, t, scale).item() == pytest.approx((0.01 / 0.05) ** 2 / 28, rel=1e-4)
    assert latent_loss(far, t, scale).item() == pytest.approx((0.5 / 0.05) ** 2 / 28, rel=1e-4)
    f = t.clone()
    f[0, 1] = prior.fab_std[0, 0]  # one dataset std of channel 0's frequency
    assert latent_loss(f, t, scale).item() == pytest.approx(1 / 28, rel=1e-4)
    r = t.clone()
    r[0, 20] = 0.2  # one unit of the teacher's residual action
    assert latent_loss(r, t, scale).item() == pytest.approx(1 / 28, rel=1e-4)


def test_distillation_runs_and_the_export_is_the_trained_student(prior, tmp_path):
    from anymal_prior_training.checkpoints import load_checkpoint

    cfg = _cfg(num_envs=4)
    cfg["student"].update(num_steps_per_env=15, num_learning_epochs=1, save_interval=1)
    env = S.make_env(cfg, seed=0)
    runner = S.make_runner(cfg, env, str(tmp_path / "run"))
    runner.load(str(TEACHER))
    teacher_ck = load_checkpoint(TEACHER)
    for k, v in teacher_ck["actor_state_dict"].items():  # the PPO actor's weights, as they are
        torch.testing.assert_close(runner.alg.teacher.state_dict()[k], v)
    before = {k: v.clone() for k, v in runner.alg.student.state_dict().items()}
    runner.learn(2)
    after = runner.alg.student.state_dict()
    assert any(not torch.equal(before[k], after[k]) for k in before if "rnn" in k or "mlp" in k)
    ck_path = tmp_path / "run" / "model_1.pt"
    model = S.load_student(ck_path, cfg, env)
    # the exported module is the rsl-rl student, step by step with its hidden state
    rsl = runner.alg.student
    rsl.eval()
    rsl.reset()
    h = model.initial_state(2)
    obs = torch.randn(6, 2, model.obs_dim)
    with torch.no_grad():
        for k in range(6):
            want = rsl(TensorDict({"student": obs[k]}, batch_size=[2]))
            got, h = model(obs[k], h)
            torch.testing.assert_close(got, want, atol=1e-5, rtol=1e-5)
    m = S.export(model, PRIOR, tmp_path / "student", trained="test", start_motion="walk_forward")
    assert m["start_motion"] == "synthetic_walk_forward_vx+0.58_vy+0.00_wz+0.00"
    ll = LowLevel(PRIOR)
    st = Student(tmp_path / "student", ll, 208, 288)
    np.testing.assert_allclose(st.last_command, ll.motions[ll.motion_index(m["start_motion"])]["start_latent"])
    values = {"base_lin_vel": np.zeros(3), "base_ang_vel": np.zeros(3), "projected_gravity": np.array([0, 0, -1.0]),
              "joint_pos": np.zeros(12), "joint_vel": np.zeros(12), "last_action": np.zeros(12), "goal": np.array([2.0, 0.0]),
              "velocity_command": np.array([1.0]), "foot_scan": np.zeros(208), "sparse_lidar": np.full(288, 10.0)}
    cmd, res = st.act(values)
    np.testing.assert_array_equal(st.last_command, cmd)  # observed next tick
    # the runtime's observation is the training layout with the latent of the command it ran last
    latent = LatentParams.from_command(cmd, ll.channels).observation(ll.fab_mean, ll.fab_std)
    obs2 = st.layout.build({**{k: np.asarray(v)[None] for k, v in values.items()}, "latent": latent[None]})
    h_before = st.h.copy()
    cmd2, _ = st.act(values)
    a2, _ = model(torch.from_numpy(obs2), torch.from_numpy(h_before))
    np.testing.assert_allclose(cmd2, a2[0, :16].detach().numpy(), atol=1e-4)
    st.reset()
    assert np.abs(st.h).sum() == 0 and np.array_equal(st.last_command, st.start_command)
    manifest = json.loads((tmp_path / "student" / "manifest.json").read_text())
    assert [t["name"] for t in manifest["observation"]][-1] == "latent"
    # the evaluation runs the same student on noisy observations
    from anymal_prior_training.eval_highlevel import evaluate

    row = evaluate(ck_path, cfgmod.CONFIG_DIR / "student.yaml", "flat", 2, 4.5, 0.5, 0.5, student=True)
    assert row["trials"] == 2 and row["falls"] == 0 and 4.0 < row["final_distance_m"]["mean"] < 5.0  # 0.5 s: still far
    assert row["falls_after_contact"] == {"front_shank": 0, "hind_shank": 0, "thigh": 0, "none": 0}


def test_the_students_cone_is_held_from_one_lidar_scan_to_the_next(prior):
    """As the node's: its sparse cone comes from the last 10 Hz scan, 0-4 steps old, each robot on
    its own phase; the teacher's is cast every step."""
    import dataclasses

    from anymal_prior_policy.extero_noise import ExteroNoiseConfig
    from anymal_prior_training.envs.highlevel_env import StudentObservation

    cfg = _cfg()
    cfg["teacher"]["env"].update({"terrain": "obstacles", "difficulty": 1.0})
    quiet = dataclasses.replace(ExteroNoiseConfig(**cfg["noise"]["extero"]), range_std=0.0, range_dropout=0.0)
    env = HighLevelEnv(cfg["teacher"], prior, seed=2, student=StudentObservation(cfg["noise"]["proprio"], quiet, 5))
    lay = env.student_layout.slices()["sparse_lidar"]
    tlay = env.layout.slices()["sparse_lidar"]
    seen, changes, teacher_changes = [], np.zeros(4, int), np.zeros(4, int)
    last = env.get_observations()
    for _ in range(20):
        obs, _, done, _ = env.step(torch.zeros(4, 28))
        assert not done.any()
        changes += (obs["student"][:, lay] != last["student"][:, lay]).any(1).numpy()
        teacher_changes += (obs["teacher"][:, tlay] != last["teacher"][:, tlay]).any(1).numpy()
        seen.append(obs["student"][:, lay].numpy())
        last = obs
    assert (changes <= 4).all() and (changes >= 3).all(), changes  # a new scan every 5 steps
    assert (teacher_changes >= 15).all(), teacher_changes


def test_a_resume_continues_the_student_with_the_teacher_it_is_given(tmp_path, capsys):
    """`student train --resume CKPT --teacher OTHER`: the student goes on from CKPT, the labels come
    from OTHER (not from the teacher weights CKPT carries)."""
    from anymal_prior_training.checkpoints import load_checkpoint

    resume = REPO / "training" / "artifacts" / "student_wip" / "checkpoint.pt"
    teacher = TEACHER  # the earlier teacher: not the one the shipped student's checkpoint carries
    old = load_checkpoint(resume)
    new_teacher = load_checkpoint(teacher)["actor_state_dict"]
    assert any(not torch.equal(old["teacher_state_dict"][k], v) for k, v in new_teacher.items())  # they differ
    out = tmp_path / "run"
    assert S.main(["train", "--teacher", str(teacher), "--resume", str(resume), "--out", str(out),
                   "--num-envs", "2", "--iterations", "1",
                   "--set", "env.swing_fold=0.0"]) == 0  # that teacher trained without the fold
    saved = sorted(out.glob("model_*.pt"), key=lambda p: int(p.stem.split("_")[1]))[-1]
    ck = load_checkpoint(saved)
    assert int(saved.stem.split("_")[1]) >= old["iter"]  # the student's iterations go on from the resumed ones
    for k, v in new_teacher.items():
        torch.testing.assert_close(ck["teacher_state_dict"][k], v)
    # its checkpoints carry the student's curriculum levels, and a resume from one restores them
    assert "curriculum" in ck["infos"]
    capsys.readouterr()
    assert S.main(["train", "--teacher", str(teacher), "--resume", str(saved), "--out", str(tmp_path / "again"),
                   "--num-envs", "2", "--iterations", "1", "--set", "env.swing_fold=0.0"]) == 0
    assert "curriculum levels of" in capsys.readouterr().out
    # the export ships beside the ONNX graph the checkpoint without its optimizer
    assert S.main(["export", "--checkpoint", str(saved), "--out", str(tmp_path / "export")]) == 0
    slim = load_checkpoint(tmp_path / "export" / "checkpoint.pt")
    assert "optimizer_state_dict" in ck and not any("optimizer" in k for k in slim)
    assert (tmp_path / "export" / "student.onnx").exists() and slim["iter"] == ck["iter"]
    for k, v in ck["student_state_dict"].items():
        torch.testing.assert_close(slim["student_state_dict"][k], v)


def test_reconstruction_decodes_the_teachers_noiseless_terms_and_trains_the_belief(prior, tmp_path):
    """``student.reconstruction_weight`` > 0: a decoder on the GRU's output reconstructs the teacher
    observation's exteroception and privileged terms; its loss is logged apart from the behaviour
    loss, trains the decoder and the GRU, and the export (which drops the decoder) is unchanged."""
    from anymal_prior_training.distillation import RECONSTRUCTED, load_student_state

    cfg = _cfg(num_envs=4)
    cfg["student"].update(num_steps_per_env=15, num_learning_epochs=1, save_interval=1, reconstruction_weight=1.0,
                          reconstruction_dims=[32])
    env = S.make_env(cfg, seed=0)
    runner = S.make_runner(cfg, env, str(tmp_path / "run"))
    runner.load(str(TEACHER))
    student = runner.alg.student
    teacher = env.layout.slices()
    assert student.decoder is not None
    assert student.reconstruction_index.tolist() == [i for n in RECONSTRUCTED for i in range(teacher[n].start, teacher[n].stop)]
    assert student.decoder(torch.zeros(1, cfg["student"]["gru_hidden"])).shape[-1] == sum(
        teacher[n].stop - teacher[n].start for n in RECONSTRUCTED)
    before = {k: v.clone() for k, v in student.state_dict().items()}
    runner.learn(2)
    after = student.state_dict()
    assert any(not torch.equal(before[k], after[k]) for k in before if k.startswith("decoder."))
    # the decoder's loss reaches the GRU: its gradient there is not zero
    obs = env.get_observations()
    student.train()
    student.reset()
    runner.alg.optimizer.zero_grad()
    student(obs)
    dec, target = student.reconstructed
    assert dec.shape == target.shape and torch.equal(target, obs["teacher"][..., student.reconstruction_index])
    torch.nn.functional.mse_loss(dec, target).backward()
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for n, p in student.named_parameters() if n.startswith("rnn."))
    # no decoder in the rollout's (no-grad) forward
    student.reconstructed = None
    with torch.no_grad():
        student(obs)
    assert student.reconstructed is None
    # the export is the student without the decoder; a student without one loads into a config with one and back
    ck_path = tmp_path / "run" / "model_1.pt"
    model = S.load_student(ck_path, cfg, env)
    assert not any("decoder" in k for k in model.state_dict())
    plain = _cfg(num_envs=4)
    S.load_student(ck_path, plain, S.make_env(plain, seed=0))  # the decoder dropped
    ck = torch.load(ck_path, weights_only=False)
    no_decoder = {k: v for k, v in ck["student_state_dict"].items() if not k.startswith("decoder.")}
    assert load_student_state(student, no_decoder) is True  # a fresh decoder
    with pytest.raises(ValueError, match="does not fit"):
        load_student_state(student, {k: v for k, v in no_decoder.items() if not k.startswith("mlp.")})


def test_train_set_overrides_student_and_teacher_env_values_and_names_a_bad_one():
    from anymal_prior_sim.params import ConfigError

    cfg = S.load_config(cfgmod.CONFIG_DIR / "student.yaml", 2,
                        ["student.reconstruction_weight=0.5", "env.swing_fold=0.15"])
    assert cfg["student"]["reconstruction_weight"] == 0.5
    assert cfg["teacher"]["env"]["swing_fold"] == 0.15  # a teacher run's own --set, on top of env_overrides
    assert cfg["teacher"]["env"]["push_interval_s"] == 15.0  # env_overrides still hold
    with pytest.raises(ConfigError, match="swing_fold.*expected float in"):
        S.load_config(cfgmod.CONFIG_DIR / "student.yaml", 2, ["env.swing_fold=2"])
    with pytest.raises(ConfigError, match="reconstruction_weight.*expected float in"):
        S.load_config(cfgmod.CONFIG_DIR / "student.yaml", 2, ["student.reconstruction_weight=-1"])
    with pytest.raises(ConfigError, match="expected student.KEY=VALUE"):
        S.load_config(cfgmod.CONFIG_DIR / "student.yaml", 2, ["ppo.gamma=0.9"])
