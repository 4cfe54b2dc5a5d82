# Low-level imitation policy (the motion prior), the paper as written. Rewards: the paper's Table
# "Reward Equations for Low-Level Policy" line for line (per-step reward = weight x term x dt, as in
# Isaac Gym); PPO: the paper's Table "Training Hyperparameters for PPO"; environment values: public
# ANYmal configs. configs/lowlevel_run.yaml is what the shipped prior is trained with (its header
# lists each deviation with its measurement; docs/training.md puts both tables side by side).
env:
  num_envs: 256                # the paper: 4096 on a GPU (docs/training.md: the CPU scale)
  nthread: 2
  episode_length_s: 20.0
  clip_actions: 100.0
  friction_range: [0.5, 1.25]
  payload_range: [-1.0, 5.0]   # [kg] on the base
  push_interval_s: 15.0
  push_max_vel: 1.0            # [m/s] planar velocity kick
  min_base_height: 0.25        # [m] terminate below
  max_tilt: 0.7                # terminate when tilted more than asin(0.7) = 44 deg (upside down too)
  reset_yaw_range: 3.14159
  # gains, limits, rates and the action scale are robot.Actuation / robot.Timing (one definition)
  propagated_fraction: 0.5     # episodes whose latent is propagated from an encoded start (fld/latent.py)
  latent_noise_phase: 0.005    # [cycles] per step, propagated latents
  latent_noise_fab: 0.05       # [dataset std] once per motion, propagated latents
  switch_interval_s: [3.0, 8.0]  # a new motion (no reset) after U(lo, hi) s; [0, 0] is off
  sampling_floor: 1.0          # share of motions drawn uniformly; the rest by tracking error (1.0: all uniform)
  focus_clips: []               # clip-name parts drawn for focus_fraction of the motions (not in the paper; [] is off)
  focus_fraction: 0.0
  max_heading_error: 0.0       # [rad] end an episode whose heading left the reference's by more (0: off)
  max_position_error: 0.0      # [m] end an episode whose planar position left the reference's by more (0: off)
  backend: batch               # batch: mujoco.batch on CPU threads; warp: MuJoCo Warp (envs/warp_backend.py)
  warp_device: cuda:0          # where the warp backend runs (cpu works, slowly)

rewards:
  lin_vel_tracking:   {weight: 2.0, sigma: 1.0}        # 2 exp(-|v - v_ref|^2)
  ang_vel_tracking:   {weight: 0.8, scale: 0.8}        # 0.8 exp(-0.8 |w - w_ref|^2)
  joint_pos_tracking: {weight: 1.4, scale: 2.0}        # 1.4 exp(-2 sum (q - q_ref)^2)
  gravity_tracking:   {weight: 0.8, scale: 3.0}        # 0.8 exp(-3 |g - g_ref|^2)
  action_rate:        {weight: -0.005}                 # -0.005 sum (a_t - a_t-1)^2
  collision:          {weight: -1.0}                   # -sum_{thigh, shank} c_k
  torque_limits:      {weight: -0.2, soft_ratio: 1.0}  # -0.2 sum max(|tau| - tau_lim, 0)
  torques:            {weight: -2.0e-5}                # -2e-5 sum tau^2
  joint_acc:          {weight: -7.0e-5}                # -7e-5 sum qdd^2
  feet_acc:           {weight: -1.0e-4}                # -1e-4 sum |v_f,t - v_f,t-1|^2
  contact_forces:     {weight: -0.005, threshold: 0.0} # -0.005 sum F^2 (unworkable in our units: lowlevel_run.yaml)

ppo:
  hidden_dims: [512, 256, 128]  # actor and critic MLP
  num_steps_per_env: 48
  entropy_coef: 0.002
  learning_rate: 1.0e-3         # initial value of the adaptive schedule
  schedule: adaptive
  lam: 0.95
  gamma: 0.99
  desired_kl: 0.01
  clip_param: 0.2
  num_learning_epochs: 5
  num_mini_batches: 4           # the paper's mini-batch 49152 = 4096 x 48 / 4
  init_noise_std: 1.0
  save_interval: 25
