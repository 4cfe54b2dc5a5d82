"""The whole stack, as `make demo` runs it: bridge, perception and policy (and, with record:=true,
record_bag). `ros2 launch anymal_prior_policy stack.launch.py terrain:=stairs_up [control:=goal
student_path:=DIR] [record:=true bag:=outputs/run]`, then send a goal on /goal_pose (RViz's or
Foxglove's goal tool, or `ros2 run anymal_prior_policy send_goal 5 0`).

lowlevel_path "" uses $ANYMAL_PRIOR_ARTIFACTS/lowlevel or the prior installed in this package's share.
Every process runs on the stack's Fast DDS profile (src/anymal_prior_sim/config/fastdds.xml) unless
FASTRTPS_DEFAULT_PROFILES_FILE names another.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, IncludeLaunchDescription, SetEnvironmentVariable
from launch.conditions import IfCondition
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import EnvironmentVariable, LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

ARGUMENTS = (
    ("terrain", "flat", "terrain of the bridge (see sim.launch.py)"),
    ("mode", "realtime", "the bridge's mode: realtime | fast | lockstep"),
    ("video_path", "", "the bridge writes an MP4 of the run here ('' = none)"),
    ("lowlevel_path", "", "low-level prior export ('' = the installed one)"),
    ("student_path", "", "student export for goal control ('' = none)"),
    ("control", "motion", "motion (the prior alone, steered toward goals) | goal (the student)"),
    ("publish_markers", "true", "goal, path, foot scan and sparse cone markers"),
    ("record", "false", "record every topic with record_bag"),
    ("bag", "outputs/stack_bag", "bag folder for record:=true (must not exist)"),
)


def dds_profile() -> SetEnvironmentVariable:
    """The stack's Fast DDS profile for every process, the recorder's included (as sim.launch.py and
    scripts/demo.py's stack_env); a profile already named in FASTRTPS_DEFAULT_PROFILES_FILE is kept."""
    profile = os.path.join(get_package_share_directory("anymal_prior_sim"), "config", "fastdds.xml")
    return SetEnvironmentVariable("FASTRTPS_DEFAULT_PROFILES_FILE",
                                  EnvironmentVariable("FASTRTPS_DEFAULT_PROFILES_FILE", default_value=profile))


def generate_launch_description() -> LaunchDescription:
    args = [DeclareLaunchArgument(name, default_value=default, description=doc) for name, default, doc in ARGUMENTS]
    sim = IncludeLaunchDescription(
        PythonLaunchDescriptionSource(os.path.join(get_package_share_directory("anymal_prior_sim"), "launch", "sim.launch.py")),
        launch_arguments={"terrain": LaunchConfiguration("terrain"), "mode": LaunchConfiguration("mode"),
                          "video_path": LaunchConfiguration("video_path"), "use_sim_time": "false"}.items(),
    )
    sim_time = {"use_sim_time": True}  # stamps are the bridge's simulation time
    markers = {"publish_markers": LaunchConfiguration("publish_markers")}
    perception = Node(package="anymal_prior_policy", executable="perception", name="anymal_prior_perception",
                      output="screen", parameters=[sim_time | markers])
    policy = Node(package="anymal_prior_policy", executable="policy", name="anymal_prior_policy", output="screen",
                  parameters=[sim_time | markers | {key: ParameterValue(LaunchConfiguration(key), value_type=str)
                                                    for key in ("lowlevel_path", "student_path", "control")}])
    record = Node(package="anymal_prior_sim", executable="record_bag", name="bag_recorder", output="screen",
                  arguments=[LaunchConfiguration("bag"), "--until-gone", "--discovery-timeout", "30"],
                  condition=IfCondition(LaunchConfiguration("record")))
    return LaunchDescription([dds_profile(), *args, record, sim, perception, policy])
