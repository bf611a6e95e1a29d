#!/usr/bin/env python3
"""Record ROS 2 topics to an MCAP file in the layout ``ros2 bag record`` writes.

    record_mcap.py OUT.mcap [--duration S] [--outputs [NODE]] [--topic NAME[:TYPE] ...]

By default the mock PR2's topics (scripts/mock_pr2_node.py): the node's three
inputs ``/pr2/l_wrist_ft``, ``/pr2/l_gripper_tool_pose``,
``/pr2/table_tag_pose`` and the ground truth ``/pr2/ground_truth``.
``--outputs`` adds the node's outputs (``~/state``, ``~/cmd_twist``,
``~/object_pose``, ``~/contact_wrench`` of NODE, default /compliant_pivot);
``--topic`` adds (or, with ``--only``, replaces the defaults with) any topic,
its type given or taken from the graph.  Nothing is published; the mock is
not touched.

The file: profile ``ros2``, one schema per type named ``pkg/msg/Type`` with
encoding ``ros2msg`` (the ``.msg`` text and its dependencies after lines of
80 ``=`` and ``MSG: pkg/Type``, as rosbag2 writes them, from the ``.msg``
files of the installed packages), one channel per topic with message
encoding ``cdr``; every message is the serialized CDR payload as it came off
the wire (raw subscriptions: nothing is deserialised), its log time the
DDS reception time and its publish time the writer's source timestamp
(system clock, nanoseconds), as rosbag2 records them.  Messages are written
in callback order, which can differ from reception order across topics by
the executor's backlog; compliant_pivot_replay reads in log order (its
reorder window).  Sensor topics are subscribed best effort, the others
reliable, all keep-last 1000 so that a slow callback does not lose samples.

Each channel carries, as rosbag2's MCAP plugin writes it, the metadata
``offered_qos_profiles``: the QoS of every publisher of the topic in the
graph (``get_publishers_info_by_topic``) when its first message arrives
(:func:`offered_qos_profiles`), so that ``ros2 bag play`` offers the recorded
QoS.  A channel is registered at its first message (until the graph shows a
publisher, at most :data:`GRAPH_WAIT` s, its messages wait); a topic with no
message gets its channel when the recording stops.

Stops after ``--duration`` seconds or on SIGINT/SIGTERM, closes the file
(summary and index written) and prints the message count per topic.  Once
every subscription exists it prints ``record_mcap: recording`` (for scripts
that wait for it).
"""

from __future__ import annotations

import argparse
import functools
import os
import re
import signal
import sys
import time
from pathlib import Path
from typing import Dict, List, Optional

MOCK_TOPICS = {
    "/pr2/l_wrist_ft": "geometry_msgs/msg/WrenchStamped",
    "/pr2/l_gripper_tool_pose": "geometry_msgs/msg/PoseStamped",
    "/pr2/table_tag_pose": "geometry_msgs/msg/PoseStamped",
    "/pr2/ground_truth": "compliant_pivot_msgs/msg/GroundTruth",
}
NODE_OUTPUTS = {
    "state": "compliant_pivot_msgs/msg/ContactState",
    "cmd_twist": "geometry_msgs/msg/TwistStamped",
    "object_pose": "geometry_msgs/msg/PoseWithCovarianceStamped",
    "contact_wrench": "geometry_msgs/msg/WrenchStamped",
}
# Best effort (the node's sensor inputs, as the mock publishes them); the rest reliable.
SENSOR_TYPES = {"geometry_msgs/msg/WrenchStamped", "geometry_msgs/msg/PoseStamped"}
SEPARATOR = "=" * 80
DEPTH = 1000
# Seconds a topic's first messages wait for its publisher to show in the graph.
GRAPH_WAIT = 1.0
# rmw's short names of the policies (rmw_qos_*_policy_to_str, the same in the
# Jazzy and the Kilted librmw), by enum value; rosbag2 writes "unknown" for
# the UNKNOWN value and for what the graph cannot tell (history, depth 0).
HISTORY = {0: "system_default", 1: "keep_last", 2: "keep_all"}
RELIABILITY = {0: "system_default", 1: "reliable", 2: "best_effort", 4: "best_available"}
DURABILITY = {0: "system_default", 1: "transient_local", 2: "volatile", 4: "best_available"}
LIVELINESS = {0: "system_default", 1: "automatic", 3: "manual_by_topic", 5: "best_available"}
PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
              "uint32", "int64", "uint64", "string", "wstring"}


def _msg_file(ros_type: str) -> Path:
    """The .msg file of ``pkg/msg/Type`` in the installed share directories."""
    from ament_index_python.packages import get_package_share_directory
    pkg, _, name = ros_type.split("/")
    path = Path(get_package_share_directory(pkg)) / "msg" / f"{name}.msg"
    if not path.exists():
        raise FileNotFoundError(f"{ros_type}: no {path}")
    return path


