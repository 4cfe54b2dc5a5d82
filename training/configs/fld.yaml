# FLD training, the paper as written: the first block is the paper's Table "Training Hyperparameters
# for FLD" and Table "Network Architecture for FLD" line for line; the rest (data and schedule) is
# ours. The shipped FLD deviates in segment length and hold-out: fld_steer_h101.yaml.
step_time_s: 0.02            # Step Time Seconds
latent_channels: 4           # Latent Channel
propagation_horizon: 30      # Propagation Horizon
segment_length: 31           # Trajectory Segment Length
propagation_decay: 1.0       # Propagation Decay
learning_rate: 1.0e-4        # Learning Rate
weight_decay: 5.0e-4         # Weight Decay
num_mini_batches: 20         # Number of Mini-Batches
hidden_channels: 64          # Conv1d 64-64-4 encoder, 64-64-D decoder

# ours
state_channels: paper        # "paper": base lin/ang velocity, projected gravity, 12 joint positions (21); or a list of names
epochs: 200                  # passes over the training windows
holdout_fraction: 0.2        # last fraction of every clip held out (whole windows only)
window_stride: 1             # use every n-th window start (CPU runs: 4; the data are periodic)
seed: 0
