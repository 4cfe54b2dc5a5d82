"""Perception and policy of the hierarchical motion-prior controller: ROS-free cores and thin nodes."""
