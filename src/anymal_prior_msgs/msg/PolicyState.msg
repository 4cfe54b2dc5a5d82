# Introspection of the hierarchical policy at one control step.
uint8 MODE_IDLE=0             # no goal
uint8 MODE_WAITING=1          # goal set, inputs not yet valid
uint8 MODE_RUNNING=2          # acting toward the goal
uint8 MODE_GOAL_REACHED=3     # within tolerance of the goal, standing
uint8 MODE_FAULT=4            # manifest/input error; holding the default stance

std_msgs/Header header
uint8 mode
string status                 # reason for the mode
float32[] latent_command      # high-level latent: per FLD channel (phase, frequency [Hz], amplitude, offset)
string[] joint_names          # order of joint_residuals
float32[] joint_residuals     # [rad] high-level residual added to the low-level joint action
float32 goal_distance         # [m] planar distance from base to goal
