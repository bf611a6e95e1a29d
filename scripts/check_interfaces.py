#!/usr/bin/env python3
"""Self-test of the Python ROS 2 set-up made by scripts/setup_venv.sh.

Run with the venv's interpreter (no other environment needed):

    .venv/bin/python scripts/check_interfaces.py [--domain N] [--timeout S]

Checks, in one process:
  1. imports: rclpy, the custom interfaces (compliant_pivot_msgs ContactState,
     GroundTruth, CalibratedValue, Manipulate, Calibrate; the tf2_msgs TFMessage shim) and the message
     packages of the wheels the project uses;
  2. a publish/subscribe round trip of ContactState (and TFMessage);
  3. an action round trip of Manipulate (ActionServer and ActionClient),
     goal -> feedback -> result.
DDS stays on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) on a private
ROS_DOMAIN_ID (cp_ros.env.reserved_domain), so parallel runs do not cross.  Exit status 0 when every
check passed, 1 otherwise.

tests/python/test_interfaces.py imports this module and runs the same checks.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import sys
import time

from cp_ros.env import DOMAIN_RANGE, configure_environment, reserved_domain

# Modules that must import (module, attributes that must exist in it).
REQUIRED_IMPORTS = [
    ("rclpy", ["init", "create_node"]),
    ("rclpy.action", ["ActionServer", "ActionClient"]),
    ("compliant_pivot_msgs.msg", ["ContactState", "GroundTruth", "CalibratedValue"]),
    ("compliant_pivot_msgs.action", ["Manipulate", "Calibrate"]),
    ("tf2_msgs.msg", ["TFMessage"]),
    ("std_msgs.msg", ["Header"]),
    ("builtin_interfaces.msg", ["Time"]),
    ("geometry_msgs.msg", ["WrenchStamped", "PoseStamped", "TwistStamped",
                           "PoseWithCovarianceStamped", "TransformStamped"]),
    ("std_srvs.srv", ["Trigger"]),
    ("diagnostic_msgs.msg", ["DiagnosticArray", "DiagnosticStatus", "KeyValue"]),
    ("visualization_msgs.msg", ["MarkerArray", "Marker"]),
    ("action_msgs.msg", ["GoalStatus"]),
    ("cp_ros.peer", ["Peer", "send_goal"]),
]


def check_imports() -> None:
    missing = []
    for module_name, attributes in REQUIRED_IMPORTS:
        try:
            module = importlib.import_module(module_name)
        except Exception as exc:  # ImportError, or a typesupport load error
            missing.append(f"{module_name}: {type(exc).__name__}: {exc}")
            continue
        for attribute in attributes:
            if not hasattr(module, attribute):
                missing.append(f"{module_name}.{attribute}: missing")
    if missing:
        raise AssertionError("imports failed:\n  " + "\n  ".join(missing))
    # Constants and field names of the contract (docs/design.md section 8).
    from compliant_pivot_msgs.action import Calibrate, Manipulate
    from compliant_pivot_msgs.msg import CalibratedValue, ContactState

    assert ContactState.MODE_FAULT == 5 and ContactState.MODE_PIVOT == 3
    assert ContactState.MODE_CALIBRATE == 6
    assert Manipulate.Goal.MODE_PIVOT == 1
    state = ContactState()
    assert len(state.covariance) == 16 and len(state.innovation) == 3
    assert isinstance(Manipulate.Result().final_state, ContactState)
    assert isinstance(Manipulate.Feedback().state, ContactState)
    goal = Calibrate.Goal(parameter_file="/tmp/grasp.yaml", force_levels=[0.4, 0.8, 1.2])
    assert goal.timeout == 0.0 and list(goal.force_levels) == [0.4, 0.8, 1.2]
    value = CalibratedValue(name="estimator.theta_0", value=[0.08], std=[0.001], frame="grasp")
    result = Calibrate.Result(success=True, values=[value], parameters="x")
    assert result.values[0].frame == "grasp"
    feedback = Calibrate.Feedback(phase="excite", index=2, of=6, holding=True)
    assert (feedback.elapsed, feedback.push) == (0.0, 0.0)


def _sample_contact_state(stamp_sec: int):
    from compliant_pivot_msgs.msg import ContactState

    msg = ContactState()
    msg.header.stamp.sec = stamp_sec
    msg.header.stamp.nanosec = 123_456_789
    msg.header.frame_id = "surface"
    msg.mode = ContactState.MODE_PIVOT
    msg.x_c = 0.0125
    msg.theta_c = -0.25
    msg.f_c = -3.5
    msg.k_s = 1.75
    msg.covariance = [float(i) for i in range(16)]
    msg.innovation = [0.1, -0.2, 0.3]
    msg.command = [0.001, -0.002, 0.05]
    msg.in_contact = True
    msg.saturated = True
    msg.update = "applied"
    msg.fault = ""
    return msg


def check_pubsub(domain_id: int, timeout: float = 10.0) -> None:
    """ContactState and TFMessage, publisher and subscriber on two nodes."""
    from cp_ros.peer import Peer, WaitTimeout, reliable_qos

    from compliant_pivot_msgs.msg import ContactState
    from geometry_msgs.msg import TransformStamped
    from tf2_msgs.msg import TFMessage

    with Peer("check_interfaces_listener", domain_id) as ros:
        talker = ros.add_node("check_interfaces_talker")
        qos = reliable_qos(10)
        got_state = ros.record(ContactState, "check/state", qos)
        got_tf = ros.record(TFMessage, "check/tf", qos)
        pub_state = talker.create_publisher(ContactState, "check/state", qos)
        pub_tf = talker.create_publisher(TFMessage, "check/tf", qos)

        sent = _sample_contact_state(stamp_sec=42)
        transform = TransformStamped()
        transform.header.frame_id = "base_link"
        transform.child_frame_id = "tag_0"
        transform.transform.translation.x = 0.5
        transform.transform.rotation.w = 1.0
        tf_msg = TFMessage(transforms=[transform, transform])

        try:
            ros.wait_matched(pub_state, pub_tf, timeout=timeout, what="the check/state and check/tf subscriptions")
            # Every 50 ms until both arrived: the publisher can see the match
            # before the subscriber does, and take the first ones for nobody.
            deadline = time.monotonic() + timeout
            while not (ros.count(got_state) and ros.count(got_tf)) and time.monotonic() < deadline:
                pub_state.publish(sent)
                pub_tf.publish(tf_msg)
                time.sleep(0.05)
        except WaitTimeout as e:
            raise AssertionError(f"pub/sub: {e}") from None
        if not (ros.count(got_state) and ros.count(got_tf)):
            raise AssertionError(
                f"pub/sub: nothing received within {timeout} s "
                f"(ContactState: {len(got_state)}, TFMessage: {len(got_tf)})")
        received = got_state[0][1]
        assert received == sent, f"ContactState changed on the wire: {received}"
        assert received.header.stamp.sec == 42 and received.mode == ContactState.MODE_PIVOT
        assert list(received.covariance) == [float(i) for i in range(16)]
        tf_received = got_tf[0][1]
        assert len(tf_received.transforms) == 2
        assert tf_received.transforms[1].child_frame_id == "tag_0"


def check_action(domain_id: int, timeout: float = 10.0) -> None:
    """Manipulate: goal accepted, feedback received, result succeeded."""
    from rclpy.action import ActionServer, GoalResponse
    from rclpy.callback_groups import ReentrantCallbackGroup

    from action_msgs.msg import GoalStatus
    from compliant_pivot_msgs.action import Manipulate
    from cp_ros.peer import Peer, WaitTimeout, manipulate_goal, send_goal

    # Two threads: the server's execute callback sleeps between feedbacks.
    with Peer("check_interfaces_action_client", domain_id, threads=2) as ros:
        server_node = ros.add_node("check_interfaces_action_server")
        received_goals = []

        def goal_callback(goal):
            received_goals.append(goal)
            return GoalResponse.ACCEPT

        def execute(goal_handle):
            goal = goal_handle.request
            # A few feedback messages: the client's feedback reader may match
            # a little after the goal service did.
            for i in range(5):
                state = _sample_contact_state(stamp_sec=i)
                state.theta_d = goal.theta_d
                goal_handle.publish_feedback(Manipulate.Feedback(state=state))
                time.sleep(0.02)
            goal_handle.succeed()
            final = _sample_contact_state(stamp_sec=99)
            final.theta_d = goal.theta_d
            final.mode = final.MODE_HOLD
            return Manipulate.Result(success=True, message="reached theta_d",
                                     final_state=final)

        group = ReentrantCallbackGroup()
        server = ActionServer(server_node, Manipulate, "check/manipulate", execute,
                              goal_callback=goal_callback, callback_group=group)
        client = ros.action_client(Manipulate, "check/manipulate", callback_group=group)
        try:
            run = send_goal(client, manipulate_goal(mode=Manipulate.Goal.MODE_PIVOT, approach=True,
                                                    x_d=0.01, theta_d=0.35, f_d=-2.0, duration=0.1),
                            timeout=timeout)
            if not run.accepted:
                raise AssertionError("action: goal rejected")
            result = run.result(timeout)
        except WaitTimeout as e:
            raise AssertionError(f"action: {e}") from None
        finally:
            client.destroy()
            server.destroy()
        assert result.status == GoalStatus.STATUS_SUCCEEDED, f"status {result.status}"
        assert result.result.success and result.result.message == "reached theta_d"
        assert result.result.final_state.theta_d == 0.35
        assert result.result.final_state.mode == result.result.final_state.MODE_HOLD
        assert received_goals and received_goals[0].mode == Manipulate.Goal.MODE_PIVOT
        assert received_goals[0].approach is True and received_goals[0].f_d == -2.0
        if not run.feedback:
            raise AssertionError("action: no feedback received")
        assert run.feedback[0][1].feedback.state.theta_d == 0.35


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--domain", type=int, default=None,
                        help="ROS_DOMAIN_ID to use (default: a free one in %d..%d, reserved "
                        "while the checks run)" % DOMAIN_RANGE)
    parser.add_argument("--timeout", type=float, default=10.0,
                        help="seconds each round trip may take (default 10)")
    args = parser.parse_args(argv)
    with contextlib.ExitStack() as stack:
        domain = args.domain if args.domain is not None else stack.enter_context(reserved_domain())
        return run_checks(configure_environment(domain), args.timeout)


def run_checks(domain_id: int, timeout: float) -> int:
    print(f"check_interfaces: python {sys.executable}, ROS_DOMAIN_ID={domain_id}, "
          "ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST", flush=True)

    checks = [
        ("imports", check_imports),
        ("pub/sub ContactState + TFMessage", lambda: check_pubsub(domain_id, timeout)),
        ("action Manipulate", lambda: check_action(domain_id, timeout)),
    ]
    failed = 0
    for name, check in checks:
        start = time.monotonic()
        try:
            check()
        except Exception as exc:
            failed += 1
            print(f"  FAIL  {name}: {type(exc).__name__}: {exc}", flush=True)
            if name == "imports":
                break  # nothing else can work
        else:
            print(f"  ok    {name} ({time.monotonic() - start:.2f} s)", flush=True)
    print("check_interfaces: " + ("all checks passed" if not failed
                                  else f"{failed} check(s) FAILED"), flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
