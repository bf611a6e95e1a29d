"""The node against ROS 2's own rules, through real DDS with rclpy peers:
parameter files matched as rcl matches them, one /parameter_events writer
with rcl's QoS, descriptors that carry the declared ranges, type changes
refused, --log-level validated and applied per logger (DEBUG on /rosout),
and use_sim_time (nothing but a WARN diagnostics until /clock; stamps from
/clock after).  Issue "A real ROS 2 package" points 2, 5 and 6, and the node
half of "Simulated time"."""

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from cp_ros.peer import Peer, reliable_qos, sensor_qos
from cp_ros.process import start_node
from cp_ros.wait import wait_for

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from rcl_interfaces.msg import Log, Parameter, ParameterEvent, ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, GetParameters, SetParameters
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

REPO = Path(__file__).resolve().parents[2]


def params_file(text):
    f = tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False, prefix="cp_params_")
    f.write(text)
    f.close()
    return f.name


def get_param(peer, fqn, name):
    r = peer.call(GetParameters, f"{fqn}/get_parameters", GetParameters.Request(names=[name]))
    v = r.values[0]
    return {ParameterType.PARAMETER_DOUBLE: v.double_value, ParameterType.PARAMETER_BOOL: v.bool_value,
            ParameterType.PARAMETER_STRING: v.string_value,
            ParameterType.PARAMETER_DOUBLE_ARRAY: list(v.double_array_value)}.get(v.type)


def set_param(peer, fqn, name, value: ParameterValue):
    req = SetParameters.Request(parameters=[Parameter(name=name, value=value)])
    return peer.call(SetParameters, f"{fqn}/set_parameters", req).results[0]


@pytest.fixture
def peer(ros_domain):
    p = Peer("conventions_peer")
    yield p
    p.close()


def started(node_binary, ros_args=(), params=()):
    node = start_node(node_binary, ros_args, params)
    return node


@pytest.mark.parametrize("name,text,fqn,expect", [
    # The shipped defaults under a renamed node: rcl starts with defaults.
    ("renamed", None, "/other", 0.01),
    ("wildcard with other nodes' keys",
     "/**:\n  ros__parameters:\n    use_sim_time: false\n    robot_description: '<robot/>'\n"
     "    qos_overrides:\n      /parameter_events:\n        publisher:\n          depth: 1000\n"
     "    approach:\n      speed: 0.02\n", "/compliant_pivot", 0.02),
    ("nested namespace keys",
     "left_arm:\n  compliant_pivot:\n    ros__parameters:\n      approach:\n        speed: 0.03\n",
     "/left_arm/compliant_pivot", 0.03),
    ("/* wildcard", "/*/compliant_pivot:\n  ros__parameters:\n    approach:\n      speed: 0.04\n",
     "/left_arm/compliant_pivot", 0.04),
])
def test_parameter_files_are_matched_as_rcl_matches_them(node_binary, peer, name, text, fqn, expect):
    path = str(REPO / "config" / "default.yaml") if text is None else params_file(text)
    ns, node_name = fqn.rsplit("/", 1)
    args = ["-r", f"__node:={node_name}"] + (["-r", f"__ns:={ns}"] if ns else []) + ["--params-file", path]
    node = started(node_binary, args)
    try:
        peer.wait_node(node_name, ns or "/")
        assert get_param(peer, fqn, "approach.speed") == pytest.approx(expect), name
        if "robot_description" in (text or ""):
            wait_for(lambda: "not a parameter of this node" in node.output(), 5, "the warning for robot_description")
    finally:
        node.stop()
        if text is not None:
            os.unlink(path)


def test_one_parameter_events_writer_with_rcl_qos(node_binary, peer):
    node = started(node_binary)
    try:
        peer.wait_node("compliant_pivot")
        pubs = wait_for(lambda: [p for p in peer.node.get_publishers_info_by_topic("/parameter_events")
                                 if p.node_name == "compliant_pivot"] or None, 10, "the node's /parameter_events writer")
        assert len(pubs) == 1, pubs
        assert pubs[0].qos_profile.durability == DurabilityPolicy.VOLATILE
        # A late subscriber gets no old event (volatile: nothing stamped before
        # it subscribed), then the new one.
        time.sleep(0.5)
        subscribed = time.time()
        events = peer.record(ParameterEvent, "/parameter_events", reliable_qos(100))
        peer.wait_matched()
        time.sleep(0.3)
        old = [e for _, e in events if e.node == "/compliant_pivot"
               and e.stamp.sec + e.stamp.nanosec * 1e-9 < subscribed - 0.05]
        assert not old, f"an old event replayed: {old}"
        r = set_param(peer, "/compliant_pivot", "approach.speed",
                      ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=0.02))
        assert r.successful, r.reason
        wait_for(lambda: [e for _, e in events if e.node == "/compliant_pivot"
                          and any(p.name == "approach.speed" for p in e.changed_parameters)] or None, 5,
                 "the change on /parameter_events")
    finally:
        node.stop()


