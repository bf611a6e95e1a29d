"""What compliant_pivot's Python ROS 2 peers share: the tests
(tests/python), the mock PR2 (mock_pr2.py), the experiment runner
(experiments.protocol), the latency benchmark (bench_latency.py) and the
self-test of the venv (check_interfaces.py).

- ``cp_ros.env``: the environment of a run: a private ROS_DOMAIN_ID and DDS
  on loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST);
- ``cp_ros.process``: the node binary (or the mock) as a child process:
  which binary, start with arguments, output collected, stop;
- ``cp_ros.peer``: an rclpy context, node and executor thread of its own,
  QoS profiles, waits for matching and messages, recording, service calls,
  and the Manipulate goal helper (``send_goal``, ``GoalRun``);
- ``cp_ros.messages``: header stamps, and the finiteness check over every
  floating-point field of a message (arrays and nested messages too).

Only ``cp_ros.peer`` imports rclpy; the package itself imports nothing from ROS.
"""

from .env import DOMAIN_RANGE, configure_environment, pick_domain_id, ros_env

__all__ = ["DOMAIN_RANGE", "configure_environment", "pick_domain_id", "ros_env"]
