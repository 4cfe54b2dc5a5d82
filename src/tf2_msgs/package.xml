<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tf2_msgs</name>
  <version>0.36.0</version>
  <description>Stand-in for ROS 2 Jazzy's tf2_msgs where the real package is absent (the PyPI ros-jazzy wheels lack it):
    tf2_msgs/msg/TFMessage only, defined field for field as Jazzy's, so it has the same RIHS01 type hash and
    interoperates with RViz, Foxglove and tf2 on a stock install. Where another tf2_msgs is installed in the
    prefix path, this package generates nothing and installs nothing, and the real one is used.</description>
  <maintainer email="dev@anymal-prior.invalid">anymal_prior developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
  <depend>geometry_msgs</depend>
  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