def test_descriptors_ranges_type_changes_and_use_sim_time(node_binary, peer):
    node = started(node_binary)
    try:
        peer.wait_node("compliant_pivot")
        d = peer.call(DescribeParameters, "/compliant_pivot/describe_parameters",
                      DescribeParameters.Request(names=["controller.max_twist", "sensor.tare_time",
                                                        "use_sim_time"])).descriptors
        assert d[0].floating_point_range and d[0].floating_point_range[0].to_value == 1.0
        assert d[1].floating_point_range and d[1].floating_point_range[0].from_value == 1e-3
        assert not d[2].read_only and d[2].type == ParameterType.PARAMETER_BOOL
        # No implicit type change, as rcl: an integer for a double is refused.
        r = set_param(peer, "/compliant_pivot", "estimator.max_dt",
                      ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=1))
        assert not r.successful and "type double" in r.reason, r.reason
        # use_sim_time: settable at run time (test_use_sim_time_switches_at_run_time);
        # its own value is no change.
        r = set_param(peer, "/compliant_pivot", "use_sim_time",
                      ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=False))
        assert r.successful, r.reason
        assert get_param(peer, "/compliant_pivot", "use_sim_time") is False
    finally:
        node.stop()


def test_log_levels_are_validated_and_debug_reaches_rosout(node_binary, peer):
    p = subprocess.run([str(node_binary), "--ros-args", "--log-level", "bogus"], capture_output=True, text=True,
                       timeout=20)
    assert p.returncode != 0 and "accepted: debug, info, warn, error, fatal" in p.stderr, p.stderr
    logs = peer.record(Log, "/rosout", reliable_qos(1000))
    node = started(node_binary, ["--log-level", "rclcpp:=error", "--log-level", "compliant_pivot:=debug"])
    try:
        peer.wait_node("compliant_pivot")
        wait_for(lambda: any(m.name == "compliant_pivot" for _, m in logs), 10, "the node on /rosout")
        r = set_param(peer, "/compliant_pivot", "approach.speed",
                      ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=0.02))
        assert r.successful
        wait_for(lambda: [m for _, m in logs if m.name == "compliant_pivot" and m.level == Log.DEBUG] or None,
                 5, "a DEBUG record of the node on /rosout")
    finally:
        node.stop()


