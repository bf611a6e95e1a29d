"""The `ros2` commands a user needs with this node, for machines without
them (the package index's ROS 2 wheels have no `ros2` command line), on
the environment's ROS_DOMAIN_ID:

    .venv/bin/python -m cp_ros.cli echo /compliant_pivot/state -n 1
    .venv/bin/python -m cp_ros.cli goal /compliant_pivot/manipulate --mode pivot \\
        --x-d 0.2 --theta-d 0.3 --f-d -1.25 --duration 10
    .venv/bin/python -m cp_ros.cli calibrate --file /tmp/grasp.yaml
    .venv/bin/python -m cp_ros.cli param set /compliant_pivot estimator.noise_scale_max 10.0
    .venv/bin/python -m cp_ros.cli param get /compliant_pivot estimator.noise_scale_max
    .venv/bin/python -m cp_ros.cli call /compliant_pivot/tare

each the equivalent of `ros2 topic echo`, `ros2 action send_goal
--feedback` (of ~/manipulate and ~/calibrate), `ros2 param set|get` and `ros2 service call ...
std_srvs/srv/Trigger`. Exit status 0 on success, 1 when the node answers
with a failure (goal rejected or not succeeded, a parameter refused, a
Trigger failed), 2 on a usage error or when nothing answers in time.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from typing import List, Optional, Sequence

from .wait import WaitTimeout

TOPIC_TYPES = {
    "state": ("compliant_pivot_msgs.msg", "ContactState"),
    "twist": ("geometry_msgs.msg", "TwistStamped"),
    "wrench": ("geometry_msgs.msg", "WrenchStamped"),
    "diagnostics": ("diagnostic_msgs.msg", "DiagnosticArray"),
    "pose": ("geometry_msgs.msg", "PoseStamped"),
}


def _type_of(topic: str, given: Optional[str]):
    import importlib

    key = given or next((k for k in ("state", "diagnostics", "twist", "wrench") if topic.endswith(k)), None)
    if key is None or key not in TOPIC_TYPES:
        raise SystemExit(f"cp_ros.cli echo: give --type ({', '.join(TOPIC_TYPES)}) for {topic}")
    module, name = TOPIC_TYPES[key]
    return getattr(importlib.import_module(module), name)


def _show(msg, indent: str = "") -> str:
    """The message as `ros2 topic echo` prints it (YAML, nested fields indented)."""
    lines = []
    for name in msg.get_fields_and_field_types():
        v = getattr(msg, name)
        if hasattr(v, "get_fields_and_field_types"):
            lines.append(f"{indent}{name}:\n{_show(v, indent + '  ')}")
        elif isinstance(v, (list, tuple)) or type(v).__name__ in ("ndarray", "array"):
            items = list(v)
            if items and hasattr(items[0], "get_fields_and_field_types"):
                lines.append(f"{indent}{name}:")
                lines += [f"{indent}- " + _show(x, indent + "  ").lstrip() for x in items]
            else:
                lines.append(f"{indent}{name}: {[x.item() if hasattr(x, 'item') else x for x in items]}")
        else:
            lines.append(f"{indent}{name}: {v!r}" if isinstance(v, str) else f"{indent}{name}: {v}")
    return "\n".join(lines) + ("\n" if not indent else "")


def echo(peer, args) -> int:
    from .peer import reliable_qos

    got: List = []
    peer.record(_type_of(args.topic, args.type), args.topic, reliable_qos(10), got)
    deadline = time.monotonic() + args.timeout
    shown = 0
    while time.monotonic() < deadline and (args.n is None or shown < args.n):
        with peer.lock:
            fresh = got[shown:]
        for _, m in fresh[: None if args.n is None else args.n - shown]:
            print(_show(m), end="---\n", flush=True)
            shown += 1
        time.sleep(0.01)
    return 0 if shown else 2


def goal(peer, args) -> int:
    from compliant_pivot_msgs.action import Manipulate

    from .peer import manipulate_goal, send_goal

    g = manipulate_goal(mode=0 if args.mode == "regulate" else 1, approach=not args.no_approach,
                        x_d=args.x_d, theta_d=args.theta_d, f_d=args.f_d, duration=args.duration)
    run = send_goal(peer.action_client(Manipulate, args.action), g, timeout=args.timeout)
    print("Goal accepted" if run.accepted else "Goal rejected", flush=True)
    if not run.accepted:
        return 1
    res = run.result(timeout=args.duration + args.timeout + 60.0)
    print(f"Feedback: {len(run.feedback)} messages", flush=True)
    print(f"Result: status {res.status}, success {res.result.success}: {res.result.message}", flush=True)
    return 0 if res.result.success else 1


def calibrate(peer, args) -> int:
    """A Calibrate goal (``--file``: the parameter file to write): each new
    phase of the feedback as it comes, then the result and its values."""
    from compliant_pivot_msgs.action import Calibrate

    from .peer import send_goal

    # The node writes the file: an absolute path, whatever its working directory.
    g = Calibrate.Goal(parameter_file=os.path.abspath(args.file) if args.file else "",
                       timeout=args.calibration_timeout)
    run = send_goal(peer.action_client(Calibrate, args.action), g, timeout=args.timeout)
    print("Goal accepted" if run.accepted else "Goal rejected", flush=True)
    if not run.accepted:
        return 1
    future = run.handle.get_result_async()
    deadline = time.monotonic() + (args.calibration_timeout or 60.0) + args.timeout + 60.0
    shown, last = 0, ""
    while True:
        for _, fb in run.feedback[shown:]:
            f = fb.feedback
            line = (f"{f.phase} {f.index + 1}/{f.of}" if f.of else f.phase) + (" (holding)" if f.holding else "")
            if line != last:
                print(f"Feedback: {line} at {f.elapsed:.1f} s, push {f.push:.2f} N", flush=True)
                last = line
        shown = len(run.feedback)
        if future.done():
            break
        if time.monotonic() > deadline:
            raise WaitTimeout("no calibration result in time")
        time.sleep(0.05)
    res = future.result()
    r = res.result
    print(f"Result: status {res.status}, success {r.success}: {r.message}", flush=True)
    for v in r.values:
        numbers = [f"{x:.6g} +- {e:.2g}" for x, e in zip(v.value, v.std)] if v.std else [f"{x:.6g}" for x in v.value]
        print(f"  {v.name} [{v.frame or '-'}]: {', '.join(numbers)}", flush=True)
    return 0 if r.success else 1


def _param_value(text: str):
    """A ParameterValue from the command line, typed as `ros2 param set` types it (YAML)."""
    import yaml
    from rcl_interfaces.msg import ParameterType, ParameterValue

    v = yaml.safe_load(text)
    p = ParameterValue()
    if isinstance(v, bool):
        p.type, p.bool_value = ParameterType.PARAMETER_BOOL, v
    elif isinstance(v, int):
        p.type, p.integer_value = ParameterType.PARAMETER_INTEGER, v
    elif isinstance(v, float):
        p.type, p.double_value = ParameterType.PARAMETER_DOUBLE, v
    elif isinstance(v, str):
        p.type, p.string_value = ParameterType.PARAMETER_STRING, v
    elif isinstance(v, list) and all(isinstance(x, bool) for x in v):
        p.type, p.bool_array_value = ParameterType.PARAMETER_BOOL_ARRAY, v
    elif isinstance(v, list) and all(isinstance(x, int) and not isinstance(x, bool) for x in v):
        p.type, p.integer_array_value = ParameterType.PARAMETER_INTEGER_ARRAY, v
    elif isinstance(v, list) and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
        p.type, p.double_array_value = ParameterType.PARAMETER_DOUBLE_ARRAY, [float(x) for x in v]
    elif isinstance(v, list) and all(isinstance(x, str) for x in v):
        p.type, p.string_array_value = ParameterType.PARAMETER_STRING_ARRAY, v
    else:
        raise SystemExit(f"cp_ros.cli param set: cannot type {text!r}")
    return p


def _value_text(p) -> str:
    from rcl_interfaces.msg import ParameterType as T

    field = {T.PARAMETER_BOOL: "bool_value", T.PARAMETER_INTEGER: "integer_value",
             T.PARAMETER_DOUBLE: "double_value", T.PARAMETER_STRING: "string_value",
             T.PARAMETER_BOOL_ARRAY: "bool_array_value", T.PARAMETER_INTEGER_ARRAY: "integer_array_value",
             T.PARAMETER_DOUBLE_ARRAY: "double_array_value",
             T.PARAMETER_STRING_ARRAY: "string_array_value"}.get(p.type)
    return "not set" if field is None else str(list(getattr(p, field)) if "array" in field else getattr(p, field))


def param(peer, args) -> int:
    from rcl_interfaces.msg import Parameter
    from rcl_interfaces.srv import GetParameters, SetParameters

    node = args.node.rstrip("/")
    if args.op == "get":
        res = peer.call(GetParameters, f"{node}/get_parameters", GetParameters.Request(names=[args.name]),
                        timeout=args.timeout)
        print(f"Parameter value is: {_value_text(res.values[0])}" if res.values else "Parameter not set",
              flush=True)
        return 0 if res.values else 1
    if args.value is None:
        raise SystemExit("cp_ros.cli param set: NAME VALUE")
    req = SetParameters.Request(parameters=[Parameter(name=args.name, value=_param_value(args.value))])
    r = peer.call(SetParameters, f"{node}/set_parameters", req, timeout=args.timeout).results[0]
    print("Set parameter successful" if r.successful else f"Setting parameter failed: {r.reason}", flush=True)
    return 0 if r.successful else 1


def call(peer, args) -> int:
    from std_srvs.srv import Trigger

    r = peer.call(Trigger, args.service, Trigger.Request(), timeout=args.timeout)
    print(f"response: success={r.success} message={r.message!r}", flush=True)
    return 0 if r.success else 1


def parse(argv: Sequence[str]):
    ap = argparse.ArgumentParser(prog="cp_ros.cli", description=__doc__.split("\n\n")[0])
    ap.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for an answer (default 10)")
    sub = ap.add_subparsers(dest="cmd", required=True)
    e = sub.add_parser("echo", help="print messages of a topic (ros2 topic echo)")
    e.add_argument("topic")
    e.add_argument("--type", choices=sorted(TOPIC_TYPES))
    e.add_argument("-n", type=int, default=None, help="stop after N messages")
    g = sub.add_parser("goal", help="send a Manipulate goal and wait for its result (ros2 action send_goal)")
    g.add_argument("action", nargs="?", default="/compliant_pivot/manipulate")
    g.add_argument("--mode", choices=("regulate", "pivot"), default="regulate")
    g.add_argument("--no-approach", action="store_true")
    g.add_argument("--x-d", type=float, default=0.2)
    g.add_argument("--theta-d", type=float, default=0.3)
    g.add_argument("--f-d", type=float, default=-1.25)
    g.add_argument("--duration", type=float, default=10.0)
    k = sub.add_parser("calibrate", help="send a Calibrate goal, show its phases, values and the file written")
    k.add_argument("action", nargs="?", default="/compliant_pivot/calibrate")
    k.add_argument("--file", help="write the calibrated parameters there (the node writes it)")
    k.add_argument("--calibration-timeout", type=float, default=0.0,
                   help="the calibration's own timeout [s] (default: the node's, 60)")
    p = sub.add_parser("param", help="set or get a parameter (ros2 param set|get)")
    p.add_argument("op", choices=("set", "get"))
    p.add_argument("node")
    p.add_argument("name")
    p.add_argument("value", nargs="?")
    c = sub.add_parser("call", help="call a std_srvs/Trigger service: ~/tare, ~/stop (ros2 service call)")
    c.add_argument("service")
    return ap.parse_args(argv)


def main(argv: Optional[Sequence[str]] = None) -> int:
    args = parse(sys.argv[1:] if argv is None else argv)
    from .peer import Peer

    with Peer("cp_ros_cli") as peer:
        try:
            commands = {"echo": echo, "goal": goal, "calibrate": calibrate, "param": param, "call": call}
            return commands[args.cmd](peer, args)
        except WaitTimeout as e:
            print(f"cp_ros.cli: {e}", file=sys.stderr)
            return 2


if __name__ == "__main__":
    sys.exit(main())
