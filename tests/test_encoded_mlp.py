"""The teacher's input encoders (ppo.encoders, models/encoded_mlp.py): shapes, each encoder sees its
slice only, PPO trains it as actor and critic, the ONNX export is the torch actor, a distillation
teacher with encoders loads its PPO actor, and the default ({}) is the plain MLP as before."""

import json

import numpy as np
import pytest
import torch
from rsl_rl.env import VecEnv
from rsl_rl.models import MLPModel
from rsl_rl.utils import resolve_class
from tensordict import TensorDict

from anymal_prior_sim.params import ConfigError
from anymal_prior_training import config as cfgmod
from anymal_prior_training.highlevel import load_config
from anymal_prior_training.lowlevel import runner_config
from anymal_prior_training.models.encoded_mlp import EncodedMLPModel, resolve, teacher_layout

ENCODERS = {"foot_scan": {"hidden_dims": [16, 8], "parts": 4}, "sparse_lidar": [32, 8], "privileged": [8]}
GAUSSIAN = {"class_name": "GaussianDistribution", "init_std": 0.3}
SIZE = teacher_layout().size


def _cfg(encoders=ENCODERS, **ppo):
    cfg = load_config(cfgmod.CONFIG_DIR / "highlevel_run.yaml", num_envs=6,
                      overrides=[f"ppo.encoders={json.dumps(encoders)}"])
    cfg["ppo"].update(hidden_dims=[32, 16], **ppo)
    return cfg


def _model(encoders=ENCODERS, output_dim=28, distribution=GAUSSIAN, batch=5):
    obs = TensorDict({"policy": torch.randn(batch, SIZE)}, batch_size=[batch])
    m = EncodedMLPModel(obs, {"actor": ["policy"]}, "actor", output_dim, [32, 16], "elu", True, distribution,
                        encoders=resolve(encoders))
    return m, obs


class SyntheticEnv(VecEnv):
    """Random observations of the teacher's shapes: what PPO needs, without physics."""

    def __init__(self, num_envs: int = 6) -> None:
        self.num_envs, self.num_actions, self.device, self.cfg = num_envs, 28, "cpu", {}
        self.max_episode_length = 100
        self.episode_length_buf = torch.zeros(num_envs, dtype=torch.long)
        self.gen = torch.Generator().manual_seed(0)
        self._obs = self._draw()

    def _draw(self):
        t = torch.randn(self.num_envs, SIZE, generator=self.gen)
        return TensorDict({"policy": t, "critic": t}, batch_size=[self.num_envs])

    def get_observations(self):
        return self._obs

    def step(self, actions):
        self._obs = self._draw()
        dones = torch.rand(self.num_envs, generator=self.gen) < 0.1
        return self._obs, torch.randn(self.num_envs, generator=self.gen), dones, {"time_outs": dones.float()}


def _runner(cfg, log_dir=None):
    from rsl_rl.runners import OnPolicyRunner

    torch.manual_seed(0)
    return OnPolicyRunner(SyntheticEnv(cfg["env"]["num_envs"]), runner_config(cfg, "highlevel"), log_dir=log_dir,
                          device="cpu")


def test_the_named_slices_are_the_teachers_layout_terms():
    sl, got = teacher_layout().slices(), resolve({"foot_scan": [8], "sparse_lidar": [8], "privileged": [8],
                                                  "proprioception": [8]})
    assert got["input_size"] == SIZE == 580
    r = {n: s["ranges"] for n, s in got["slices"].items()}
    assert r["foot_scan"] == [[sl["foot_scan"].start, sl["foot_scan"].stop]] == [[48, 256]]  # 4 feet x 52 points
    assert r["sparse_lidar"] == [[sl["sparse_lidar"].start, sl["sparse_lidar"].stop]]
    assert r["privileged"] == [[sl["foot_force"].start, sl["push"].stop]] == [[564, 580]]
    assert r["proprioception"] == [[sl["base_lin_vel"].start, sl["last_action"].stop]] == [[0, 45]]


def test_output_shapes_and_the_heads_input():
    m, obs = _model()
    assert m(obs).shape == (5, 28) and m(obs, stochastic_output=True).shape == (5, 28)
    # rest: 580 - 208 - 288 - 16 = 68 inputs; encoders 4 x 8 + 8 + 8
    assert m.mlp[0].in_features == 68 + 32 + 8 + 8
    critic, obs = _model(output_dim=1, distribution=None)
    assert critic(obs).shape == (5, 1)
    assert list(m.encoders) == ["foot_scan", "sparse_lidar", "privileged"]  # layout order, whatever the key order
    again, _ = _model({"privileged": [8], "sparse_lidar": [32, 8], "foot_scan": {"hidden_dims": [16, 8], "parts": 4}})
    assert list(again.encoders) == list(m.encoders) and again.state_dict().keys() == m.state_dict().keys()


