# Distilling the high-level teacher into the student ("Policy Distillation for Sim2Real").
# The environment is the teacher's (teacher_config: its env section, with env_overrides), run in
# the student's form (HighLevelEnv(student=...)): the student acts (DAgger), the teacher labels.
teacher_config: training/configs/highlevel_run.yaml
env_overrides:
  push_interval_s: 15.0
student:
  # "Training Hyperparameters for Student Policy": TBPTT 15 steps, learning rate 5e-4, 2 epochs.
  gradient_length: 15
  learning_rate: 5.0e-4
  num_learning_epochs: 2
  num_steps_per_env: 30        # not in the paper; 2 epochs x 30 steps is a multiple of the 15-step TBPTT
  max_grad_norm: 1.0
  gru_hidden: 64               # belief encoder (Miki et al. 2022's design; sizes ours)
  gru_layers: 1
  head_dims: [256, 128]
  save_interval: 25
  action_noise_std: 0.02       # the student's rollout noise, in its action units (not trained: the loss is on the mean)
  # Miki et al. 2022's auxiliary loss: a decoder on the belief (the GRU's output) reconstructs the noiseless
  # exteroception and the privileged state (distillation.RECONSTRUCTED); 0: no decoder. Training only: not exported.
  reconstruction_weight: 0.0
  reconstruction_dims: [128]
noise:
  # [physical unit] half-width of uniform noise per proprioceptive term (Isaac Lab's usual values)
  proprio: {base_lin_vel: 0.1, base_ang_vel: 0.2, projected_gravity: 0.05, joint_pos: 0.01, joint_vel: 1.5}
  # anymal_prior_policy.extero_noise.ExteroNoiseConfig, field by field
  extero: {height_std: 0.02, outlier_prob: 0.01, outlier_scale: 0.3, offset_std: 0.03, drift_std: 0.002,
           missing_prob: 0.02, missing_fraction: 0.25, range_std: 0.05, range_dropout: 0.02}
  # the sparse cone is held from one LiDAR scan to the next: the bridge's lidar_rate_hz 10 at the 50 Hz policy rate
  cone_period_steps: 5
