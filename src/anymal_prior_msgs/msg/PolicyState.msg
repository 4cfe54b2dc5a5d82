# Introspection of the hierarchical policy at one control step (anymal_prior_policy policy node).
uint8 MODE_WAITING_FOR_INPUTS=0   # nothing valid received yet; the default stance is held
uint8 MODE_STANDING=1             # inputs valid, nothing to do; the prior's quiet stance
uint8 MODE_WALKING=2              # toward the goal, or following a motion command
uint8 MODE_GOAL_REACHED=3         # within reach_distance of the goal for reach_dwell_s; standing
uint8 MODE_SAFE_STOP=4            # stale, invalid or non-finite inputs; default stance held by the PD

std_msgs/Header header
uint8 mode
string status                 # reason for the mode
string control                # goal (student + prior) | motion (the prior alone)
string motion                 # library motion being played; "student" in goal control
float32[] latent_command      # latent fed to the prior: per FLD channel (phase [cycles], frequency [Hz], amplitude, offset)
string[] joint_names          # order of joint_residuals
float32[] joint_residuals     # [rad-scaled action] high-level residual added to the low-level joint action
float32 goal_distance         # [m] planar distance from base to goal; -1 without a goal (nothing published is NaN)
uint32 command_count          # goal, cmd_vel and motion messages received so far, refused ones included: a replay applies them at the same ticks