def test_console_lines_follow_rcutils_console_output_format(node_binary, ros_domain):
    """RCUTILS_CONSOLE_OUTPUT_FORMAT with every rcutils token and an unknown one;
    not a terminal and RCUTILS_COLORIZED_OUTPUT unset: no colour."""
    tokens = ["severity", "name", "time_as_nanoseconds", "time", "date_time_with_ms", "file_name", "line_number",
              "function_name", "bogus", "message"]
    env = {k: v for k, v in os.environ.items() if not k.startswith("RCUTILS_")}
    env["RCUTILS_CONSOLE_OUTPUT_FORMAT"] = "<" + "|".join("{%s}" % t for t in tokens)
    before = time.time_ns()
    node = start_node(node_binary, ["-r", "__ns:=/left_arm"], env=env)
    try:
        assert node.wait_output("|left_arm.compliant_pivot|", 20), node.output()
    finally:
        node.stop()
    after = time.time_ns()
    out = node.output()
    lines = [line for line in out.splitlines() if line.startswith("<") and "|left_arm.compliant_pivot|" in line]
    assert lines, out
    assert "\x1b" not in out, out
    fields = dict(zip(tokens, lines[0][1:].split("|", len(tokens) - 1)))
    assert fields["severity"] == "INFO", lines[0]
    ns = int(fields["time_as_nanoseconds"])
    assert before <= ns <= after and len(fields["time_as_nanoseconds"]) == 19, lines[0]
    assert fields["time"] == f"{ns // 10**9}.{ns % 10**9:09d}", lines[0]
    local = time.localtime(ns // 10**9)
    assert fields["date_time_with_ms"] == time.strftime("%Y-%m-%d %H:%M:%S", local) + f".{ns % 10**9 // 10**6:03d}"
    assert fields["file_name"].startswith("src/") and fields["file_name"].endswith(".rs"), lines[0]
    assert fields["line_number"].isdigit() and int(fields["line_number"]) > 0, lines[0]
    assert fields["function_name"].startswith("compliant_pivot::"), lines[0]
    assert fields["bogus"] == "{bogus}", lines[0]
    assert fields["message"], lines[0]
    # The last of the node's lines, at SIGINT, in the same format.
    assert lines[-1].endswith("|left the ROS graph"), out
    # No line of the node's logger in the old env_logger form.
    assert "compliant_pivot]" not in out, out


def test_use_sim_time_waits_for_clock_then_runs_on_it(node_binary, peer):
    twists = peer.record(TwistStamped, "/compliant_pivot/cmd_twist", reliable_qos())
    diags = peer.record(DiagnosticArray, "/diagnostics", reliable_qos())
    clock = peer.node.create_publisher(Clock, "/clock", 10)
    wrench = peer.node.create_publisher(WrenchStamped, "/compliant_pivot/wrench", sensor_qos())
    node = started(node_binary, params=["use_sim_time:=true"])
    try:
        peer.wait_node("compliant_pivot")
        wait_for(lambda: [d for _, d in diags if d.status and "waiting for /clock" in d.status[0].message] or None,
                 10, "diagnostics saying the node waits for /clock")
        assert get_param(peer, "/compliant_pivot", "use_sim_time") is True
        peer.wait_matched(wrench)
        w = WrenchStamped()
        w.header.frame_id = "l_force_torque_link"
        for _ in range(20):
            w.header.stamp = Time(sec=100, nanosec=0)
            wrench.publish(w)
            time.sleep(0.01)
        assert not twists, "a twist before the first /clock"
        # Simulated time from 100 s: the heartbeat's stamps are /clock's, not the wall clock's.
        peer.wait_matched(clock)
        deadline = time.monotonic() + 10
        sim = 100.0
        while time.monotonic() < deadline and not twists:
            sim += 0.01
            clock.publish(Clock(clock=Time(sec=int(sim), nanosec=int((sim % 1) * 1e9))))
            time.sleep(0.01)
        assert twists, "no twist after /clock"
        stamp = twists[-1][1].header.stamp
        assert 100 <= stamp.sec <= 120, stamp
    finally:
        node.stop()


def test_use_sim_time_switches_at_run_time(node_binary, peer):
    """`use_sim_time` set at run time, as in rclcpp: true subscribes to /clock
    (best effort), publishes nothing but the "waiting for /clock" diagnostics
    until it comes, then runs on it; false drops the subscription and runs on
    the system clock again. Each change is announced on /parameter_events.
    (Refused during a goal or a tare: src/parameters.rs's unit tests.)"""
    twists = peer.record(TwistStamped, "/compliant_pivot/cmd_twist", reliable_qos(200))
    diags = peer.record(DiagnosticArray, "/diagnostics", reliable_qos())
    events = peer.record(ParameterEvent, "/parameter_events", reliable_qos(100))
    clock = peer.node.create_publisher(Clock, "/clock", 10)
    node = started(node_binary)

    def clock_subscribers():
        return [s for s in peer.node.get_subscriptions_info_by_topic("/clock") if s.node_name == "compliant_pivot"]

    def announced(value):
        return [e for _, e in events if e.node == "/compliant_pivot" and any(
            p.name == "use_sim_time" and p.value.bool_value is value for p in e.changed_parameters)] or None

    def sim(value):
        r = set_param(peer, "/compliant_pivot", "use_sim_time",
                      ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=value))
        assert r.successful, r.reason
        return time.monotonic()

    try:
        peer.wait_node("compliant_pivot")
        # The idle heartbeat, stamped with the system clock.
        wait_for(lambda: twists and twists[-1][1].header.stamp.sec > 1e9 or None, 10, "a heartbeat twist")
        assert not clock_subscribers()
        switched = sim(True)
        assert get_param(peer, "/compliant_pivot", "use_sim_time") is True
        wait_for(lambda: announced(True), 5, "the change on /parameter_events")
        subs = wait_for(lambda: clock_subscribers() or None, 10, "the node's /clock subscription")
        assert subs[0].qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
        wait_for(lambda: [d for t, d in diags if t > switched and d.status
                          and "waiting for /clock" in d.status[0].message] or None,
                 10, "diagnostics saying the node waits for /clock")
        # Nothing else before the first /clock (the twists in flight at the switch aside).
        late = [m for t, m in twists if t > switched + 0.5]
        assert not late, f"a twist before the first /clock: {late[0].header.stamp}"
        peer.wait_matched(clock)
        deadline, t_sim = time.monotonic() + 10, 100.0
        while time.monotonic() < deadline and not [m for t, m in twists if t > switched + 0.5]:
            t_sim += 0.01
            clock.publish(Clock(clock=Time(sec=int(t_sim), nanosec=int((t_sim % 1) * 1e9))))
            time.sleep(0.01)
        on_sim = [m for t, m in twists if t > switched + 0.5]
        assert on_sim and 100 <= on_sim[-1].header.stamp.sec <= 120, on_sim[-1:]
        # Back to the system clock: its stamps again, and no /clock subscription.
        back = sim(False)
        wait_for(lambda: announced(False), 5, "the change back on /parameter_events")
        wait_for(lambda: [m for t, m in twists if t > back + 0.2 and m.header.stamp.sec > 1e9] or None, 10,
                 "a heartbeat twist stamped with the system clock again")
        wait_for(lambda: not clock_subscribers() or None, 10, "the /clock subscription gone")
        assert "use_sim_time: true" in node.output() and "use_sim_time: false" in node.output()
    finally:
        node.stop()


