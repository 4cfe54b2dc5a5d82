"""Joint RMSE against the reference shifted in time: is the remaining error a lag? (tenth session)

  python training/artifacts/lowlevel/logs/s10_lag_check.py EXPORT_DIR

Run from the repository root on an export (`lowlevel export ... --out EXPORT_DIR`); the figures in the
README are from an export of 13200: git show 1e1d77b:training/artifacts/lowlevel_wip/checkpoint.pt
Prints, per motion, the RMSE at shift 0, the shift in control steps (-3..+9) that minimises it, and the
per-joint-type RMSE.
"""
import pathlib, sys, numpy as np
from anymal_prior_training import eval_lowlevel as E
from anymal_prior_training.lowlevel import make_env, make_library
pol = pathlib.Path(sys.argv[1]); fld = pathlib.Path("training/artifacts/fld_steer_h101"); data = "data/motions/synthetic_steer"
cfg = E.eval_config(6.0)
lib = make_library(fld, data); n = len(lib)
env = make_env(dict(cfg, env=dict(cfg["env"], num_envs=2 * n)), fld, data, library=lib)
policy, _ = E.load_policy(pol, env)
ids = np.arange(2 * n); E.start_motions(env, ids % n, ids >= n)
steps = int(round(6.0 / env.dt)); rec = E.run(env, policy, steps)
settle = int(round(1.0 / env.dt))
print("dt", env.dt)
for k in range(n):
    c = lib.clips[k]
    q = rec["q"][settle:, k]; r = rec["q_ref"][settle:, k]
    # reference frames at a fixed clip: shift the reference by s steps (robot at t vs ref at t - s)
    res = []
    for s in range(-3, 10):
        a = q[10:-10]; b = rec["q_ref"][settle + 10 - s: settle + len(q) - 10 - s, k]
        res.append((s, float(np.sqrt(((a - b) ** 2).mean()))))
    best = min(res, key=lambda x: x[1])
    # per joint type rmse (HAA, HFE, KFE) at shift 0
    e = q - r; pj = np.sqrt((e ** 2).mean(0))
    print(f"{c.name[10:40]:32s} rmse0 {res[3][1]:.3f} best shift {best[0]:+d} steps rmse {best[1]:.3f}  HAA {pj[0::3].mean():.3f} HFE {pj[1::3].mean():.3f} KFE {pj[2::3].mean():.3f}  refvel_rms {np.sqrt((np.diff(r,axis=0)/env.dt)**2).mean():.2f}")
