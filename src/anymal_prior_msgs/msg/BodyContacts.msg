# Contact of the robot's bodies other than the feet with anything (the simulator's touch sensors:
# the base's is the training environment's fall test, the thighs' and shanks' its collision terms).
std_msgs/Header header
string[] body_names     # base, LF_THIGH, RF_THIGH, LH_THIGH, RH_THIGH, LF_SHANK, RF_SHANK, LH_SHANK, RH_SHANK
bool[] in_contact       # true while the body touches something
