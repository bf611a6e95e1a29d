"""compliant_pivot against a plain Cyclone DDS participant (no ROS on the peer side).

The node (ros2-client over RustDDS) is tested everywhere else against rclpy on
Fast DDS; a user may run it beside Cyclone DDS instead (rmw_cyclonedds_cpp,
or any DDS application). This file talks to the node through the `cyclonedds`
Python package (scripts/requirements-ros.txt) only: the messages are the IDL
structs of cyclone_types.py, written from the .msg files, with the ROS 2 DDS
type names (`geometry_msgs::msg::dds_::WrenchStamped_`, ...) on the ROS 2 DDS
topics (`rt/test/compliant_pivot/wrench`, `rq/.../send_goalRequest`, ...).

What is checked, in both discovery setups below:

- inputs from Cyclone drive the node: WrenchStamped on `rt/.../wrench` and the
  two PoseStamped on `rt/.../ee_pose` and `rt/.../surface_pose`, written best
  effort, keep last 10 (the node's sensor QoS); the node's TwistStamped on
  `rt/.../cmd_twist` is read back from Cyclone (reliable, as the node's
  outputs are) and the twists carry the stamps of the wrench samples sent,
  in order; the count sent and echoed is printed;
- `~/state` (compliant_pivot_msgs/msg/ContactState) is readable from Cyclone
  with sane values: stamp of a sent wrench, surface frame, the grasp height of
  the fed poses, initial stiffness and covariance, idle, no fault;
- the action through its DDS services from plain Cyclone, no rclpy: a goal on
  `rq/.../manipulate/_action/send_goalRequest` (the ROS 2 request layout:
  goal_id UUID then the Goal fields) is refused with `accepted: false` when it
  asks for no approach out of contact, and accepted on `rr/.../send_goalReply`
  when it asks for one; the goal runs (the arm moves down, the feedback on
  `rt/.../_action/feedback` names our goal id and echoes its targets field by
  field, `rt/.../_action/status` shows it executing); a get_result request
  sent at once is answered when a cancel request from Cyclone ends the goal
  (CANCELED, zero twist).

Request/reply from plain Cyclone works although the node's services use
ros2-client's "Enhanced" RPC mapping, which expects the request's identity
in the RELATED_SAMPLE_IDENTITY inline QoS parameter (the Python binding cannot
write inline QoS): ros2-client then falls back to the identity of the request
sample itself (writer GUID and sequence number; it logs a warning "related_
sample_identity missing"), the node's reply gate waits for the Cyclone
participant's reply reader on that GUID prefix, and the reply payload carries
no header, so the plain Response struct reads it. Cyclone cannot see which
request a reply answers (the related identity travels in inline QoS, not
exposed by the binding), so each call here waits for its reply before the
next one on the same service.

Not covered, and not working: a ROS 2 client on rmw_cyclonedds_cpp. That RMW
does not use the Enhanced mapping but puts its own 16-byte header (client GUID
half, sequence number) before the request in the payload, and expects it
before the reply. The node reads such a request as goal_id = the header and
the Goal from the real goal_id's bytes; tried by hand with that
layout from plain Cyclone: the request fails to deserialise (the "approach"
bool is a random UUID byte), the node drops it without a log line, no reply.
The node's topics are unaffected.

Discovery setups (what a user meets):

- loopback only: the node with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, Cyclone
  with CYCLONEDDS_URI = LOOPBACK_XML (interface 127.0.0.1, multicast off,
  participant index auto, peer 127.0.0.1);
- the default network: both with no discovery settings at all (multicast SPDP
  on the non-loopback interface). So that this multicast never leaves the
  machine, this case runs inside a private network namespace made for the test
  (`unshare --net`, root): loopback plus one veth interface 198.51.100.1/24
  whose peer end has no address. The scenario runs there in a child Python
  process (this file run as a script) that starts the node itself.

Each test takes its own ROS_DOMAIN_ID, reserved with a lock file
(cp_ros.env.reserved_domain) so parallel test runs do not share one. Waits are for matching and for messages,
with deadlines; nothing asserts a rate. Without `cyclonedds` the tests skip,
and fail under CI (CI set). Without `unshare`/`ip`/root the default-network
case skips (fails under CI).
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import threading
import time
import traceback
import uuid
from pathlib import Path

import pytest

from cp_ros.env import reserved_domain
from cp_ros.messages import is_zero_twist as is_zero, non_finite_fields
from cp_ros.process import start_node
from cp_ros.wait import wait_for

try:
    from cyclonedds.core import Policy, Qos
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.pub import DataWriter
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic
    from cyclonedds.util import duration

    import cyclone_types as T
    CYCLONE_ERROR = None
except Exception as exc:  # ImportError, or the bundled C library failing to load
    CYCLONE_ERROR = repr(exc)

# Cyclone on loopback only (the recipe for the README): no multicast (Linux's
# lo has none), unicast discovery to the well-known ports of 127.0.0.1.
LOOPBACK_XML = (
    '<CycloneDDS><Domain Id="any">'
    '<General><Interfaces><NetworkInterface address="127.0.0.1"/></Interfaces>'
    '<AllowMulticast>false</AllowMulticast></General>'
    '<Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>32</MaxAutoParticipantIndex>'
    '<Peers><Peer address="127.0.0.1"/></Peers></Discovery>'
    '</Domain></CycloneDDS>'
)

# Private network namespace of the default-network case: loopback and one
# veth interface with a documentation-range address; nothing routes out.
NETNS_SETUP = (
    "ip link set lo up"
    " && ip link add cp0 type veth peer name cp1"
    " && ip addr add 198.51.100.1/24 dev cp0"
    " && ip link set cp1 up && ip link set cp0 up"
    " && ip route add 224.0.0.0/4 dev cp0"
)

# Generous input timeouts: the test is about the wire, not about a Python
# feeder's jitter on a loaded 2-core machine.
NODE_PARAMS = {"timeouts.wrench": 0.5, "timeouts.ee_pose": 0.5, "timeouts.surface_pose": 1.0}
NS = "/test"
WRENCH_HZ, POSE_EVERY = 500.0, 5
MATCH_TIMEOUT = 30.0
MSG_TIMEOUT = 30.0
# Ground-truth of the feeder: end-effector 0.15 m above the table, zero wrench.
EE_Z, SURFACE_Z = 0.9, 0.75
APPROACH_GOAL = dict(mode=0, approach=True, x_d=0.0, theta_d=0.3, f_d=-1.25, duration=10.0)


def stamp_key(stamp):
    return (stamp.sec, stamp.nanosec)


class CyclonePeer:
    """A plain Cyclone DDS participant on the node's DDS topics.

    Readers are polled by a thread into lists of (monotonic time, sample);
    a feeder thread plays a still robot: zero wrench at WRENCH_HZ, the two
    poses every POSE_EVERY-th wrench sample, all with the same stamp.
    """

    def __init__(self, domain, ns=NS, node="compliant_pivot"):
        self.dp = DomainParticipant(domain)
        x1 = Policy.DataRepresentation(use_cdrv0_representation=True)  # XCDR1, as the ROS 2 RMWs write
        # The node's sensor QoS (best effort, keep last 10) for what we write.
        sensor = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(10), Policy.Durability.Volatile, x1)
        # Reliable readers (the node's outputs are reliable, keep last 10, volatile);
        # the reader's own depth is ours to choose.
        reliable = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(200),
                       Policy.Durability.Volatile, x1)
        # The action status is transient local, keep last 1 (ROS 2 action default).
        latched = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(1),
                      Policy.Durability.TransientLocal, x1)
        # Service requests: reliable, volatile (the node's service QoS).
        request = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(10),
                      Policy.Durability.Volatile, x1)
        priv = f"{ns.strip('/')}/{node}"
        act = f"{priv}/manipulate/_action"
        dp = self.dp

        def topic(name, typ):
            return Topic(dp, name, typ)

        self.w_wrench = DataWriter(dp, topic(f"rt/{priv}/wrench", T.WrenchStamped), qos=sensor)
        self.w_ee = DataWriter(dp, topic(f"rt/{priv}/ee_pose", T.PoseStamped), qos=sensor)
        self.w_surface = DataWriter(dp, topic(f"rt/{priv}/surface_pose", T.PoseStamped), qos=sensor)
        self.readers = {
            "twist": DataReader(dp, topic(f"rt/{priv}/cmd_twist", T.TwistStamped), qos=reliable),
            "state": DataReader(dp, topic(f"rt/{priv}/state", T.ContactState), qos=reliable),
            "feedback": DataReader(dp, topic(f"rt/{act}/feedback", T.ManipulateFeedbackMessage), qos=reliable),
            "status": DataReader(dp, topic(f"rt/{act}/status", T.GoalStatusArray), qos=latched),
        }
        # The action's three services: (request writer, reply reader).
        self.services = {}
        for srv, req_t, rep_t in (("send_goal", T.ManipulateSendGoalRequest, T.ManipulateSendGoalResponse),
                                  ("get_result", T.ManipulateGetResultRequest, T.ManipulateGetResultResponse),
                                  ("cancel_goal", T.CancelGoalRequest, T.CancelGoalResponse)):
            w = DataWriter(dp, topic(f"rq/{act}/{srv}Request", req_t), qos=request)
            r = DataReader(dp, topic(f"rr/{act}/{srv}Reply", rep_t), qos=reliable)
            self.services[srv] = w
            self.readers[srv] = r
        self.got = {k: [] for k in self.readers}
        self.lock = threading.Lock()
        self.done = threading.Event()
        self.sent = []            # stamps (sec, nanosec) of the wrench samples written, in order
        self.sent_set = set()
        self.poses_sent = 0
        self.feeding = threading.Event()
        self.poller = threading.Thread(target=self._poll, daemon=True)
        self.poller.start()
        self.feeder = threading.Thread(target=self._feed, daemon=True)
        self.feeder.start()

    # --- threads ---------------------------------------------------------------------------

    def _poll(self):
        while not self.done.is_set():
            for k, r in self.readers.items():
                samples = r.take(N=500)
                if samples:
                    t = time.monotonic()
                    with self.lock:
                        self.got[k].extend((t, s) for s in samples)
            time.sleep(0.005)

    def _feed(self):
        period = 1.0 / WRENCH_HZ
        i = 0
        t_next = time.monotonic()
        while not self.done.is_set():
            if not self.feeding.wait(timeout=0.05):
                t_next = time.monotonic()
                continue
            now = time.time_ns()
            st = T.Time(sec=now // 1_000_000_000, nanosec=now % 1_000_000_000)
            if i % POSE_EVERY == 0:
                # The tool frame of a real gripper: turned by pi about y (its x
                # at the tip, its -x, the default angle axis, along t).
                self.w_ee.write(self._pose(st, EE_Z, T.Quaternion(y=1.0, w=0.0)))
                self.w_surface.write(self._pose(st, SURFACE_Z))
                self.poses_sent += 1
            self.w_wrench.write(T.WrenchStamped(header=T.Header(stamp=st, frame_id="l_force_torque_link")))
            with self.lock:
                self.sent.append(stamp_key(st))
                self.sent_set.add(stamp_key(st))
            i += 1
            t_next += period
            delay = t_next - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            else:
                t_next = time.monotonic()

    @staticmethod
    def _pose(stamp, z, q=None):
        return T.PoseStamped(header=T.Header(stamp=stamp, frame_id="base_link"),
                             pose=T.Pose(position=T.Point(x=0.6, z=z), orientation=q or T.Quaternion(w=1.0)))

    # --- helpers ---------------------------------------------------------------------------

    def samples(self, key, since=0.0):
        with self.lock:
            return [(t, s) for t, s in self.got[key] if t >= since]

    def echoed(self, since=0.0):
        """Twists whose stamp is that of a wrench sample we sent."""
        with self.lock:
            sent = set(self.sent_set)
            return [(t, s) for t, s in self.got["twist"] if t >= since and stamp_key(s.header.stamp) in sent]

    def wait_matched(self, timeout=MATCH_TIMEOUT):
        """Every writer has matched the node's reader and every reader the node's writer."""
        writers = {"wrench": self.w_wrench, "ee_pose": self.w_ee, "surface_pose": self.w_surface,
                   **{f"{k} request": w for k, w in self.services.items()}}

        def missing():
            m = [k for k, w in writers.items() if w.get_publication_matched_status().current_count < 1]
            m += [k for k, r in self.readers.items() if r.get_subscription_matched_status().current_count < 1]
            return m

        t0 = time.monotonic()
        try:
            wait_for(lambda: not missing(), timeout, "matching")
        except AssertionError:
            raise AssertionError(f"not matched after {timeout} s: {missing()}")
        return time.monotonic() - t0

    def call(self, service, request, timeout=MSG_TIMEOUT):
        """Write a request and wait for the next reply on the service's reply topic."""
        n = len(self.samples(service))
        self.services[service].write(request)
        return wait_for(lambda: (lambda r: r[n][1] if len(r) > n else None)(self.samples(service)), timeout,
                        f"the reply of {service}")

    def close(self):
        self.done.set()
        self.feeding.clear()
        self.feeder.join(timeout=2)
        self.poller.join(timeout=2)
        self.dp.__del__()  # deletes the participant and its entities: leaves the graph now


