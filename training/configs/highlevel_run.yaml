# The high-level run we train: configs/highlevel.yaml (the paper's tables) with the two
# regularisation terms rescaled exactly as configs/lowlevel_run.yaml rescales them for the prior
# (the paper keeps the low-level's regularisation for the high-level; as written, in our units, they
# swamp the task: measured on this environment with zero actions (a probe: 8 robots, 60 steps): contact_forces
# -691 per second and joint_acc -7.1 per second against heading_velocity +0.97):
#  - contact_forces: only force above 350 N, weight -1e-5 (paper -0.005 sum F^2);
#  - joint_acc: -2.5e-7 (paper -7e-5; legged_gym's ANYmal value).
# and the swing fold as the residual's nominal (env.swing_fold 0.3, below; the paper's residuals are around 0).
# Everything else is highlevel.yaml's.
env:
  num_envs: 128                # the paper: 4096 on a GPU; 16 robots per terrain type here
  nthread: 2
  terrain: curriculum          # the course whose tiles are the robots' worlds (anymal_prior_sim.terrain)
  tile_size: 10.0              # [m] the generator's tiles
  worlds: tiles                # each robot steps in a world of its own tile, or all in one world of the whole course
  curriculum: true             # each terrain type's tiles as levels, easiest first (tile_worlds.Curriculum)
  curriculum_levels: 10        # the course's rows of difficulty 0..1 (legged_gym's 10; the paper evaluates 5)
  step_height: [0.02, 0.25]    # [m] stairs at difficulty 0 and 1 (generator: 0.05): the prior alone trips on 3-5 cm steps, climbs 2 cm ones
  terrain_shares: {flat: 0.5, stairs_up: 2, stairs_down: 2, slope_up: 1, slope_down: 1, boxes: 1.5, boxes_obstacles: 1.5, obstacles: 1}  # robots per terrain type, relative (tile_worlds.robots_per_type; {}: an equal split): 6 on flat, 24 on each stairs type
  start_level: 1               # robots start on levels 0..start_level
  curriculum_random_share: 0.0  # of each type's robots outside the game, on a level drawn from all levels each episode (tile_worlds.Curriculum); not in the paper
  difficulty: 0.5              # of every tile, where the course has one difficulty (a single tile, mixed)
  seed: 0
  prior: training/artifacts/lowlevel   # the frozen low-level export (manifest, ONNX, weights-only checkpoint)
  nominal: goal_steered        # what a zero latent action runs: motion control's choice for the goal, or walk_forward
  nominal_motion: walk_forward # the walk_forward nominal, and the student's start motion (a part of a motion name of the prior)
  latent_phase_scale: 0.05     # [cycles] per unit of the latent action's phase entries
  residual_scale: 0.2          # [prior action units] per unit of the residual action
  swing_fold: 0.3              # [rad] nominal residual: knee fold (hip half, opposite) on unloaded legs (envs/swing_fold.py); 0: none (the paper's
                               # residuals around 0; the shipped teacher trained with 0.3 from run s26b, and runs before it with 0)
  clip_actions: 100.0
  spawn_jitter: 0.06           # spawn within +-0.06 x a tile's size of its centre: on its flat 2 m platform, where eval_highlevel and legged_gym start a robot (0.25 until run s18b)
  episode_length_s: 20.0
  goal_interval_s: 10.0        # T: a new goal this often (two per episode)
  goal_distance: [1.0, 5.0]    # [m] from the robot, a random direction, on its tile
  goal_margin: 0.75            # [m] goals at least this far inside the tile's edges
  reach_radius: 0.5            # [m] a goal counts as reached this close at the end of its interval (curriculum, logs)
  velocity_command: [0.5, 1.5] # [m/s] v_cmd (the policy node sends 1.0: inside the range, not at its edge)
  friction_range: [0.5, 1.25]
  payload_range: [-1.0, 5.0]
  push_interval_s: 15.0
  push_max_vel: 1.0
  min_base_height: 0.25        # [m] above the terrain under the base
  max_tilt: 0.7