def _ns(k):
    """The stamp of step k: 100 s + k ms."""
    return Time(sec=100, nanosec=k * 1_000_000)


def test_sim_time_holds_a_wrench_for_the_pose_of_its_step(node_binary, peer):
    """Under use_sim_time a wrench waits for the /clock and the poses due at
    its stamp (src/sync.rs): DDS orders per topic only, so without it a
    step's pose that comes after its wrench would be missed, and lock-step
    runs would differ.  A pose sent late is waited for (its step's twist
    comes only after it was sent); a pose withheld ends the wait at
    timeouts.sim_sync, counted in /diagnostics, and after three misses in a
    row the stream is not waited for again (logged)."""
    twists = peer.record(TwistStamped, "/compliant_pivot/cmd_twist", reliable_qos(100))
    diags = peer.record(DiagnosticArray, "/diagnostics", reliable_qos())
    clock = peer.node.create_publisher(Clock, "/clock", reliable_qos())
    wrench = peer.node.create_publisher(WrenchStamped, "/compliant_pivot/wrench", reliable_qos())
    ee = peer.node.create_publisher(PoseStamped, "/compliant_pivot/ee_pose", reliable_qos())
    surface = peer.node.create_publisher(PoseStamped, "/compliant_pivot/surface_pose", reliable_qos())
    # A wide bound, so that a loaded machine cannot end a wait this test means to see through.
    node = started(node_binary, params=["use_sim_time:=true", "timeouts.sim_sync:=1.0"])

    def pose(k):
        m = PoseStamped()
        m.header.frame_id = "base_link"
        m.header.stamp = _ns(k)
        m.pose.position.x, m.pose.position.y = 0.6, 0.1 + 1e-6 * k
        m.pose.orientation.w = 1.0
        return m

    def send_wrench(k):
        w = WrenchStamped()
        w.header.frame_id = "l_force_torque_link"
        w.header.stamp = _ns(k)
        wrench.publish(w)

    def twist_of(k):
        with peer.lock:
            return next((t for t, m in twists if m.header.stamp == _ns(k)), None)

    def step(k, with_ee=True):
        clock.publish(Clock(clock=_ns(k)))
        surface.publish(pose(k))
        if with_ee:
            ee.publish(pose(k))
        send_wrench(k)

    try:
        peer.wait_node("compliant_pivot")
        peer.wait_matched(clock, wrench, ee, surface)
        # Regular steps: every stream learns its 1 ms grid.
        for k in range(1, 21):
            step(k)
            wait_for(lambda: twist_of(k), 10, f"the twist of step {k}")
        # The pose of step 21 after its wrench: the twist waits for it.
        step(21, with_ee=False)
        time.sleep(0.05)
        sent = time.monotonic()
        ee.publish(pose(21))
        wait_for(lambda: twist_of(21), 10, "the twist of step 21")
        assert twist_of(21) >= sent, "the wrench of step 21 was answered before its step's pose came"
        # Withheld three times: each wait ends at its bound; then no more waiting.
        for k in (22, 23, 24):
            step(k, with_ee=False)
            wait_for(lambda: twist_of(k), 10, f"the twist of step {k} (after the bound)")
        assert node.wait_output("ee pose is not stamped on the wrench's steps", 5), node.output()[-2000:]
        # Diagnostics come each second of node time: jump the clock.
        clock.publish(Clock(clock=Time(sec=103, nanosec=0)))

        def counted():
            with peer.lock:
                for _, d in reversed(diags):
                    for st in d.status:
                        v = {kv.key: kv.value for kv in st.values}.get("sim-time sync timeouts")
                        if v is not None:
                            return v
            return None
        wait_for(lambda: counted() is not None and int(counted()) >= 3 or None, 10,
                 "diagnostics counting the sync timeouts")
        assert int(counted()) == 3, counted()
    finally:
        node.stop()


