"""Offline training pipeline: motion data, FLD, PPO stages, export and evaluation (ROS-free)."""
