# The low-level run the shipped prior (iteration 16500) is trained with: configs/lowlevel.yaml (the
# paper's tables) with these deviations, one line each with its measurement (eval_lowlevel unless
# said; how each came in, run by run: training/artifacts/lowlevel/LINEAGE.md):
#  - contact_forces: only force above 350 N, weight -1e-5 (paper -0.005 sum F^2): as written a standing robot pays -320/s against <= +5/s of all tracking (measured -733/s vs +1.3/s in the first iterations).
#  - joint_acc -2.5e-7 (paper -7e-5; legged_gym's ANYmal value): as written -110/s at the start of training.
#  - lin_vel_tracking sigma 0.25 (paper 1): with the paper's kernel standing still keeps 85 % of the term against a 0.4 m/s backward or sideways reference (here 53 %).
#  - ang_vel_tracking scale 1.5 (paper 0.8): the paper's keeps 32 % against a 1.2 rad/s turn; at 1.5 the trot arcs' yaw rate rose from +0.18 / -0.26 to +0.37 / -0.37 rad/s.
#  - joint_pos_tracking weight 2.8, scale 3 (paper 1.4, 2): scale 3 keeps 12 % / 2 % of the term at the pace's 0.24 / canter's 0.33 rad (scale 6: 1.6 % / 0.2 %).
#  - joint_pos_fine weight 4, scale 10 (not in the paper): a narrow kernel beside the broad one, which still pays 70 % at the walk's 0.10 rad a joint; walk / trot 0.103 / 0.084 -> 0.072 / 0.061 rad in 1,000 iterations.
#  - max_heading_error 0.6 rad, max_position_error 1.0 m (not in the paper; DeepMimic's early termination): without it the prior stood through turns in place, backward and sideways clips (joint amplitude 0.02 rad against 0.15).
#  - sampling_floor 0.3 (not in the paper): 70 % of the motions drawn by velocity-tracking error; uniform sampling left the clips the prior could not yet do at a 1/34 share each.
#  - focus_clips [walk_forward, trot_forward], focus_fraction 0.4 (not in the paper): walk / trot 0.057 / 0.060 rad per frame at 16500 (0.075 / 0.059 at 15500 before the walk focus).
#  - entropy_coef 0 (paper 0.002): under the bonus the action noise climbed (0.10 -> 0.12 in 275 iterations), and noise of std 0.29 had held the joints 0.05-0.09 rad off the reference.
#  - desired_kl 0.02 (paper 0.01): at action std 0.11 the adaptive rate had fallen to 3.4e-5; no clear gain measured, kept because the shipped line was trained with it.
#  - num_learning_epochs 2 (paper 5): at equal wall time mean reward 6.6 vs 4.9 after 24.5 min (training/artifacts/ppo_epochs_ab).
# Everything else is the paper's.
env:
  num_envs: 256                # the paper: 4096 on a GPU; trained at 512 (--num-envs 512) on the CPU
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
  sampling_floor: 0.3          # 30 % uniform, 70 % in proportion to each clip's velocity error: see header
  focus_clips: [walk_forward, trot_forward]  # clip-name parts drawn for focus_fraction of the motions: see header
  focus_fraction: 0.4
  max_heading_error: 0.6       # [rad] early termination on deviation from the reference (DeepMimic): see header
  max_position_error: 1.0      # [m] same, planar position integrated from the reference's velocities
  backend: batch               # batch: mujoco.batch on CPU threads; warp: MuJoCo Warp (envs/warp_backend.py)
  warp_device: cuda:0          # where the warp backend runs (cpu works, slowly)

rewards:
  lin_vel_tracking:   {weight: 2.0, sigma: 0.25}       # paper 2 exp(-|v - v_ref|^2): see header
  ang_vel_tracking:   {weight: 0.8, scale: 1.5}        # paper 0.8 exp(-0.8 |w - w_ref|^2): see header
  joint_pos_tracking: {weight: 2.8, scale: 3.0}        # paper 1.4 exp(-2 sum (q - q_ref)^2): see header
  joint_pos_fine:     {weight: 4.0, scale: 10.0}       # not in the paper: see header
  gravity_tracking:   {weight: 0.8, scale: 3.0}        # 0.8 exp(-3 |g - g_ref|^2)
  action_rate:        {weight: -0.005}                 # -0.005 sum (a_t - a_t-1)^2
  collision:          {weight: -1.0}                   # -sum_{thigh, shank} c_k
  torque_limits:      {weight: -0.2, soft_ratio: 1.0}  # -0.2 sum max(|tau| - tau_lim, 0)
  torques:            {weight: -2.0e-5}                # -2e-5 sum tau^2
  joint_acc:          {weight: -2.5e-7}                # paper -7e-5: see header
  feet_acc:           {weight: -1.0e-4}                # -1e-4 sum |v_f,t - v_f,t-1|^2
  contact_forces:     {weight: -1.0e-5, threshold: 350.0} # paper -0.005 sum F^2: see header

ppo:
  hidden_dims: [512, 256, 128]  # actor and critic MLP
  num_steps_per_env: 48
  entropy_coef: 0.0             # paper 0.002: see header
  learning_rate: 1.0e-3         # initial value of the adaptive schedule
  schedule: adaptive
  lam: 0.95
  gamma: 0.99
  desired_kl: 0.02               # paper 0.01: see header
  clip_param: 0.2
  num_learning_epochs: 2         # paper 5: see header
  num_mini_batches: 4           # the paper's mini-batch 49152 = 4096 x 48 / 4
  init_noise_std: 1.0
  save_interval: 25
