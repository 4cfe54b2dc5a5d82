# Terrain heights sampled on rings around each foot, yaw-aligned with the base.
std_msgs/Header header              # frame_id: frame of foot_positions (odom); stamp: of the input joint state
builtin_interfaces/Time map_stamp   # stamp of the elevation map the heights were read from
string[] foot_names                 # e.g. LF_FOOT, RF_FOOT, LH_FOOT, RH_FOOT
geometry_msgs/Point[] foot_positions  # [m] foot positions in header.frame_id, one per foot
uint32 points_per_foot              # samples per foot (208 / 4 = 52 for the default pattern)
float32[] heights                   # [m] terrain height minus foot height, foot-major: foot k at [k*points_per_foot, (k+1)*points_per_foot)
bool valid                          # false when the inputs were stale, missing or inconsistent; do not act on heights then
string status                       # human-readable reason when not valid, else "ok"
