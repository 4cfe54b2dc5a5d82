"""ANYmal-D simulation: robot constants, MJCF, terrains, sensors (ROS-free) and the ROS 2 bridge node."""