def test_use_sim_time_is_not_changed_during_a_tare(node_binary, peer):
    """A change of use_sim_time while a tare measures is refused with the
    reason (the node's clock would jump under it; a goal likewise), and
    accepted after the tare's end. In lock-step simulated time, so the
    tare's end is a step, not a wall-clock guess."""
    twists = peer.record(TwistStamped, "/compliant_pivot/cmd_twist", reliable_qos(100))
    clock = peer.node.create_publisher(Clock, "/clock", reliable_qos())
    wrench = peer.node.create_publisher(WrenchStamped, "/compliant_pivot/wrench", reliable_qos())
    ee = peer.node.create_publisher(PoseStamped, "/compliant_pivot/ee_pose", reliable_qos())
    surface = peer.node.create_publisher(PoseStamped, "/compliant_pivot/surface_pose", reliable_qos())
    node = started(node_binary, params=["use_sim_time:=true", "sensor.tare_time:=0.03", "sensor.tare_samples:=0.0"])

    def step(k):
        clock.publish(Clock(clock=_ns(k)))
        for pub in (surface, ee):
            m = PoseStamped()
            m.header.frame_id, m.header.stamp = "base_link", _ns(k)
            m.pose.position.x, m.pose.position.z, m.pose.orientation.w = 0.6, 0.2, 1.0
            pub.publish(m)
        w = WrenchStamped()
        w.header.frame_id, w.header.stamp = "l_force_torque_link", _ns(k)
        wrench.publish(w)
        wait_for(lambda: [m for _, m in twists if m.header.stamp == _ns(k)] or None, 10, f"the twist of step {k}")

    def set_sim(value):
        return set_param(peer, "/compliant_pivot", "use_sim_time",
                         ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=value))

    try:
        peer.wait_node("compliant_pivot")
        peer.wait_matched(clock, wrench, ee, surface)
        for k in range(1, 11):
            step(k)
        tare = peer.service_client(Trigger, "/compliant_pivot/tare")
        assert tare.wait_for_service(timeout_sec=10)
        done = tare.call_async(Trigger.Request())
        wait_for(lambda: "tare: measuring" in node.output() or None, 10, "the tare started")
        r = set_sim(False)
        assert not r.successful and "a tare is measuring" in r.reason and "clock would jump" in r.reason, r.reason
        assert get_param(peer, "/compliant_pivot", "use_sim_time") is True
        k = 11
        while not done.done() and k < 200:
            step(k)
            k += 1
        assert done.done() and done.result().success, done.result() if done.done() else "no tare reply"
        r = set_sim(False)
        assert r.successful, r.reason
        assert get_param(peer, "/compliant_pivot", "use_sim_time") is False
    finally:
        node.stop()