# "Reward Equations for High-Level Policy" (main experiments):
rewards:
  position_tracking: {weight: 15.0, reach_time: 1.0, radius: 2.0}  # 15 r_reach; T_r is not given in the paper (1 s: ours)
  heading_velocity:  {weight: 5.0, min_distance: 0.15, unit_direction: 1.0}  # 5 r_vel; unit_direction 0: <v, d> as the paper writes it
  overspeed:         {weight: 0.0}                                 # not in the paper: max(|v| - v_cmd, 0)^2 (0: off, the paper's table)
  feet_edge:         {weight: 0.0}                                 # not in the paper: loaded feet on a step's edge (envs/foot_edges.py; 0: off)
  joint_residual:    {weight: -0.1}                                # -0.1 sum a_res^2
  action_rate:       {weight: -0.005}                              # -0.005 sum (a_res,t - a_res,t-1 + a_t - a_t-1)^2, on a + a_res
  collision:         {weight: -1.0}                                # -sum_{thigh, shank} c_k
  stand_still:       {weight: -1.0, lin: 2.5, ang: 1.0, radius: 0.15}  # -2.5 |v|^2 - |w|^2 (at the goal: ours)
  stand_pose:        {weight: -1.0, joint: 0.2, tilt: 5.0, radius: 0.15}  # -0.2 sum (q - q*)^2 - 5 (g_x^2 + g_y^2) (at the goal: ours)
  torque_limits:     {weight: -0.2, soft_ratio: 1.0}               # -0.2 sum max(|tau| - tau_lim, 0)
  termination:       {weight: -200.0}                              # -200
  torques:           {weight: -2.0e-5}                             # -2e-5 sum tau^2
  joint_acc:         {weight: -2.5e-7}                             # paper -7e-5: see header
  feet_acc:          {weight: -1.0e-4}                             # -1e-4 sum |v_f,t - v_f,t-1|^2
  contact_forces:    {weight: -1.0e-5, threshold: 350.0}           # paper -0.005 sum F^2: see header

# "Reward Equations for High-Level Policy in Extended Experiments" (the minimal table):
rewards_minimal:
  position_tracking: {weight: 15.0, reach_time: 1.0, radius: 2.0}
  heading_velocity:  {weight: 5.0, min_distance: 0.15}
  joint_residual:    {weight: -0.5}
  collision:         {weight: -1.0}
  termination:       {weight: -200.0}

ppo:
  hidden_dims: [512, 256, 128]
  num_steps_per_env: 24        # the paper: 48; 128 x 24 keeps today's 3,072 samples an update with twice the robots
  entropy_coef: 0.002
  learning_rate: 1.0e-3
  schedule: adaptive
  lam: 0.95
  gamma: 0.99
  desired_kl: 0.01
  clip_param: 0.2
  num_learning_epochs: 5
  num_mini_batches: 4
  init_noise_std: 0.3          # not in the paper: per-step noise on latents in dataset std (0.05-cycle phase units) and residuals
  residual_noise_std: 1.0     # the residual entries' noise std, set at a run's start, fresh or resumed (0: keep init_noise_std or the resumed one); 1.0: 0.1 rad a joint
  latent_noise_std: 0.0       # the latent entries' noise std, set at a run's start as residual_noise_std (0: keep);
                              # the adaptive schedule's KL is mostly the latents' mean shift (highlevel.set_latent_noise)
  residual_head_lr_scale: 1.0  # the residual output rows' learning rate over the schedule's shared one (residual_head.py); 1.0: off, rsl-rl's
  noise_correlation: 0.0       # AR(1) coefficient per control step of the action noise (models/colored_noise.py); 0: white, rsl-rl's; 0.9 at 50 Hz: 0.19 s
  noise_correlated_from: 0     # the first action entry the correlation applies to: 0 all, 16 the residuals only (latents white)
  encoders: {}                # small MLPs on input slices before the actor and critic (models/encoded_mlp.py): {} one MLP
                              # on all inputs; e.g. {foot_scan: {hidden_dims: [32, 16], parts: 4}, sparse_lidar: [64, 32],
                              # privileged: [16, 8]} (the paper's encoders, sizes ours; docs/training.md: what they cost)
  save_interval: 25