def finite(state):
    """Every floating-point field of the state (cp_ros.messages walks the dataclass)."""
    return not non_finite_fields(state)


# --- scenarios (run in this process or, for the default network, in a netns child) -------

def scenario_topics(peer):
    """Inputs from Cyclone reach the node; its twists and state are readable from Cyclone."""
    figures = {"match_s": round(peer.wait_matched(), 2)}
    # Before any input the idle node already publishes zero twists: the reader path works.
    wait_for(lambda: peer.samples("twist"), MSG_TIMEOUT, "a first twist from the node")
    n_send = 1000
    peer.feeding.set()
    wait_for(lambda: len(peer.sent) >= n_send, 60, f"{n_send} wrench samples written")
    peer.feeding.clear()
    sent = list(peer.sent)
    # Wait until what will arrive has arrived: all echoed, or nothing new for 2 s.
    last = [-1, time.monotonic()]

    def settled():
        n = len(peer.echoed())
        if n != last[0]:
            last[:] = [n, time.monotonic()]
        return n >= len(sent) or time.monotonic() - last[1] > 2.0

    wait_for(settled, MSG_TIMEOUT, "the echoed twists to settle")
    echoed = [s for _, s in peer.echoed()]
    figures.update(wrench_sent=len(sent), poses_sent=peer.poses_sent, twists_echoed=len(echoed),
                   twists_total=len(peer.samples("twist")))
    assert len(echoed) >= 200, f"only {len(echoed)} of {len(sent)} wrench stamps came back on cmd_twist"
    keys = [stamp_key(s.header.stamp) for s in echoed]
    assert keys == sorted(keys) and len(set(keys)) == len(keys), "echoed twists out of order or repeated"
    assert all(s.header.frame_id == "base_link" for s in echoed), {s.header.frame_id for s in echoed}
    # Idle (no goal): every command is zero.
    assert all(is_zero(s) for s in echoed), next(s for s in echoed if not is_zero(s))
    # ~/state: formed from our wrench and poses, with sane values.
    sent_set = set(sent)
    states = [s for _, s in peer.samples("state") if stamp_key(s.header.stamp) in sent_set]
    # The first wrench samples may reach the node before the first poses (other
    # topics, no ordering between them): no sample is formed yet for those.
    formed_at = next((i for i, s in enumerate(states) if abs(s.y_e - (EE_Z - SURFACE_Z)) < 1e-6), None)
    assert formed_at is not None, f"no ~/state of {len(states)} with a sent stamp has the fed grasp height"
    figures.update(states_of_sent_samples=len(states), states_before_poses=formed_at)
    assert len(states) - formed_at >= 10, f"only {len(states) - formed_at} ~/state samples formed from our inputs"
    for s in states:
        assert s.header.frame_id == "table_tag", s
        assert s.mode == T.MODE_IDLE and s.fault == "" and not s.in_contact, s
        assert finite(s), s
    for s in states[formed_at:]:
        assert abs(s.y_e - (EE_Z - SURFACE_Z)) < 1e-6 and abs(s.x_e) < 1e-6 and abs(s.theta_e) < 1e-6, s
        assert s.f_e == 0.0 and s.tau_e == 0.0, s
        assert s.k_s == pytest.approx(0.17) and not s.initialised and s.update, s
        cov = s.covariance
        assert all(cov[4 * i + i] > 0 for i in range(4)), cov
        assert all(cov[4 * i + j] == cov[4 * j + i] for i in range(4) for j in range(4)), cov
    return figures


