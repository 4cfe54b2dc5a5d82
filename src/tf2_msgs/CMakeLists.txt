cmake_minimum_required(VERSION 3.8)
project(tf2_msgs)

# A stand-in for Jazzy's tf2_msgs (TFMessage only, same definition, same RIHS01 type hash) for
# prefixes that have none, such as the PyPI ros-jazzy wheels. Where another tf2_msgs is installed
# (a stock /opt/ros/jazzy, or any underlay on AMENT_PREFIX_PATH / CMAKE_PREFIX_PATH other than this
# package's own install prefix), nothing is generated and nothing is installed: the real package
# stays the only one in the ament index and on the Python path.
#   -DTF2_MSGS_STANDIN=AUTO (default) | ON (always generate) | OFF (never)
set(TF2_MSGS_STANDIN "AUTO" CACHE STRING "AUTO: generate only where no other tf2_msgs is installed; ON; OFF")

find_package(ament_cmake REQUIRED)

set(_other_tf2_msgs "")
get_filename_component(_own_prefix "${CMAKE_INSTALL_PREFIX}" REALPATH)
string(REPLACE ":" ";" _ament_prefixes "$ENV{AMENT_PREFIX_PATH}")
string(REPLACE ":" ";" _cmake_prefixes "$ENV{CMAKE_PREFIX_PATH}")
foreach(_prefix IN LISTS _ament_prefixes _cmake_prefixes CMAKE_PREFIX_PATH)
  if(_prefix STREQUAL "")
    continue()
  endif()
  get_filename_component(_real "${_prefix}" REALPATH)
  if(_real STREQUAL _own_prefix)
    continue()
  endif()
  if(EXISTS "${_real}/share/ament_index/resource_index/packages/tf2_msgs"
     AND EXISTS "${_real}/share/tf2_msgs/msg/TFMessage.msg")
    set(_other_tf2_msgs "${_real}")
    break()
  endif()
endforeach()

if(TF2_MSGS_STANDIN STREQUAL "OFF" OR (TF2_MSGS_STANDIN STREQUAL "AUTO" AND NOT _other_tf2_msgs STREQUAL ""))
  message(STATUS "tf2_msgs stand-in: not generated (TF2_MSGS_STANDIN=${TF2_MSGS_STANDIN}; "
                 "installed tf2_msgs: '${_other_tf2_msgs}'); the installed tf2_msgs is used")
  return()
endif()
message(STATUS "tf2_msgs stand-in: no other tf2_msgs installed, generating tf2_msgs/msg/TFMessage")

find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
