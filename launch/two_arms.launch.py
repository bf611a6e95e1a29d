"""Two arms of a PR2, one node each, in /left_arm and /right_arm.

    ros2 launch compliant_pivot two_arms.launch.py

Both read config/default.yaml then config/pr2.yaml (its common section and
its /left_arm/compliant_pivot and /right_arm/compliant_pivot sections), and
are remapped onto their arm's sensor and twist controller.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

ARMS = {
    "left_arm": [("~/wrench", "/l_wrist_ft"), ("~/cmd_twist", "/l_arm_controller/twist_cmd")],
    "right_arm": [("~/wrench", "/r_wrist_ft"), ("~/cmd_twist", "/r_arm_controller/twist_cmd")],
}


def generate_launch_description():
    share = FindPackageShare("compliant_pivot")
    files = [PathJoinSubstitution([share, "config", "default.yaml"]),
             PathJoinSubstitution([share, "config", "pr2.yaml"])]
    use_sim_time = {"use_sim_time": ParameterValue(LaunchConfiguration("use_sim_time"), value_type=bool)}
    return LaunchDescription([
        DeclareLaunchArgument("use_sim_time", default_value="false", description="take time from /clock"),
        *[
            Node(
                package="compliant_pivot",
                executable="compliant_pivot",
                name="compliant_pivot",
                namespace=f"/{arm}",
                parameters=[*files, use_sim_time],
                remappings=remaps,
                output="screen",
                emulate_tty=True,
            )
            for arm, remaps in ARMS.items()
        ],
    ])