def scenario_action(peer):
    """The action through its DDS services and topics, from plain Cyclone only."""
    figures = {"match_s": round(peer.wait_matched(), 2)}
    peer.feeding.set()
    # Inputs are in: the state carries our stamps and the fed grasp height.
    wait_for(lambda: any(stamp_key(s.header.stamp) in peer.sent_set and abs(s.y_e - 0.15) < 1e-6
                         for _, s in peer.samples("state")), MSG_TIMEOUT, "~/state formed from the fed inputs")

    def goal_request(gid, **fields):
        return T.ManipulateSendGoalRequest(goal_id=T.UUID(uuid=list(gid)),
                                           goal=T.ManipulateGoal(**{**APPROACH_GOAL, **fields}))

    # Out of contact and no approach asked: refused, with accepted=false in the reply.
    r = peer.call("send_goal", goal_request(uuid.uuid4().bytes, approach=False))
    assert r.accepted is False, r
    # An approach: accepted.
    gid = uuid.uuid4().bytes
    t_sent = time.monotonic()
    r = peer.call("send_goal", goal_request(gid))
    assert r.accepted is True, r
    assert abs(r.stamp.sec + r.stamp.nanosec * 1e-9 - time.time()) < 30, r.stamp
    figures["goal_reply_s"] = round(time.monotonic() - t_sent, 3)
    # As a ROS 2 client does: ask for the result at once (answered when the goal ends).
    n_results = len(peer.samples("get_result"))
    peer.services["get_result"].write(T.ManipulateGetResultRequest(goal_id=T.UUID(uuid=list(gid))))

    def ours_in_status(codes, since=0.0):
        for _, arr in peer.samples("status", since):
            for st in arr.status_list:
                if bytes(st.goal_info.goal_id.uuid) == gid and st.status in codes:
                    return st
        return None

    wait_for(lambda: ours_in_status({T.STATUS_ACCEPTED, T.STATUS_EXECUTING}), MSG_TIMEOUT,
             "our goal accepted/executing on the status topic")
    # It runs: the arm moves down the surface normal, on twists that echo our wrench stamps.
    moving = wait_for(lambda: next((s for _, s in peer.echoed(t_sent) if not is_zero(s)), None), MSG_TIMEOUT,
                      "a non-zero twist echoing a sent wrench")
    assert moving.twist.linear.z < 0, moving
    # Feedback: our goal id, the approach mode, the targets we sent, field by field.
    fb = wait_for(lambda: (lambda f: f if len(f) >= 10 else None)(
        [m for _, m in peer.samples("feedback") if bytes(m.goal_id.uuid) == gid]), MSG_TIMEOUT, "10 feedback messages")
    figures["feedback_of_goal"] = len(fb)
    st = fb[-1].feedback.state
    assert st.mode == T.MODE_APPROACH, st
    assert (st.x_d, st.theta_d, st.f_d) == (APPROACH_GOAL["x_d"], APPROACH_GOAL["theta_d"], APPROACH_GOAL["f_d"]), st
    assert st.header.frame_id == "table_tag" and finite(st) and st.fault == "", st
    assert st.command[1] < 0, st.command  # ye_dot: down the normal
    # Cancel from Cyclone: accepted for our goal, then a zero twist, CANCELED.
    t_cancel = time.monotonic()
    c = peer.call("cancel_goal", T.CancelGoalRequest(goal_info=T.GoalInfo(goal_id=T.UUID(uuid=list(gid)))))
    assert c.return_code == 0 and [bytes(g.goal_id.uuid) for g in c.goals_canceling] == [gid], c
    wait_for(lambda: any(is_zero(s) for _, s in peer.echoed(t_cancel)), MSG_TIMEOUT, "a zero twist after the cancel")
    res = wait_for(lambda: (lambda r: r[n_results][1] if len(r) > n_results else None)(peer.samples("get_result")),
                   MSG_TIMEOUT, "the get_result reply")
    assert res.status == T.STATUS_CANCELED and res.result.success is False, res
    assert res.result.final_state.header.frame_id == "table_tag" and finite(res.result.final_state), res
    wait_for(lambda: ours_in_status({T.STATUS_CANCELED}), MSG_TIMEOUT, "CANCELED on the status topic")
    figures["status_messages"] = len(peer.samples("status"))
    return figures


