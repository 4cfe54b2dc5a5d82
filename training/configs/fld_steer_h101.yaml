# FLD on the steerable library with a 101-frame (2.02 s) segment. Same as fld.yaml but for the
# segment and the hold-out: every walk is a 0.74-0.99 Hz stride, and on a 51-frame (1.02 s) window
# the encoder's FFT put every walk channel at the window's first bin (0.99-1.03 Hz), which left the
# decoder 0.084 rad from the straight walk (README, "what the latent can say"). A window of 101 +
# the 30-frame propagation horizon needs 131 frames of hold-out per 8-s clip: 0.35 of 400 = 140.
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
