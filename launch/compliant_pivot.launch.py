"""The compliant_pivot node with a parameter file, a namespace and use_sim_time.

    ros2 launch compliant_pivot compliant_pivot.launch.py \
        params_file:=/path/to/robot.yaml namespace:=/left_arm use_sim_time:=false

Topics keep their default names (~/wrench, ~/ee_pose, ~/surface_pose,
~/cmd_twist under the node's namespace); remap them in your own launch file
as mock_demo.launch.py does.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare


def generate_launch_description():
    default_params = PathJoinSubstitution([FindPackageShare("compliant_pivot"), "config", "default.yaml"])
    return LaunchDescription([
        DeclareLaunchArgument("params_file", default_value=default_params,
                              description="ROS 2 parameter file of the node (the defaults: config/default.yaml)"),
        DeclareLaunchArgument("namespace", default_value="",
                              description="namespace of the node, e.g. /left_arm"),
        DeclareLaunchArgument("use_sim_time", default_value="false",
                              description="take time from /clock"),
        Node(
            package="compliant_pivot",
            executable="compliant_pivot",
            name="compliant_pivot",
            namespace=LaunchConfiguration("namespace"),
            parameters=[
                LaunchConfiguration("params_file"),
                {"use_sim_time": ParameterValue(LaunchConfiguration("use_sim_time"), value_type=bool)},
            ],
            output="screen",
            emulate_tty=True,
        ),
    ])
