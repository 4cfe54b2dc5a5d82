# Parameters of the simulation bridge. These are the defaults: the node reads this file from the
# package share, and `--ros-args --params-file X.yaml` or `-p key:=value` override single keys.
anymal_prior_sim_bridge:
  ros__parameters:
    # physics 200 Hz, control 50 Hz, PD gains and motor limits: robot.Timing / robot.Actuation (shared with training)
    mode: realtime                 # realtime | fast (as fast as possible) | lockstep (one control period per command)
    terrain: mixed                 # flat, stairs_up, stairs_down, slope_up, slope_down, boxes, boxes_obstacles, obstacles, mixed, curriculum
    difficulty: 0.5                # 0 .. 1
    seed: 0
    command_timeout_s: 0.1         # [s sim time] no valid target this long -> hold default stance (5 periods: holding a
                                   # dead controller's last walking target for 0.5 s tipped the robot over on flat ground)
    stop_damping: 5.0              # [N m s/rad] 0 .. 6: joint damping added to that stance through its targets (commands.stop_target:
                                   # the PD's own kd of 2 let the walk's momentum rock the robot over its planted feet)
    lidar_enabled: true
    lidar_rate_hz: 10.0            # must divide the control rate
    lidar_azimuth_resolution_deg: 0.2   # VLP-16: 0.2 deg at 10 Hz (28,800 rays a scan)
    elevation_map_enabled: true
    elevation_map_rate_hz: 10.0    # must divide the control rate
    elevation_map_size_m: 4.0
    elevation_map_resolution_m: 0.04
    elevation_map_noise_std_m: 0.0
    duration_s: 0.0                # stop after this much sim time; 0 runs until shut down
    video_path: ""                 # write an MP4 of the run here; "" is off (costs ~0.16 s a frame)
    video_fps: 25.0
    odom_frame: odom
    base_frame: base
    lidar_frame: lidar
    imu_frame: imu
    publish_tf: true               # /tf (odom -> base and every joint, with each state) and /tf_static
