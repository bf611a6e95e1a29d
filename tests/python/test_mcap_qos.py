"""Every MCAP channel scripts/record_mcap.py writes carries rosbag2's
``offered_qos_profiles`` metadata (what ``ros2 bag play`` offers again): the
QoS of the topic's publishers as the graph reports them, in rosbag2's YAML
(metadata version 9, the form Jazzy and Kilted write and read).

A real rclpy publisher with a known non-default QoS (best effort, keep last
5, transient local, a 2 s deadline) and one with the defaults are recorded
for a few seconds; the channels' metadata must parse as YAML and hold those
values, byte for byte in the layout rosbag2's yaml-cpp writes.  The policy
names are checked against rmw's own ``rmw_qos_*_policy_to_str`` in the
Kilted and (when set up) the Jazzy venv.  src/replay/writer.rs writes the
same text for the replay's outputs (its Rust tests).
"""

import json
import subprocess
import sys
from pathlib import Path

import yaml

from cp_ros.process import Child

REPO = Path(__file__).resolve().parents[2]
RECORD = REPO / "scripts" / "record_mcap.py"
sys.path.insert(0, str(REPO / "scripts"))
import record_mcap  # noqa: E402

SPECIAL, PLAIN, SILENT = "/qos_probe/special", "/qos_probe/plain", "/qos_probe/silent"
INFINITE = {"sec": 9223372036, "nsec": 854775807}

PUBLISHER = f"""
import time, rclpy
from rclpy.duration import Duration
from rclpy.qos import QoSProfile, ReliabilityPolicy, DurabilityPolicy
from geometry_msgs.msg import WrenchStamped
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node("qos_probe")
special = node.create_publisher(WrenchStamped, "{SPECIAL}", QoSProfile(
    depth=5, reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.TRANSIENT_LOCAL,
    deadline=Duration(seconds=2)))
plain = node.create_publisher(String, "{PLAIN}", 10)
print("publishing", flush=True)
while True:
    special.publish(WrenchStamped())
    plain.publish(String(data="x"))
    time.sleep(0.02)
"""

RMW_NAMES = """
import ctypes, json, sys
lib = ctypes.CDLL(sys.argv[1])
out = {}
for kind in ("history", "reliability", "durability", "liveliness"):
    f = getattr(lib, f"rmw_qos_{kind}_policy_to_str")
    f.restype = ctypes.c_char_p
    out[kind] = {i: f(i).decode() for i in range(8) if f(i) is not None}
print(json.dumps(out))
"""


def channel_metadata(path: Path):
    from mcap.reader import make_reader
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    return {c.topic: dict(c.metadata) for c in summary.channels.values()}


def expected_text(history, depth, reliability, durability, deadline):
    """The block yaml-cpp's YAML::Dump gives for one rosbag2 profile (qos.cpp, version 9)."""
    def t(d):
        return f"    sec: {d['sec']}\n    nsec: {d['nsec']}\n"
    return (f"- history: {history}\n  depth: {depth}\n  reliability: {reliability}\n"
            f"  durability: {durability}\n  deadline:\n{t(deadline)}  lifespan:\n{t(INFINITE)}"
            f"  liveliness: automatic\n  liveliness_lease_duration:\n{t(INFINITE)}"
            f"  avoid_ros_namespace_conventions: false")


def test_recorded_channels_carry_the_publishers_offered_qos(tmp_path, ros_environment):
    out = tmp_path / "qos.mcap"
    pub = Child([sys.executable, "-c", PUBLISHER])
    rec = None
    try:
        assert pub.wait_output("publishing", 30), pub.output()
        rec = Child([sys.executable, str(RECORD), str(out), "--only", "--duration", "3",
                     "--topic", f"{SPECIAL}:geometry_msgs/msg/WrenchStamped",
                     "--topic", f"{PLAIN}:std_msgs/msg/String",
                     "--topic", f"{SILENT}:std_msgs/msg/String"])
        assert rec.wait(60) == 0, rec.output()
    finally:
        if rec is not None:
            rec.stop()
        pub.stop()
    meta = channel_metadata(out)
    assert set(meta) == {SPECIAL, PLAIN, SILENT}, rec.output()
    # Messages were recorded on both published topics (the channels came from real traffic).
    assert f"{SPECIAL} 0," not in rec.output() and f"{PLAIN} 0," not in rec.output(), rec.output()

    special = yaml.safe_load(meta[SPECIAL]["offered_qos_profiles"])
    assert isinstance(special, list) and len(special) == 1, meta[SPECIAL]
    q = special[0]
    assert q["reliability"] == "best_effort"
    assert q["durability"] == "transient_local"
    assert q["deadline"] == {"sec": 2, "nsec": 0}
    assert q["lifespan"] == INFINITE and q["liveliness_lease_duration"] == INFINITE
    assert q["liveliness"] == "automatic" and q["avoid_ros_namespace_conventions"] is False
    # History and depth are not in DDS discovery (Fast DDS): the graph says
    # unknown / 0, and rosbag2 records that too; where an rmw reports them,
    # they must be the publisher's keep_last 5.
    assert (q["history"], q["depth"]) in (("unknown", 0), ("keep_last", 5)), q
    assert meta[SPECIAL]["offered_qos_profiles"] == expected_text(
        q["history"], q["depth"], "best_effort", "transient_local", {"sec": 2, "nsec": 0})

    plain = yaml.safe_load(meta[PLAIN]["offered_qos_profiles"])
    assert [(p["reliability"], p["durability"], p["deadline"]) for p in plain] == [
        ("reliable", "volatile", INFINITE)], plain
    # No publisher at all: rosbag2's empty sequence.
    assert yaml.safe_load(meta[SILENT]["offered_qos_profiles"]) == []


def test_the_policy_names_are_rmws(skip_or_fail):
    venvs = [REPO / ".venv", REPO / ".venv-jazzy"]
    checked = 0
    for venv in venvs:
        lib, python = venv / "lib" / "librmw.so", venv / "bin" / "python"
        if not lib.exists() or not python.exists():
            if venv.name == ".venv":
                skip_or_fail(f"no {lib}")
            continue
        r = subprocess.run([str(python), "-c", RMW_NAMES, str(lib)], capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        names = {k: {int(i): n for i, n in v.items()} for k, v in json.loads(r.stdout).items()}
        assert names["history"] == record_mcap.HISTORY, venv
        assert names["reliability"] == record_mcap.RELIABILITY, venv
        assert names["durability"] == record_mcap.DURABILITY, venv
        assert names["liveliness"] == record_mcap.LIVELINESS, venv
        checked += 1
    assert checked >= 1


def test_offered_qos_profiles_text_without_a_graph():
    class Q:  # the attributes of rclpy's QoSProfile that the function reads
        history, depth, reliability, durability = 1, 7, 1, 2
        deadline = lifespan = liveliness_lease_duration = 2**63 - 1
        liveliness, avoid_ros_namespace_conventions = 1, False

    text = record_mcap.offered_qos_profiles([Q(), Q()])
    one = expected_text("keep_last", 7, "reliable", "volatile", INFINITE)
    assert text == one + "\n" + one
    assert yaml.safe_load(text)[1]["depth"] == 7
    assert record_mcap.offered_qos_profiles([]) == "[]"
    Q.history, Q.reliability = 3, 3  # UNKNOWN, as the graph reports history
    assert yaml.safe_load(record_mcap.offered_qos_profiles([Q()]))[0]["reliability"] == "unknown"