def _field_types(text: str, pkg: str) -> List[str]:
    """The complex types a .msg text names (``pkg/Type``), in order."""
    out = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        if len(parts) > 1 and "=" in parts[1]:
            continue  # a constant: TYPE NAME=VALUE
        base = re.sub(r"\[[^\]]*\]$", "", parts[0])  # arrays, bounded or not
        base = re.sub(r"<=\d+$", "", base)  # bounded strings
        if base in PRIMITIVES:
            continue
        if base == "Header":
            out.append("std_msgs/Header")
        elif "/" in base:
            out.append(base.replace("/msg/", "/"))
        else:
            out.append(f"{pkg}/{base}")
    return out


def ros2msg_schema(ros_type: str) -> str:
    """rosbag2's ``ros2msg`` schema text: the type's .msg, then each dependency once."""
    pkg, _, name = ros_type.split("/")
    main = _msg_file(ros_type).read_text()
    text = main if main.endswith("\n") else main + "\n"
    seen: List[str] = []

    def visit(t_text: str, t_pkg: str):
        for dep in _field_types(t_text, t_pkg):
            if dep in seen:
                continue
            seen.append(dep)
            dpkg, dname = dep.split("/")
            visit(_msg_file(f"{dpkg}/msg/{dname}").read_text(), dpkg)

    visit(main, pkg)
    for dep in seen:
        dpkg, dname = dep.split("/")
        body = _msg_file(f"{dpkg}/msg/{dname}").read_text()
        text += f"{SEPARATOR}\nMSG: {dep}\n{body if body.endswith(chr(10)) else body + chr(10)}"
    return text


def _rmw_time(d) -> str:
    """A duration (rclpy Duration, or nanoseconds) as rosbag2's ``{sec, nsec}``
    mapping; rclpy's Infinite (2**63 - 1 ns) is rmw's RMW_DURATION_INFINITE,
    {9223372036, 854775807}."""
    ns = int(getattr(d, "nanoseconds", d))
    sec, nsec = divmod(max(ns, 0), 1_000_000_000)
    return f"    sec: {sec}\n    nsec: {nsec}\n"


def offered_qos_profiles(profiles) -> str:
    """rosbag2's ``offered_qos_profiles`` text for these rclpy QoS profiles.

    Followed from ros2/rosbag2, branch jazzy (0.26.5):
    rosbag2_storage/src/rosbag2_storage/qos.cpp (``YAML::convert<rclcpp::QoS>::encode``
    at metadata version 9, ``serialize_rclcpp_qos_vector`` = ``YAML::Dump`` of the
    sequence) and rosbag2_storage_mcap/src/mcap_storage.cpp (``create_topic``: the
    channel metadata key).  Rolling after the April 2025 QoS change (#1960), which
    Kilted branched from, encodes the same; the readers of both auto-detect this
    string form (and version 8's integers).  The same text as
    src/replay/writer.rs ``offered_qos_profiles``: one block per publisher, in
    yaml-cpp's layout, no final newline; ``[]`` for none.
    """
    blocks = []
    for q in profiles:
        def name(table, value):
            return table.get(int(value), "unknown")
        blocks.append(
            f"- history: {name(HISTORY, q.history)}\n"
            f"  depth: {int(q.depth)}\n"
            f"  reliability: {name(RELIABILITY, q.reliability)}\n"
            f"  durability: {name(DURABILITY, q.durability)}\n"
            f"  deadline:\n{_rmw_time(q.deadline)}"
            f"  lifespan:\n{_rmw_time(q.lifespan)}"
            f"  liveliness: {name(LIVELINESS, q.liveliness)}\n"
            f"  liveliness_lease_duration:\n{_rmw_time(q.liveliness_lease_duration)}"
            f"  avoid_ros_namespace_conventions: {'true' if q.avoid_ros_namespace_conventions else 'false'}")
    return "\n".join(blocks) if blocks else "[]"


def _message_class(ros_type: str):
    import importlib
    pkg, kind, name = ros_type.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out", type=Path, help="the MCAP file to write")
    ap.add_argument("--duration", type=float, default=None, help="seconds to record (default: until SIGINT)")
    ap.add_argument("--outputs", nargs="?", const="/compliant_pivot", default=None, metavar="NODE",
                    help="also record the node's outputs (~/state, ~/cmd_twist, ~/object_pose, "
                         "~/contact_wrench of NODE, default /compliant_pivot)")
    ap.add_argument("--topic", action="append", default=[], metavar="NAME[:TYPE]",
                    help="also record this topic (TYPE pkg/msg/Type; default: from the graph)")
    ap.add_argument("--only", action="store_true", help="only the --topic / --outputs topics, not the mock's")
    ap.add_argument("--shm", action="store_true",
                    help="keep Fast DDS's shared-memory transport (default: UDPv4 only, "
                         "unless FASTDDS_BUILTIN_TRANSPORTS is set)")
    ap.add_argument("--discovery-timeout", type=float, default=10.0,
                    help="seconds to wait for the type of a --topic given without one")
    return ap.parse_args(argv)