def test_each_encoder_sees_only_its_slice():
    m, _ = _model()
    m.eval()
    enc = resolve(ENCODERS)["slices"]
    x = torch.randn(7, SIZE)
    with torch.no_grad():
        for name, s in enc.items():
            inside = torch.zeros(SIZE, dtype=torch.bool)
            for a, b in s["ranges"]:
                inside[a:b] = True
            y = m.encoders[name](x)
            outside = x + torch.where(inside, 0.0, 1.0) * torch.randn_like(x) * 5
            torch.testing.assert_close(m.encoders[name](outside), y, rtol=0, atol=0)
            assert not torch.allclose(m.encoders[name](x + inside * torch.randn_like(x)), y)
        # the shared per-foot encoder: one foot's points move that foot's output only
        a = enc["foot_scan"]["ranges"][0][0]
        feet = m.encoders["foot_scan"](x).reshape(7, 4, 8)
        x1 = x.clone()
        x1[:, a + 52:a + 104] += 1.0  # foot 1
        moved = m.encoders["foot_scan"](x1).reshape(7, 4, 8)
        torch.testing.assert_close(moved[:, [0, 2, 3]], feet[:, [0, 2, 3]], rtol=0, atol=0)
        assert not torch.allclose(moved[:, 1], feet[:, 1])
        # the same points under another foot give the same output there: the weights are shared
        x2 = x.clone()
        x2[:, a:a + 52] = x[:, a + 52:a + 104]
        torch.testing.assert_close(m.encoders["foot_scan"](x2).reshape(7, 4, 8)[:, 0], feet[:, 1])
        # the head sees the unencoded inputs themselves (normalised): one of them moves the action
        x3 = x.clone()
        x3[:, teacher_layout().slices()["goal"]] += 1.0
        td = lambda v: TensorDict({"policy": v}, batch_size=[7])  # noqa: E731
        assert not torch.allclose(m(td(x3)), m(td(x)))


def test_a_ppo_update_trains_the_encoders_and_a_checkpoint_resumes(tmp_path):
    cfg = _cfg(num_steps_per_env=4, num_mini_batches=2, num_learning_epochs=1, save_interval=1)
    runner = _runner(cfg, str(tmp_path / "run"))
    assert type(runner.alg.actor) is EncodedMLPModel and type(runner.alg.critic) is EncodedMLPModel
    before = {k: v.clone() for k, v in runner.alg.actor.state_dict().items()}
    critic_before = {k: v.clone() for k, v in runner.alg.critic.state_dict().items()}
    runner.learn(1)
    after = runner.alg.actor.state_dict()
    for k in ("encoders.foot_scan.net.0.weight", "encoders.sparse_lidar.net.2.weight", "encoders.privileged.net.0.weight",
              "mlp.0.weight", "obs_normalizer._mean"):
        assert not torch.equal(before[k], after[k]), k
    assert not torch.equal(critic_before["encoders.sparse_lidar.net.0.weight"],
                           runner.alg.critic.state_dict()["encoders.sparse_lidar.net.0.weight"])
    again = _runner(cfg)
    again.load(str(tmp_path / "run" / "model_0.pt"))
    for k, v in again.alg.actor.state_dict().items():
        torch.testing.assert_close(v, after[k])


def test_the_onnx_export_is_the_torch_actor(tmp_path):
    import onnxruntime as ort

    cfg = _cfg(num_steps_per_env=4, num_mini_batches=2, num_learning_epochs=1)
    runner = _runner(cfg)
    runner.learn(1)  # normaliser and weights away from their initial values
    runner.export_policy_to_onnx(str(tmp_path), "policy.onnx")
    sess = ort.InferenceSession(str(tmp_path / "policy.onnx"))
    assert [i.name for i in sess.get_inputs()] == ["obs"] and sess.get_inputs()[0].shape[-1] == SIZE
    obs = runner.env.get_observations()
    # rsl-rl's export has a batch of one, as the plain MLP's
    got = np.concatenate([sess.run(None, {"obs": row[None]})[0] for row in obs["policy"].numpy()])
    want = runner.get_inference_policy()(obs).detach().numpy()
    np.testing.assert_allclose(got, want, atol=1e-5)
    jit = torch.jit.script(runner.alg.get_policy().as_jit())
    torch.testing.assert_close(jit(obs["policy"]), torch.as_tensor(want), atol=1e-5, rtol=1e-5)


