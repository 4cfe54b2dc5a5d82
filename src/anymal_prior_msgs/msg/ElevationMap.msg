# Robot-centric 2.5D elevation map: a square grid of terrain heights, axis-aligned with header.frame_id.
# Cell (ix, iy) covers x in [center.x + (ix - size_x/2) * resolution, ... + resolution), likewise y.
std_msgs/Header header          # frame_id: the map frame (odom); stamp: time of the robot state it is centred on
float64 resolution              # [m] cell edge length (float64: cell centres computed from it match the generator to the bit)
uint32 size_x                   # number of cells along x
uint32 size_y                   # number of cells along y
geometry_msgs/Point center      # [m] grid centre in header.frame_id (z unused, 0)
float32[] heights               # [m] terrain height in header.frame_id, index ix * size_y + iy; NaN = unknown
