cmake_minimum_required(VERSION 3.8)
project(anymal_prior_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ElevationMap.msg"
  "msg/FootHeightScan.msg"
  "msg/FootContacts.msg"
  "msg/BodyContacts.msg"
  "msg/SparseLidarScan.msg"
  "msg/PolicyState.msg"
  "srv/ResetRobot.srv"
  "srv/SetTerrain.srv"
  DEPENDENCIES std_msgs geometry_msgs builtin_interfaces
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