def test_the_default_is_the_plain_mlp_and_checkpoints_keep_their_architecture(tmp_path):
    plain = load_config(cfgmod.CONFIG_DIR / "highlevel_run.yaml")
    assert plain["ppo"]["encoders"] == {} and load_config(cfgmod.CONFIG_DIR / "highlevel.yaml")["ppo"]["encoders"] == {}
    rc = runner_config(plain, "highlevel")
    assert rc["actor"]["class_name"] == rc["critic"]["class_name"] == "MLPModel" and "encoders" not in rc["actor"]
    cfg = _cfg(encoders={})
    runner = _runner(cfg)
    assert type(runner.alg.actor) is MLPModel
    runner.save(str(tmp_path / "plain.pt"))
    encoded = _runner(_cfg())
    with pytest.raises(RuntimeError, match=r"encoders none \(a plain MLP\), this one \['foot_scan', 'privileged', "
                                           r"'sparse_lidar'\] \(ppo.encoders\)"):
        encoded.load(str(tmp_path / "plain.pt"))
    again = _runner(cfg)
    again.load(str(tmp_path / "plain.pt"))  # a plain checkpoint loads into the default as before


def test_the_shipped_teacher_loads_into_the_default_and_acts_as_its_export():
    """The committed teacher (a plain MLP) loads strictly into the default config's actor and
    critic and into the default distillation teacher, and its actor is its shipped ONNX graph."""
    import onnxruntime as ort

    from anymal_prior_training.checkpoints import load_checkpoint
    from anymal_prior_training.distillation import TeacherInStudentUnits, distillation_config
    from anymal_prior_training.highlevel import REPO

    teacher = REPO / "training" / "artifacts" / "teacher"
    cfg = load_config(cfgmod.CONFIG_DIR / "highlevel_run.yaml", num_envs=4)
    runner = _runner(cfg)
    runner.load(str(teacher / "checkpoint.pt"), load_cfg={"actor": True, "critic": True, "optimizer": False})
    obs = runner.env.get_observations()
    want = runner.get_inference_policy()(obs).detach().numpy()
    sess = ort.InferenceSession(str(teacher / "policy.onnx"))
    got = np.concatenate([sess.run(None, {sess.get_inputs()[0].name: row[None]})[0] for row in obs["policy"].numpy()])
    np.testing.assert_allclose(got, want, atol=1e-5)
    student = {"num_steps_per_env": 4, "save_interval": 1, "num_learning_epochs": 1, "gradient_length": 2,
               "learning_rate": 1e-3, "max_grad_norm": 1.0, "head_dims": [8], "gru_hidden": 8, "gru_layers": 1,
               "action_noise_std": 0.02}
    klass, kwargs = resolve_class(distillation_config({"student": student, "teacher": cfg}, [[1.0] * 4] * 3, 0)["teacher"])
    assert klass is TeacherInStudentUnits and "encoders" not in kwargs
    td = TensorDict({"teacher": torch.zeros(1, SIZE), "nominal": torch.zeros(1, 16)}, batch_size=[1])
    klass(td, {"teacher": ["teacher"]}, "teacher", 28, **kwargs).load_state_dict(
        load_checkpoint(teacher / "checkpoint.pt")["actor_state_dict"])


def test_bad_encoders_name_the_key_and_the_form():
    path = cfgmod.CONFIG_DIR / "highlevel_run.yaml"
    for value, message in (("[128, 64]", r"'encoders': expected \{\} \(the plain MLP\) or a mapping of slice name"),
                           ("{terrain: [64]}", r"'encoders': unknown slice 'terrain'; expected one of .*'foot_scan'"),
                           ("{foot_scan: 64}", r"'encoders.foot_scan': expected list of >= 1 int"),
                           ("{foot_scan: {hidden_dims: [8], parts: 5}}", r"'encoders.foot_scan.parts': 5 does not divide"),
                           ("{foot_scan: {dims: [8]}}", r"'encoders.foot_scan': expected \{hidden_dims"),
                           ("{privileged: [8], push: [4]}", r"'push' and 'privileged' both take the term 'push'")):
        with pytest.raises(ConfigError, match=message):
            load_config(path, overrides=[f"ppo.encoders={value}"])
    with pytest.raises(ValueError, match="laid out for a 580-input observation"):
        EncodedMLPModel(TensorDict({"policy": torch.zeros(1, 100)}, batch_size=[1]), {"actor": ["policy"]}, "actor", 28,
                        encoders=resolve(ENCODERS))