def wanted_topics(args) -> Dict[str, Optional[str]]:
    topics: Dict[str, Optional[str]] = {} if args.only else dict(MOCK_TOPICS)
    if args.outputs:
        fqn = args.outputs.rstrip("/") or "/compliant_pivot"
        for leaf, ty in NODE_OUTPUTS.items():
            topics[f"{fqn}/{leaf}"] = ty
    for spec in args.topic:
        name, _, ty = spec.partition(":")
        topics[name] = ty or None
    return topics


def main(argv=None) -> int:
    args = parse_args(argv)
    if not args.shm:
        # Fast DDS's shared-memory transport drops a slow best-effort reader's
        # samples for good once its port queue fills (seen here: the inputs
        # stopped after ~2 s while the reliable ~/state went on); UDP on
        # loopback buffers in the socket and keeps up.
        os.environ.setdefault("FASTDDS_BUILTIN_TRANSPORTS", "UDPv4")
    import rclpy
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from mcap.writer import CompressionType, Writer

    stop = {"flag": False}

    def on_signal(signum, _frame):
        stop["flag"] = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)

    rclpy.init(args=None, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = rclpy.create_node("record_mcap")
    topics = wanted_topics(args)
    deadline = time.monotonic() + args.discovery_timeout
    while any(t is None for t in topics.values()):
        known = dict(node.get_topic_names_and_types())
        for name, ty in topics.items():
            if ty is None and known.get(name):
                topics[name] = known[name][0]
        if time.monotonic() > deadline:
            missing = [n for n, t in topics.items() if t is None]
            print(f"record_mcap: error: no publisher of {', '.join(missing)} within "
                  f"{args.discovery_timeout:g} s: give the type as NAME:pkg/msg/Type", file=sys.stderr)
            return 1
        rclpy.spin_once(node, timeout_sec=0.1)

    f = open(args.out, "wb")
    writer = Writer(f, compression=CompressionType.NONE)
    writer.start(profile="ros2", library="compliant_pivot record_mcap.py")
    schema_ids: Dict[str, int] = {}
    channels: Dict[str, int] = {}
    # Messages of a topic whose channel is not registered yet: (log, publish, data).
    pending: Dict[str, List] = {}
    first_seen: Dict[str, float] = {}
    counts: Dict[str, int] = {}
    seq = [0]
    subs = []

    def write(name: str, received: int, published: int, data: bytes) -> None:
        seq[0] += 1
        writer.add_message(channel_id=channels[name], log_time=received, data=data, publish_time=published,
                           sequence=seq[0])
        counts[name] += 1

    def register(name: str, force: bool) -> None:
        """The channel of ``name`` with its publishers' QoS, once the graph has
        one (or ``force``); then its waiting messages, in order."""
        if name in channels:
            return
        publishers = node.get_publishers_info_by_topic(name)
        if not publishers and not force:
            return
        ty = topics[name]
        channels[name] = writer.register_channel(
            topic=name, message_encoding="cdr", schema_id=schema_ids[ty],
            metadata={"offered_qos_profiles": offered_qos_profiles([p.qos_profile for p in publishers])})
        for m in pending.pop(name, []):
            write(name, *m)

    for name, ty in topics.items():
        if ty not in schema_ids:
            schema_ids[ty] = writer.register_schema(name=ty, encoding="ros2msg",
                                                    data=ros2msg_schema(ty).encode())
        counts[name] = 0
        best_effort = ty in SENSOR_TYPES
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=DEPTH,
                         reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE)

        def callback(name: str, data: bytes, info) -> None:
            # As rosbag2: log time = reception (DDS), publish time = the writer's source timestamp.
            received = info.get("received_timestamp") or time.time_ns()
            published = info.get("source_timestamp") or received
            if name in channels:
                write(name, received, published, data)
            else:
                first_seen.setdefault(name, time.monotonic())
                pending.setdefault(name, []).append((received, published, data))

        # Two positional arguments: rclpy passes the message info (reception time) too.
        subs.append(node.create_subscription(_message_class(ty), name, functools.partial(callback, name),
                                             qos, raw=True))
    print(f"record_mcap: recording {len(topics)} topics to {args.out}", flush=True)
    end = None if args.duration is None else time.monotonic() + args.duration
    try:
        while not stop["flag"] and (end is None or time.monotonic() < end):
            rclpy.spin_once(node, timeout_sec=0.05)
            for name in list(pending):
                register(name, force=time.monotonic() - first_seen[name] > GRAPH_WAIT)
    finally:
        for name in topics:
            register(name, force=True)
        writer.finish()
        f.close()
        for s in subs:
            node.destroy_subscription(s)
        node.destroy_node()
        rclpy.try_shutdown()
    total = sum(counts.values())
    per = ", ".join(f"{n} {c}" for n, c in counts.items())
    print(f"record_mcap: {total} messages to {args.out} ({per})", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
