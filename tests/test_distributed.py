"""Distributed PPO: `torchrun --nproc_per_node 2` over gloo on this CPU, a couple of iterations."""

from __future__ import annotations

import os
import re
import subprocess
import sys

from anymal_prior_training import config as cfgmod
from tiny_exports import NO_FOCUS


def test_two_ranks_train_in_sync(tiny_exports, tmp_path):
    out = tmp_path / "run"
    env = dict(os.environ, OMP_NUM_THREADS="1")
    p = subprocess.run([sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2",
                        "-m", "anymal_prior_training.lowlevel", "train",
                        "--config", str(cfgmod.CONFIG_DIR / "lowlevel_run.yaml"), "--fld", str(tiny_exports["fld"]),
                        "--data", str(tiny_exports["data"]), "--num-envs", "4", "--threads", "1", "--iterations", "2",
                        "--out", str(out), "--set", "ppo.num_steps_per_env=4", "ppo.save_interval=1", NO_FOCUS],
                       capture_output=True, text=True, timeout=600, env=env)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    ranks = dict(re.findall(r"rank (\d)/2: seed \d+, actor parameters ([0-9a-f]+)", p.stdout))
    assert set(ranks) == {"0", "1"}, p.stdout[-2000:]
    # each rank stepped its own environments with its own seed, yet the all-reduced updates keep one policy
    assert re.search(r"rank 0/2: seed 0", p.stdout) and re.search(r"rank 1/2: seed 1", p.stdout)
    assert ranks["0"] == ranks["1"]
    assert (out / "model_1.pt").exists()  # rank 0 writes the checkpoints
