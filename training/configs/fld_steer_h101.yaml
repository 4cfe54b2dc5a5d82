# The shipped FLD (training/artifacts/fld_steer_h101): fld.yaml on the steerable library, with these
# deviations, one line each with its measurement (docs/training.md, "FLD"):
#  - segment_length 101 (paper 31): the walks stride at 0.74-0.99 Hz, below a 31-frame window's lowest FFT bin (1.61 Hz) and at a 51-frame one's (0.98 Hz); held-out walk joint RMSE 0.073 rad at 51 -> 0.052 at 101, latent floor of the straight walk 0.084 -> 0.052 rad.
#  - holdout_fraction 0.35: a 101-frame window plus the 30-frame horizon needs 131 held-out frames of each 8 s clip (0.35 x 400 = 140).
#  - epochs 60, window_stride 16: 1,777 s on the 2-core CPU (the data are periodic, so every 16th window start covers them).
step_time_s: 0.02
latent_channels: 4
propagation_horizon: 30
segment_length: 101          # paper: 31
propagation_decay: 1.0
learning_rate: 1.0e-4
weight_decay: 5.0e-4
num_mini_batches: 20
hidden_channels: 64

state_channels: paper
epochs: 60
holdout_fraction: 0.35
window_stride: 16
seed: 0
