"""The simulation bridge alone: `ros2 launch anymal_prior_sim sim.launch.py [terrain:=stairs_up] [mode:=lockstep]`.

Publishes the robot (/joint_states, /odom, /tf, /tf_static, /robot_description), its sensors and
/clock; see docs/ros.md. Every argument is a parameter of the bridge (the defaults here are
those of src/anymal_prior_sim/config/bridge.yaml, which holds the rest). It sets the stack's Fast DDS
profile (src/anymal_prior_sim/config/fastdds.xml) unless FASTRTPS_DEFAULT_PROFILES_FILE names one.
"""

from launch import LaunchDescription
import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument, SetEnvironmentVariable
from launch.substitutions import EnvironmentVariable, LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

# (argument, default, type, description): bridge parameters a launch may set. Strings are passed as
# strings (launch_ros would parse "" or "1" as YAML); numbers and booleans are parsed by launch_ros.
ARGUMENTS = (
    ("terrain", "mixed", str, "flat, stairs_up, stairs_down, slope_up, slope_down, boxes, boxes_obstacles, obstacles, mixed, curriculum"),
    ("difficulty", "0.5", None, "terrain difficulty, 0 .. 1"),
    ("seed", "0", None, "terrain seed"),
    ("mode", "realtime", str, "realtime | fast | lockstep"),
    ("video_path", "", str, "write an MP4 of the run here ('' = none)"),
    ("video_fps", "25.0", None, "frames a second of that MP4"),
    ("publish_tf", "true", None, "publish /tf and /tf_static"),
)


def dds_profile() -> SetEnvironmentVariable:
    """The stack's Fast DDS profile for every process started after it (as scripts/demo.py's
    stack_env): an 8 MiB shared-memory segment, so a subscriber that stops reading does not starve
    the others of the bridge's clouds (docs/ros.md, "DDS transports"). A profile already named in
    FASTRTPS_DEFAULT_PROFILES_FILE is kept."""
    profile = os.path.join(get_package_share_directory("anymal_prior_sim"), "config", "fastdds.xml")
    return SetEnvironmentVariable("FASTRTPS_DEFAULT_PROFILES_FILE",
                                  EnvironmentVariable("FASTRTPS_DEFAULT_PROFILES_FILE", default_value=profile))


def _value(name: str, typ):
    return ParameterValue(LaunchConfiguration(name), value_type=typ) if typ else LaunchConfiguration(name)


def generate_launch_description() -> LaunchDescription:
    args = [DeclareLaunchArgument(name, default_value=default, description=doc) for name, default, _, doc in ARGUMENTS]
    args.append(DeclareLaunchArgument("use_sim_time", default_value="false",
                                      description="the bridge makes simulation time; it runs on the wall clock"))
    bridge = Node(
        package="anymal_prior_sim",
        executable="bridge",
        name="anymal_prior_sim_bridge",
        output="screen",
        parameters=[{name: _value(name, typ) for name, _, typ, _ in ARGUMENTS}
                    | {"use_sim_time": LaunchConfiguration("use_sim_time")}],
    )
    return LaunchDescription([dds_profile(), *args, bridge])