SCENARIOS = {"topics": scenario_topics, "action": scenario_action}


def run_scenario(name, binary, domain, node_env):
    """Start the node and a Cyclone peer (CYCLONEDDS_URI as in os.environ), run, stop both."""
    t0 = time.monotonic()
    node = start_node(binary, ["-r", f"__ns:={NS}"], [f"{k}:={v}" for k, v in NODE_PARAMS.items()],
                      env=dict(node_env, ROS_DOMAIN_ID=str(domain)))
    peer = None
    try:
        peer = CyclonePeer(domain)
        figures = SCENARIOS[name](peer)
        figures["scenario_s"] = round(time.monotonic() - t0, 1)
        return figures, node
    except BaseException:
        print(f"--- node output (domain {domain}) ---\n{node.output()[-6000:]}", file=sys.stderr)
        raise
    finally:
        if peer:
            peer.close()
        node.stop(timeout=10)


def node_env_default():
    """The environment of a user who configured no discovery at all."""
    env = dict(os.environ)
    for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_LOCALHOST_ONLY", "ROS_STATIC_PEERS", "CYCLONEDDS_URI"):
        env.pop(k, None)
    return env


# --- pytest ----------------------------------------------------------------------------------

@pytest.fixture
def domain():
    with reserved_domain() as d:
        yield d


