# A LiDAR cloud reduced to fixed azimuth x elevation bins around the base (the policy's sparse cone).
std_msgs/Header header        # frame_id: base frame the bins are defined in; stamp: of the input cloud
float32[] azimuth_edges       # [rad] num_azimuth + 1 bin edges
float32[] elevation_edges     # [rad] num_elevation + 1 bin edges
uint32 num_azimuth
uint32 num_elevation
float32[] ranges              # [m] nearest range per bin, index ia * num_elevation + ie, clipped to max_range
float32 max_range             # [m] value given to empty bins as well
bool valid                    # false when the cloud was stale, empty after filtering or in the wrong frame
string status                 # reason when not valid, else "ok"
