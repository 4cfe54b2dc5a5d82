# The high-level teacher's reward tables, the paper's line for line (per-step reward = weight x term
# x dt, as in the low-level). The environment that feeds them (goal task on the rough course, the
# frozen prior in the loop) is not built yet; envs/rewards.py holds the terms and
# tests/test_highlevel_rewards.py checks each against its equation.
#
# "Reward Equations for High-Level Policy" (main experiments):
rewards:
  position_tracking: {weight: 15.0, reach_time: 1.0, radius: 2.0}  # 15 r_reach; T_r is not given in the paper (1 s: ours)
  heading_velocity:  {weight: 5.0, min_distance: 0.15}             # 5 r_vel
  joint_residual:    {weight: -0.1}                                # -0.1 sum a_res^2
  action_rate:       {weight: -0.005}                              # -0.005 sum (a_res,t - a_res,t-1 + a_t - a_t-1)^2, on a + a_res
  collision:         {weight: -1.0}                                # -sum_{thigh, shank} c_k
  stand_still:       {weight: -1.0, lin: 2.5, ang: 1.0, radius: 0.15}  # -2.5 |v|^2 - |w|^2 (at the goal: ours)
  stand_pose:        {weight: -1.0, joint: 0.2, tilt: 5.0, radius: 0.15}  # -0.2 sum (q - q*)^2 - 5 (g_x^2 + g_y^2) (at the goal: ours)
  torque_limits:     {weight: -0.2, soft_ratio: 1.0}               # -0.2 sum max(|tau| - tau_lim, 0)
  termination:       {weight: -200.0}                              # -200
  torques:           {weight: -2.0e-5}                             # -2e-5 sum tau^2
  joint_acc:         {weight: -7.0e-5}                             # -7e-5 sum qdd^2
  feet_acc:          {weight: -1.0e-4}                             # -1e-4 sum |v_f,t - v_f,t-1|^2
  contact_forces:    {weight: -0.005, threshold: 0.0}              # -0.005 sum F^2

# "Reward Equations for High-Level Policy in Extended Experiments" (the minimal table):
rewards_minimal:
  position_tracking: {weight: 15.0, reach_time: 1.0, radius: 2.0}
  heading_velocity:  {weight: 5.0, min_distance: 0.15}
  joint_residual:    {weight: -0.5}
  collision:         {weight: -1.0}
  termination:       {weight: -200.0}
