# Parameters of the perception node (defaults; override with --ros-args -p key:=value).
anymal_prior_perception:
  ros__parameters:
    terrain_source: elevation_map      # elevation_map (the /elevation_map topic) | lidar (build a map from /lidar/points + /odom)
    publish_every: 1                   # publish on every n-th /joint_states message (the bridge sends 50 Hz)
    max_age_s: 0.3                     # [s] map, odometry or cloud older than this vs the joint state -> invalid
    pair_tolerance_s: 0.01             # [s] a foot scan (or a cloud mapped) only with an odometry this close to its stamp, else invalid (the bridge stamps both alike)
    max_unknown_fraction: 0.3          # foot scan invalid when more of its samples fall on unknown cells
    ring_radii: [0.08, 0.16, 0.26, 0.36, 0.48]   # [m] foot scan rings
    ring_counts: [6, 8, 10, 12, 16]              # samples per ring (208 over four feet)
    sparse_num_azimuth: 36
    sparse_num_elevation: 8
    sparse_elevation_min_deg: -16.0
    sparse_elevation_max_deg: 16.0
    sparse_max_range: 10.0             # [m] clip; also the value of empty bins
    map_size_m: 4.0                    # own map (terrain_source: lidar)
    map_resolution_m: 0.04
    map_reduce: max                    # max | mean per cell
    map_decay_s: 0.0                   # forget cells unseen this long; 0 keeps them
    odom_frame: odom
    base_frame: base
    lidar_frame: lidar
    publish_markers: true              # /perception/markers: foot scan samples, sparse cone rays (RViz, Foxglove)
    marker_every: 5                    # markers with every n-th output (10 Hz at the bridge's 50 Hz)
    input_silence_s: 5.0               # [s] warn and subscribe again when an input has had no message this long while the same publishers offer it (0: off)