def test_a_distillation_teacher_with_encoders_loads_the_ppo_actor():
    """distillation_config builds the teacher with the teacher config's encoders; its state dict
    is the PPO actor's, loaded strictly, and it acts as that actor in the student's units."""
    from anymal_prior_training.distillation import EncodedTeacherInStudentUnits, TeacherInStudentUnits, distillation_config
    from anymal_prior_training.envs.highlevel_env import absolute_action

    ppo = _runner(_cfg(num_steps_per_env=4, num_mini_batches=2, num_learning_epochs=1))
    ppo.learn(1)
    fab_std = np.abs(np.random.default_rng(0).normal(1.0, 0.2, (3, 4))).tolist()
    student = {"num_steps_per_env": 4, "save_interval": 1, "num_learning_epochs": 1, "gradient_length": 2,
               "learning_rate": 1e-3, "max_grad_norm": 1.0, "head_dims": [8], "gru_hidden": 8, "gru_layers": 1,
               "action_noise_std": 0.02}
    for encoders, cls in ((ENCODERS, EncodedTeacherInStudentUnits), ({}, TeacherInStudentUnits)):
        cfg = _cfg(encoders=encoders)
        tcfg = distillation_config({"student": student, "teacher": cfg}, fab_std, latent_start=0)["teacher"]
        klass, kwargs = resolve_class(tcfg)
        assert klass is cls
        n = 3
        obs = TensorDict({"teacher": torch.randn(n, SIZE), "student": torch.randn(n, 10), "nominal": torch.randn(n, 16)},
                         batch_size=[n])
        teacher = klass(obs, {"teacher": ["teacher"]}, "teacher", 28, **kwargs)
        if encoders:
            teacher.load_state_dict(ppo.alg.actor.state_dict())  # strict, as rsl-rl's Distillation.load
            e = cfg["env"]
            ppo.alg.actor.eval()
            rel = ppo.alg.actor(TensorDict({"policy": obs["teacher"]}, batch_size=[n])).clamp(-e["clip_actions"], e["clip_actions"])
            want = absolute_action(rel, obs["nominal"], torch.tensor(fab_std, dtype=torch.float32), e["latent_phase_scale"],
                                   e["residual_scale"])
            torch.testing.assert_close(teacher(obs), want)


def test_highlevel_export_of_a_teacher_with_encoders(tmp_path):
    """The shipped export path (highlevel.export) on the real environment: ONNX + manifest whose
    graph is the checkpoint's actor, the encoders recorded in the manifest's training config."""
    import onnxruntime as ort
    from rsl_rl.runners import OnPolicyRunner

    from anymal_prior_training.envs.frozen_prior import FrozenPrior
    from anymal_prior_training.envs.highlevel_env import HighLevelEnv
    from anymal_prior_training.highlevel import REPO, export, keep_run_state

    cfg = _cfg()
    cfg["env"].update({"num_envs": 2, "terrain": "flat", "curriculum": False, "push_interval_s": 0.0,
                       "payload_range": [0.0, 0.0]})
    env = HighLevelEnv(cfg, FrozenPrior(REPO / "training" / "artifacts" / "lowlevel"))
    assert env.layout == teacher_layout()  # the layout the encoders' slices are resolved in
    torch.manual_seed(0)
    runner = OnPolicyRunner(env, runner_config(cfg, "highlevel"), log_dir=None, device="cpu")
    keep_run_state(runner, env)  # saved as training saves it: with the action settings export checks
    runner.save(str(tmp_path / "model_0.pt"))
    m = export(tmp_path / "model_0.pt", tmp_path / "teacher", cfg)
    assert m["training"]["config"]["ppo"]["encoders"] == ENCODERS and m["observation_size"] == SIZE
    obs = env.get_observations()["policy"][:1]
    sess = ort.InferenceSession(str(tmp_path / "teacher" / "policy.onnx"))
    got = sess.run(None, {"obs": obs.numpy()})[0]
    want = runner.get_inference_policy()(env.get_observations())[:1].detach().numpy()
    np.testing.assert_allclose(got, want, atol=1e-5)
