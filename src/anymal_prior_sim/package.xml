<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>anymal_prior_sim</name>
  <version>0.1.0</version>
  <description>MuJoCo simulation bridge for ANYmal-D: robot model, the paper's terrains, PD actuation, sensors over ROS 2. Also owns the robot constants every other part imports.</description>
  <maintainer email="dev@anymal-prior.invalid">anymal_prior developers</maintainer>
  <license>BSD-3-Clause</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>anymal_prior_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <!-- the real tf2_msgs on a stock install; this workspace's stand-in (src/tf2_msgs) where there is none -->
  <exec_depend>tf2_msgs</exec_depend>
  <!-- pip-installed on a stock Jazzy machine (see README): mujoco, numpy, pyyaml, imageio, rosbags -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
