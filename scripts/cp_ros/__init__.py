"""What compliant_pivot's Python ROS 2 peers share: the tests
(tests/python), the mock PR2 (mock_pr2_node.py), the experiment runner
(experiments.protocol), the latency benchmark (bench_latency.py) and the
self-test of the venv (check_interfaces.py).

- ``cp_ros.env``: the environment of a run: a private ROS_DOMAIN_ID and DDS
  on loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST);
- ``cp_ros.process``: the node binary (or the mock) as a child process:
  which binary, start with arguments, output collected, stop;
- ``cp_ros.wait``: ``wait_for`` (poll with a deadline) and ``WaitTimeout``;
- ``cp_ros.peer``: an rclpy context, node and executor thread of its own,
  QoS profiles, waits for matching and messages, recording, service calls,
  and the Manipulate goal helper (``send_goal``, ``GoalRun``);
- ``cp_ros.messages``: header stamps, twist components, and the finiteness
  check over every floating-point field of a message (arrays and nested
  messages too).

Only ``cp_ros.peer`` imports rclpy; the package itself imports nothing from ROS.

The API in short:

    env.ros_env(domain=None, base=None, inherit_domain=True) -> environment dict
    env.configure_environment(domain=None, inherit_domain=True) -> domain id
    env.pick_domain_id(), env.DOMAIN_RANGE
    process.node_binary(release=False) -> Path   ($COMPLIANT_PIVOT_BIN, else cargo's)
    process.start_node(binary, ros_args, params, own_args, env=, log=, own_group=, die_with_parent=) -> Child
    process.Child(argv, env=, log=, own_group=, die_with_parent=): output(), wait_output(), wait(), stop()
    wait.wait_for(predicate, timeout, what), wait.WaitTimeout
    peer.Peer(name, domain_id=None, args=None, spin=True, threads=1): node, record(), since(),
        last(), count(), wait(), wait_matched(), wait_node(), call(), action_client(), close()
    peer.sensor_qos(), peer.reliable_qos(), peer.latched_qos(), peer.matched(endpoint)
    peer.manipulate_goal(**fields), peer.send_goal(client, goal, timeout) -> GoalRun:
        accepted, feedback, result(timeout), cancel(timeout)
    messages.float_fields(msg), messages.non_finite_fields(msg), messages.assert_finite(msgs, what)
    messages.stamp_ns(msg), messages.stamp_s(msg), messages.twist_values(msg), messages.is_zero_twist(msg)
"""

from .env import DOMAIN_RANGE, configure_environment, pick_domain_id, ros_env

__all__ = ["DOMAIN_RANGE", "configure_environment", "pick_domain_id", "ros_env"]
