<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>anymal_prior_policy</name>
  <version>0.1.0</version>
  <description>Perception (foot height scans, sparse LiDAR, map building) and the hierarchical motion-prior policy node for ANYmal-D.</description>
  <maintainer email="dev@anymal-prior.invalid">anymal_prior developers</maintainer>
  <license>BSD-3-Clause</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>anymal_prior_msgs</exec_depend>
  <!-- robot constants, forward kinematics, map layout and shared node helpers -->
  <exec_depend>anymal_prior_sim</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- exported policies run on onnxruntime (pip: onnxruntime; no rosdep key) -->
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
