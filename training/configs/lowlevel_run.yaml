# The low-level run we train: configs/lowlevel.yaml (the paper's tables) with terms rescaled,
# because as written, in our units (N, rad/s^2, reward x dt), they swamp the imitation terms:
#  - contact_forces -0.005 sum F^2: a standing ANYmal-D carries ~126 N a foot, sum F^2 ~ 64,000,
#    i.e. -320 per second against at most +5 per second for all tracking terms together (measured in
#    the first iterations: -733/s vs +1.3/s). Here: only force above 350 N, weight -1e-5. (At 100 N,
#    until iteration 6275, a trot's two stance feet, ~245 N each standing, paid for every step: it
#    made stepping in place cost more than the joint-tracking term could gain, and the prior stood.)
#  - joint_acc -7e-5 sum qdd^2: -110/s at the start of training. Here: legged_gym's ANYmal value -2.5e-7.
#  - lin_vel_tracking sigma 0.25 (paper 1) and ang_vel_tracking scale 4 (paper 0.8): with the paper's
#    kernels a robot that stands still keeps 85 % of the linear term against a 0.4 m/s backward or
#    sideways reference (2 exp(-0.16) = 1.70 of 2.0) and 32 % of the angular one against a 1.2 rad/s
#    turn; the prior trained on them (iteration 4750) stood still on every non-forward clip. Here
#    standing keeps 53 % of the linear term. The angular scale was 4 until iteration 6275 and is 1.5
#    since: at 4 an arc tracked at a quarter of its yaw rate earned exp(-4 x 0.8^2) = 8 % of the term,
#    no gradient to turn more, and the trot's own roll/pitch rates (0.25 rad/s) cost 22 %. At 1.5
#    (with the 350 N threshold) the trot arcs' yaw rate went from +0.18 / -0.26 to +0.37 / -0.37 rad/s
#    in 175 iterations (eval_lowlevel on that uncommitted checkpoint, iteration 6450).
#  - max_heading_error 0.6 rad, max_position_error 1.0 m (not in the paper): early termination, as in
#    DeepMimic, when the robot's heading or position leaves the reference's, integrated from its
#    velocities since the motion began. Even with the changes above the prior stood through turns in
#    place, backward and sideways motion (joint amplitude 0.02 rad against 0.15 in the reference);
#    standing there now ends the episode within 0.5-2.5 s. 125 iterations later the prior turned in
#    place at up to 1.2 rad/s (eval_lowlevel on the uncommitted iteration 6650).
#  - sampling_floor 0.3: motions are drawn 30 % uniformly and 70 % in proportion to each clip's
#    running velocity-tracking error. Uniform sampling left the clips the prior could not yet do
#    (turning, backward, sideways: it stood still on them) at their 1/34 share each.
#  - num_learning_epochs 2 instead of 5: chosen by return per wall second on this CPU (README).
#  - joint_pos_tracking scale 6 (paper 2), since iteration 7850: with exp(-2 sum (q - q_ref)^2) a
#    robot 0.07 rad off on every joint still earns 89 % of the term, too little to move a held pose.
#    And, from iteration 8775, the action noise reset to std 0.1 (`--reset-std 0.1` on resume; it
#    had grown to 0.29): the prior held its joints 0.05-0.09 rad off the reference on every motion,
#    standing included, although the reference pose scores more on every reward term
#    (`offset_check`); trained under 0.15 rad of target noise it had chosen a crouched, wider stance.
#    Within 125 iterations of the reset the standing offset fell from 0.071 to 0.042 rad
#    (eval_lowlevel on iteration 8900, the one shipped).
#  - joint_pos_tracking weight 2.8, scale 3 (paper 1.4, 2), since iteration 9300: at scale 6 the
#    kernel exp(-6 sum (q - q_ref)^2) was dead where the prior was worst, 1.6 % of the term at the
#    pace's 0.24 rad RMSE and 0.2 % at the canter's 0.33, so nothing pulled those swings (at half the
#    reference's amplitude, `eval_lowlevel`) toward the clip; scale 3 keeps a gradient there (12 % and
#    2 %) and the doubled weight keeps the pull near the reference (the standing offset) at least
#    what it was at scale 6 (2.8 x 3 > 1.4 x 6 x exp(-0.11)).
#  - entropy_coef 0 (paper 0.002), since iteration 9650, with the noise reset to 0.1 there: under the
#    entropy bonus the action noise climbs back (0.10 -> 0.12 in 275 iterations of run H; it had
#    reached 0.29 by 8775, and that noise was what held the joints off the reference, above).
#  - desired_kl 0.02 (paper 0.01), since iteration 13425 (tenth session): at action std 0.11 the
#    adaptive schedule had brought the learning rate down to 3.4e-5. Measured: no clear gain (run S,
#    at 13700: walk / trot joint RMSE 0.092 / 0.094 per frame, against 0.096 / 0.082 at 13500
#    without it); kept because the shipped iteration was trained with it. With it, from 13500, the
#    action noise reset to std 0.05 (`--reset-std 0.05`, run C), to test whether the held offset was
#    still the noise's: it was not (standing offset 0.062 -> 0.066 rad at 13700, the one shipped).
#  - joint_pos_fine (not in the paper), scale 10, since iteration 13700 (eleventh session): a second,
#    narrow joint kernel exp(-10 sum (q - q_ref)^2) beside the broad one. The broad kernel keeps a
#    gradient on the pace and canter but is flat near the reference (at the walk's 0.10 rad a joint
#    it still pays 70 % of its term), and there the walk and the trot sat for 1,000 iterations.
#    Weight 2.0 from 13700 to 14200 (run B), 4.0 since (run D): with the focus below, walk / trot
#    joint RMSE per frame 0.103 / 0.084 at 13700 -> 0.079 / 0.075 at 14200 -> 0.072 / 0.061 at 14700
#    (README). The narrow kernel without the focus (run A, to 14200): walk 0.094, trot 0.077, and
#    the propagated canter fell.
#  - focus_clips [walk_forward, trot_forward] (not in the paper), since 13700: focus_fraction of the
#    motions drawn are one of those two clips. Alone (run F, tenth session) it moved the walk
#    (0.103 -> 0.090) and not the trot; with the narrow kernel both moved. focus_fraction 0.25 until
#    15500; from there (twelfth session) the walk alone at 0.3 to 16200 (run G: walk 0.075 -> 0.056
#    per frame and back to its reference's speed, the trot 0.059 -> 0.071), then both at 0.4 (run I:
#    at 16500, the one shipped, walk / trot 0.057 / 0.060; logs/s12_probes.txt).
# Everything else is the paper's.
# Low-level imitation policy (the motion prior). Rewards: the paper's Table "Reward Equations for
# Low-Level Policy" line for line (per-step reward = weight x term x dt, as in Isaac Gym);
# PPO: the paper's Table "Training Hyperparameters for PPO". Environment values: public ANYmal configs.
env:
  num_envs: 256                # the paper: 4096 on a GPU; see README for the CPU scale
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
  num_learning_epochs: 2         # paper: 5. Measured here (README): at equal wall time 2 epochs reached
                                 # mean reward 6.5 vs 4.8 after 24 min; the update is 2.4x cheaper
  num_mini_batches: 4           # the paper's mini-batch 49152 = 4096 x 48 / 4
  init_noise_std: 1.0
  save_interval: 25
