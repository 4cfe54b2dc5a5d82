# Per-foot contact state.
std_msgs/Header header
string[] foot_names     # LF_FOOT, RF_FOOT, LH_FOOT, RH_FOOT
bool[] in_contact       # true while the foot touches the terrain
float32[] normal_force  # [N] summed contact normal force on the foot