def netns_available():
    if os.geteuid() != 0 or not shutil.which("unshare") or not shutil.which("ip"):
        return "needs root, unshare and ip"
    p = subprocess.run(["unshare", "--net", "sh", "-c", NETNS_SETUP], capture_output=True, text=True, timeout=30)
    if p.returncode != 0:
        return f"unshare --net failed: {p.stderr.strip()}"
    return None


@pytest.mark.parametrize("scenario", ["topics", "action"])
@pytest.mark.parametrize("discovery", ["loopback", "default_network"])
def test_cyclone_peer(discovery, scenario, domain, monkeypatch, request, skip_or_fail):
    if CYCLONE_ERROR:
        skip_or_fail(f"the cyclonedds package is not importable with {sys.executable} ({CYCLONE_ERROR}); "
                     "run scripts/setup_venv.sh")
    binary = request.getfixturevalue("node_binary")
    if discovery == "loopback":
        monkeypatch.setenv("CYCLONEDDS_URI", LOOPBACK_XML)
        env = dict(node_env_default(), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        figures, node = run_scenario(scenario, binary, domain, env)
        assert "loopback only" in node.output(), node.output()[-3000:]
    else:
        why = netns_available()
        if why:
            skip_or_fail(f"default-network case runs in a private network namespace: {why}")
        # The child: this file as a script, in a new network namespace, with no
        # discovery settings (neither ROS_* nor CYCLONEDDS_URI).
        script = (f"{NETNS_SETUP} && exec \"$0\" \"$@\"")
        cmd = ["unshare", "--net", "sh", "-c", script, sys.executable, str(Path(__file__).resolve()),
               "--scenario", scenario, "--binary", binary, "--domain", str(domain)]
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=node_env_default())
        out = p.stdout + p.stderr
        assert p.returncode == 0, f"netns child failed (rc {p.returncode}):\n{out[-8000:]}"
        figures = json.loads(p.stdout.strip().splitlines()[-1])
    print(f"{discovery}/{scenario}: {figures}")


def main():
    """Entry of the network-namespace child: run one scenario, print its figures as JSON."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenario", choices=sorted(SCENARIOS), required=True)
    ap.add_argument("--binary", required=True)
    ap.add_argument("--domain", type=int, required=True)
    a = ap.parse_args()
    if CYCLONE_ERROR:
        print(f"cyclonedds not importable: {CYCLONE_ERROR}", file=sys.stderr)
        return 2
    try:
        figures, node = run_scenario(a.scenario, a.binary, a.domain, node_env_default())
    except BaseException:
        traceback.print_exc()
        return 1
    if "loopback only" in node.output():
        print("the node ran loopback-only in the default-network case", file=sys.stderr)
        return 1
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    sys.exit(main())
