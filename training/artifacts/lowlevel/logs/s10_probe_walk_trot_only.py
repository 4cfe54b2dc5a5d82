"""Specialist probe of the tenth session (its checkpoints not committed; `env.focus_clips` does this now): the shipped training, sampling only the clips named in SPEC_CLIPS."""
import os, sys, numpy as np
from anymal_prior_training.envs import lowlevel_env as L
from anymal_prior_training import lowlevel
want = os.environ["SPEC_CLIPS"].split(",")
orig = L.LowLevelEnv._sample_motion
def sample(self, ids):
    orig(self, ids)
    allowed = np.array([i for i, c in enumerate(self.lib.clips) if any(w in c.name for w in want)])
    self.clip[ids] = self.rng.choice(allowed, len(ids))
    self.frame[ids] = self.rng.integers(0, self.lib.period[self.clip[ids]])
L.LowLevelEnv._sample_motion = sample
sys.exit(lowlevel.main(sys.argv[1:]))
