# Parameters of the policy node (defaults; override with --ros-args -p key:=value or --params-file).
anymal_prior_policy:
  ros__parameters:
    lowlevel_path: ""              # exported low-level prior (folder with manifest.json); "" = $ANYMAL_PRIOR_ARTIFACTS/lowlevel, else the one installed in share/anymal_prior_policy/artifacts
    student_path: ""               # exported student (GRU + high-level head); "" = none: motion control only
    control: motion                # motion (the prior alone: /cmd_vel, /policy/motion or goals by choosing motions) | goal (student)
    motion: ""                     # library motion to play from the start in motion control ("" = stand until commanded)
    max_age_s: 0.2                 # [s] an input this much older than the joint state -> safe stop
    max_latency_s: 0.06            # [s] use_sim_time: a joint state this much older than /clock when its tick comes -> safe stop (0: off)
    stop_damping: 5.0              # [N m s/rad] 0 .. 6: the safe stop's target is the default stance damped by this from the tick's joint velocities (commands.stop_target, the bridge's rule)
    watchdog_s: 0.5                # [s] no joint state this long (node clock) -> safe stop published
    input_silence_s: 5.0           # [s] warn and subscribe again when a sensor input has had no message this long while the same publishers offer it (0: off)
    reach_distance: 0.3            # [m] goal reached within this planar distance ...
    reach_dwell_s: 0.5             # [s] ... held this long
    max_goal_distance: 20.0        # [m] farther goals are refused
    velocity_command: 1.0          # [m/s] v_cmd given to the student
    cmd_vel_timeout_s: 0.5         # [s] a /cmd_vel older than this no longer counts
    goal_max_speed: 0.6            # [m/s] motion control toward a goal: forward speed asked of the prior at most
    goal_turn_speed: 0.0           # [m/s] motion control toward a goal more than 0.6 rad off the heading: forward speed while turning (0: in place)
    odom_frame: odom
    base_frame: base
    pair_timeout_s: 0.5            # [s, steady time] a joint state waits at most this long for its odometry/foot scan (lost input -> safe stop)
    inference_threads: 1
    publish_markers: true          # /policy/markers: the goal and the path walked (RViz, Foxglove)
    marker_every: 5                # markers with every n-th tick (10 Hz at the bridge's 50 Hz)
