"""The node driving the mock PR2 (the project's rclpy stand-in for the robot).

    ros2 launch compliant_pivot mock_demo.launch.py

The mock publishes the wrench, the poses and the ground truth on /pr2/...,
takes the twist on /pr2/l_arm_twist; the node is remapped onto them (as in
the README's quick start). Send goals to /compliant_pivot/manipulate.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

MOCK_TOPICS = [
    ("~/wrench", "/pr2/l_wrist_ft"),
    ("~/ee_pose", "/pr2/l_gripper_tool_pose"),
    ("~/surface_pose", "/pr2/table_tag_pose"),
    ("~/cmd_twist", "/pr2/l_arm_twist"),
]


def generate_launch_description():
    share = FindPackageShare("compliant_pivot")
    return LaunchDescription([
        DeclareLaunchArgument("params_file",
                              default_value=PathJoinSubstitution([share, "config", "default.yaml"]),
                              description="ROS 2 parameter file of the node"),
        DeclareLaunchArgument("python", default_value="python3",
                              description="the Python with rclpy and the mock's packages (the project's .venv/bin/python)"),
        ExecuteProcess(
            cmd=[LaunchConfiguration("python"), PathJoinSubstitution([share, "scripts", "mock_pr2_node.py"])],
            name="mock_pr2",
            output="screen",
        ),
        Node(
            package="compliant_pivot",
            executable="compliant_pivot",
            name="compliant_pivot",
            parameters=[LaunchConfiguration("params_file")],
            remappings=MOCK_TOPICS,
            output="screen",
            emulate_tty=True,
        ),
    ])