def test_the_readme_run_commands_survive_the_shell():
    """Every `-r ~/...` remap in the shell blocks of README.md and of every
    docs/*.md is quoted: bash expands an unquoted `~` to the home directory
    and nothing is remapped."""
    files = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
    remaps = []
    for path in files:
        text = path.read_text()
        for fence in ("```bash", "```sh\n", "```shell"):
            for block in text.split(fence)[1:]:
                remaps += [(path.name, line) for line in block.split("```")[0].splitlines() if "~/" in line]
    assert remaps, "no ~/ remap in the shell blocks of README.md and docs/*.md"
    assert any(name == "README.md" for name, _ in remaps), "no ~/ remap in the README's commands"
    for name, line in remaps:
        for token in line.split():
            assert not token.startswith("~/"), f"unquoted ~/ in {name}: {line.strip()}"


# A fresh rclpy client (every `ros2 param set` is one), in its own process so
# that Fast DDS reads the XML profile: its writers' periodic heartbeat comes
# only every 60 s. It waits for the node in its graph and for the service,
# sends one set_parameters at once and prints the seconds from the service
# being ready to the reply (or "timeout").
FRESH_CLIENT = r"""
import sys, time
import rclpy
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
rclpy.init()
node = rclpy.create_node("fresh_client")
while ("compliant_pivot", "/") not in node.get_node_names_and_namespaces():
    time.sleep(0.001)
cli = node.create_client(SetParameters, "/compliant_pivot/set_parameters")
while not cli.service_is_ready():
    time.sleep(0.001)
ready = time.monotonic()
req = SetParameters.Request(parameters=[Parameter(name="approach.speed", value=ParameterValue(
    type=ParameterType.PARAMETER_DOUBLE, double_value=0.02))])
fut = cli.call_async(req)
rclpy.spin_until_future_complete(node, fut, timeout_sec=float(sys.argv[1]))
print(f"{time.monotonic() - ready:.3f}" if fut.done() and fut.result().results[0].successful else "timeout")
"""

SLOW_HEARTBEAT = """<?xml version="1.0" encoding="UTF-8" ?>
<dds xmlns="http://www.eprosima.com"><profiles>
  <data_writer profile_name="slow_heartbeat" is_default_profile="true">
    <times><heartbeat_period><sec>60</sec></heartbeat_period></times>
  </data_writer>
</profiles></dds>
"""

REQUEST_TOPIC = "rq/compliant_pivot/set_parametersRequest"


def test_a_fresh_clients_first_request_is_answered_without_a_heartbeat_wait(node_binary, ros_domain):
    """A fresh client's first request often reaches the node before the node
    has matched the client's request writer, and RustDDS drops it; it is
    repaired when the writer sends a HEARTBEAT. With the client's periodic
    heartbeat at 60 s, the answer within 20 s can only come from the
    heartbeat the node asks for on the match (its preemptive ACKNACK in Fast
    DDS's form, vendor/rustdds/PATCHED.md): before that fix it waited for the
    periodic one (3 s by default, the issue's "first set_parameters took 3 s").
    The node's RustDDS debug log shows each dropped request, so the test
    checks the case arose; the bound is 3x below the heartbeat period and
    far above a normal answer (milliseconds), not a latency figure."""
    profile = params_file(SLOW_HEARTBEAT).replace(".yaml", "")
    os.rename(profile + ".yaml", profile + ".xml")
    profile += ".xml"
    env = dict(os.environ, FASTDDS_DEFAULT_PROFILES_FILE=profile, RMW_IMPLEMENTATION="rmw_fastrtps_cpp")
    node = start_node(node_binary, env=dict(os.environ, RUST_LOG="info,rustdds::rtps::reader=debug"))

    def dropped():
        return sum(1 for line in node.output().splitlines() if "has no writer proxy" in line and REQUEST_TOPIC in line)

    try:
        answers = []
        # About half of the clients' first requests are dropped; 12 tries
        # leave a run without one at about 1 in 4000.
        for _ in range(12):
            p = subprocess.run([sys.executable, "-c", FRESH_CLIENT, "20"], env=env, capture_output=True,
                               text=True, timeout=60)
            assert p.returncode == 0, p.stdout + p.stderr
            answers.append(p.stdout.strip().splitlines()[-1])
            if dropped():
                break
        assert "timeout" not in answers, f"answers {answers}; node log:\n{node.output()[-3000:]}"
        assert dropped(), (f"no client's first request was dropped in {len(answers)} tries (answers {answers}): "
                           "the case under test did not arise")
        assert "sent unmatched" not in node.output(), node.output()[-3000:]
    finally:
        node.stop()
        os.unlink(profile)
