"""Small but real exports for tests: an FLD trained for one epoch, a low-level policy after one PPO
iteration, and a randomly initialised student, all through the shipped export code."""

from __future__ import annotations

import pathlib

import torch

from anymal_prior_training import config as cfgmod
from anymal_prior_training.fld.train import SCHEMA as FLD_SCHEMA
from anymal_prior_training.fld.train import train as train_fld
from anymal_prior_training.lowlevel import export, load_config, make_env, runner_config
from anymal_prior_training.models.student import StudentPolicy
from anymal_prior_training.motion import clip as C
from anymal_prior_training.motion import gaits
from anymal_prior_training.student import export as export_student
from anymal_prior_policy.observations import student_policy

# The trained config focuses on clips (walk_forward, trot_forward) that the tests' small libraries lack,
# and a focus matching no clip is refused; every test that trains such a library passes this override.
NO_FOCUS = "env.focus_clips=[]"


def build(root: pathlib.Path) -> dict[str, pathlib.Path]:
    from rsl_rl.runners import OnPolicyRunner

    clips = [gaits.motion("stand", 0, 0, 0, 2.0, kind="stand"), gaits.generate("walk", 0.5, seconds=2.0),
             gaits.motion("walk", 0.0, 0.0, 0.6, 2.0, kind="turn"), gaits.motion("walk", 0.0, 0.0, -0.6, 2.0, kind="turn")]
    for c in clips:
        C.save(c, root / "data" / f"{c.name}.npz")
    fcfg = cfgmod.load(cfgmod.CONFIG_DIR / "fld.yaml", FLD_SCHEMA,
                       {"epochs": 1, "propagation_horizon": 2, "hidden_channels": 8, "window_stride": 16,
                        "num_mini_batches": 1, "holdout_fraction": 0.0})
    train_fld(fcfg, clips, root / "fld", progress=False)
    cfg = load_config(cfgmod.CONFIG_DIR / "lowlevel_run.yaml", num_envs=4, overrides=[NO_FOCUS])
    cfg["ppo"].update(num_steps_per_env=4, save_interval=1)
    torch.manual_seed(0)
    env = make_env(cfg, root / "fld", str(root / "data"))
    runner = OnPolicyRunner(env, runner_config(cfg), log_dir=str(root / "run"), device="cpu")
    runner.learn(1)
    export(root / "run" / "model_0.pt", root / "lowlevel", cfg, root / "fld", str(root / "data"))
    torch.manual_seed(0)
    export_student(StudentPolicy(student_policy().size, hidden=16, head=(32,)), root / "lowlevel", root / "student",
                   trained="no: random initialisation (test fixture)")
    return {"lowlevel": root / "lowlevel", "student": root / "student", "fld": root / "fld", "data": root / "data",
            "config": cfg}
