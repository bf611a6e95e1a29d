"""Fidelity of compliant_pivot_replay: a recording made here (mock PR2 and the
node in real time, scripts/record_mcap.py taking the node's three inputs, the
ground truth and the node's live ``~/state``), replayed, gives the node's
live states again, sample for sample.

The live node publishes ``~/state`` for every sample here
(``output.state_rate:=0.0``), so every wrench it processed has a live state
with that wrench's stamp; the replay writes one for every recorded wrench.
They are compared on matching stamps.

What can differ, and how the test removes it or bounds it:

* The pose each wrench is paired with.  The node takes the latest poses it
  has when it takes a wrench, which depends on arrival order; the replay
  takes the latest by log time (the recorder's DDS reception time).  The
  mock publishes a tick's wrench after its poses (``delay_wrench`` = half a
  tick puts the wrench of tick k after the poses of tick k+1, so both sides
  normally pair it with the same pose), and the tag jitter is off (the
  surface pose is the same in every message).  What remains is the node
  taking a wrench late, after a later end-effector pose came (a scheduling
  delay on a loaded machine): the arm moves micrometres a tick with no
  goal, so that bounds the difference in x_e / y_e / theta_e, and through the
  EKF in the estimates, far below the tolerances below.
* The start.  The recorder and the mock start first, the node a second
  later, so every wrench the node takes is recorded; the recording is cut
  to start at the node's first sample that ran the engine (its first live
  state that is not "no sample yet"), so that both run the engine from the
  same wrench (idle outputs before it do not change the engine).
* A sample one side lost (best effort).  Counted and bounded: at most 1 %.
* A stall of the mock (a loaded machine) longer than ``timeouts.wrench``:
  both sides raise the stale-wrench fault on their own clocks and the burst
  of messages after it arrives in an order each side sees differently.
  Samples from the gap to 0.5 s after it are counted, not compared.

With these, the numbers agree to floating-point tolerance on most samples
(bit for bit when the pairing is the same: the replay is the node's own
code); the test prints the share of bit-identical samples and the largest
difference of each field.
"""

import math
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cp_ros.process import Child, start_node

REPO = Path(__file__).resolve().parents[2]
MOCK = REPO / "scripts" / "mock_pr2_node.py"
RECORD = REPO / "scripts" / "record_mcap.py"
WRENCH, EE, TAG, GT = "/pr2/l_wrist_ft", "/pr2/l_gripper_tool_pose", "/pr2/table_tag_pose", "/pr2/ground_truth"
STATE = "/compliant_pivot/state"
NODE_ARGS = ["--params-file", str(REPO / "config" / "default.yaml"),
             "-r", f"~/wrench:={WRENCH}", "-r", f"~/ee_pose:={EE}",
             "-r", f"~/surface_pose:={TAG}", "-r", "~/cmd_twist:=/pr2/l_arm_twist"]
# In contact from the start (tip pressed into the surface: |f_ey| above init_force), no goal.
MOCK_ARGS = ["--seed", "7", "--initial-planar", "0.315,0.03,0.75",
             "--set", "node.delay_wrench=0.0005",
             "--set", "node.tag_jitter_position=0.0", "--set", "node.tag_jitter_angle=0.0"]
SECONDS = 5.0
# Enough samples to compare, whatever rate a loaded machine lets the real-time
# mock keep (512 Hz of its 1 kHz has been seen): a count, not a rate.
MIN_SAMPLES = 300

NUMERIC = ["x_c", "theta_c", "f_c", "k_s", "x_e", "y_e", "theta_e", "f_e", "tau_e", "nis",
           "x_d", "theta_d", "f_d"]
ARRAYS = {"covariance": 16, "innovation": 3, "error": 3, "command": 3}
FLAGS = ["in_contact", "saturated", "force_guard", "adapting", "initialised"]
# Absolute tolerances (SI): a few hundred ticks of the arm's drift; the
# covariance, NIS and innovation relative.
TOL = {"x_c": 1e-3, "theta_c": 1e-3, "f_c": 1e-2, "k_s": 1e-3, "x_e": 1e-4, "y_e": 1e-4, "theta_e": 1e-4,
       "f_e": 1e-3, "tau_e": 1e-4, "x_d": 0.0, "theta_d": 0.0, "f_d": 0.0}
REL = {"nis": 0.05, "covariance": 0.01, "innovation": 0.05}
STALL_GAP = 50_000_000  # ns: timeouts.wrench of config/default.yaml
STALL_AFTER = 500_000_000  # ns


@pytest.fixture(scope="module")
def replay_binary(node_binary):
    """The replay binary beside the node binary (built with cargo unless $COMPLIANT_PIVOT_BIN is set)."""
    path = Path(node_binary).with_name("compliant_pivot_replay")
    if not os.environ.get("COMPLIANT_PIVOT_BIN"):
        subprocess.run(["cargo", "build", "--quiet", "--bin", "compliant_pivot_replay"], cwd=REPO, check=True)
    if not path.is_file():
        pytest.fail(f"no replay binary {path}", pytrace=False)
    return path


def read(path, topics):
    """{topic: [(log_time, message)]} decoded with the schemas in the file."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    out = {t: [] for t in topics}
    with open(path, "rb") as f:
        for _, ch, msg, m in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            if ch.topic in out:
                out[ch.topic].append((msg.log_time, m))
    return out


def stamp(m):
    return m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec


def cut(src, dst, first_wrench_stamp):
    """A copy of ``src`` without the wrenches stamped before ``first_wrench_stamp``
    and without the node's live states (the replay's input)."""
    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer
    from mcap_ros2.decoder import DecoderFactory
    with open(src, "rb") as f, open(dst, "wb") as g:
        w = Writer(g, compression=CompressionType.NONE)
        w.start(profile="ros2", library="test_replay")
        schemas, channels = {}, {}
        for schema, ch, msg, m in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                log_time_order=False):
            if ch.topic == STATE or (ch.topic == WRENCH and stamp(m) < first_wrench_stamp):
                continue
            if schema.id not in schemas:
                schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
            if ch.id not in channels:
                channels[ch.id] = w.register_channel(ch.topic, ch.message_encoding, schemas[schema.id])
            w.add_message(channels[ch.id], msg.log_time, msg.data, msg.publish_time, msg.sequence)
        w.finish()


def values(m):
    """The numbers of a ContactState (message or CSV row), by field name."""
    if isinstance(m, dict):
        v = {k: float(m[k]) for k in NUMERIC}
        for a, n in ARRAYS.items():
            for i in range(n):
                v[f"{a}{i}"] = float(m[f"cov{i}" if a == "covariance" else f"{a}{i}"])
        v.update({k: float(m[k]) for k in FLAGS + ["mode"]})
        return v
    v = {k: float(getattr(m, k)) for k in NUMERIC}
    for a, n in ARRAYS.items():
        for i, x in enumerate(getattr(m, a)):
            v[f"{a}{i}"] = float(x)
    v.update({k: float(getattr(m, k)) for k in FLAGS + ["mode"]})
    return v


def tolerance(key, live):
    base = key.rstrip("0123456789")
    if base in REL:
        return REL[base] * abs(live) + 1e-9
    if base in TOL:
        return TOL[base]
    return 0.0  # mode, flags, command: exact


def test_replay_reproduces_the_live_states(node_binary, replay_binary, tmp_path):
    import csv
    rec, replay_in, out_csv, out_mcap = (tmp_path / n for n in ("rec.mcap", "in.mcap", "out.csv", "out.mcap"))
    # The recorder first, then the mock, then the node: every wrench the node takes is recorded.
    recorder = Child([sys.executable, str(RECORD), str(rec),
                      "--topic", f"{STATE}:compliant_pivot_msgs/msg/ContactState"])
    mock = node = None
    try:
        assert recorder.wait_output("record_mcap: recording", 30), recorder.output()
        mock = Child([sys.executable, str(MOCK), *MOCK_ARGS, "--duration", f"{SECONDS + 3:g}"])
        assert mock.wait_output("mock PR2 up", 30), mock.output()
        time.sleep(1.0)
        node = start_node(node_binary, NODE_ARGS, ["output.state_rate:=0.0"])
        assert mock.wait(SECONDS + 30) == 0, mock.output()
        time.sleep(0.5)
    finally:
        for p in (node, recorder, mock):
            if p is not None:
                p.stop()
    print(recorder.output()[-600:])
    print(mock.output()[-400:])

    got = read(rec, [WRENCH, STATE, GT])
    wrench_stamps = {stamp(m) for _, m in got[WRENCH]}
    assert len(wrench_stamps) >= MIN_SAMPLES, f"only {len(wrench_stamps)} wrenches recorded"
    # Live states of wrench samples (not the idle heartbeat), by stamp.
    live = {stamp(m): m for _, m in got[STATE] if stamp(m) in wrench_stamps}
    stepped = sorted(stamp(m) for _, m in got[STATE] if m.update != "no sample yet")
    assert stepped, "the live node never ran the engine"
    first = stepped[0]
    assert first in wrench_stamps, "the node's first sample is not in the recording"
    cut(rec, replay_in, first)

    r = subprocess.run([str(replay_binary), str(replay_in), "--csv", str(out_csv), "--out", str(out_mcap),
                        "--ros-args", *NODE_ARGS], capture_output=True, text=True, timeout=120)
    print(r.stderr)
    assert r.returncode == 0, r.stderr
    replayed = {int(row["sec"]) * 1_000_000_000 + int(row["nanosec"]): row
                for row in csv.DictReader(open(out_csv))}
    # The MCAP output carries the same states (schemas readable by mcap_ros2).
    out_states = read(out_mcap, [STATE])[STATE]
    assert len(out_states) == len(replayed)

    compared = [s for s in sorted(live) if s >= first]
    missing = [s for s in compared if s not in replayed]
    extra = [s for s in replayed if s in wrench_stamps and s not in live and s >= first]
    common = [s for s in compared if s in replayed]
    print(f"live wrench-sample states from the first engine step: {len(compared)}; replayed {len(replayed)}; "
          f"common {len(common)}; live only {len(missing)} (wrenches the recorder lost); "
          f"replay only {len(extra)} (live states the recorder lost, or wrenches the node lost)")
    assert len(extra) <= 0.01 * len(compared) + 2, f"{len(extra)} replayed samples have no live state"
    assert len(missing) <= 0.01 * len(compared) + 2, f"{len(missing)} live samples have no replayed state"
    assert len(common) >= MIN_SAMPLES, f"{len(common)} samples compared"

    # A stall of the mock longer than timeouts.wrench: both sides fault on
    # their own clocks (the node's 10 ms timer, the replay's message times)
    # and the burst after it arrives in an order each side sees differently.
    ordered = sorted(wrench_stamps)
    stalls = [(a, b) for a, b in zip(ordered, ordered[1:]) if b - a > STALL_GAP]
    in_stall = [s for s in common if any(a <= s <= b + STALL_AFTER for a, b in stalls)]
    skip = set(in_stall)
    print(f"mock stalls over {STALL_GAP / 1e6:g} ms: {len(stalls)} (longest "
          f"{max((b - a for a, b in stalls), default=0) / 1e6:.0f} ms); samples within "
          f"{STALL_AFTER / 1e9:g} s after one, not compared: {len(in_stall)}")
    common = [s for s in common if s not in skip]
    assert len(common) > 0.5 * len(compared), "the machine stalled the mock too often to compare"
    exact = 0
    worst = {}
    bad = []
    for s in common:
        lv, rv = values(live[s]), values(replayed[s])
        if lv == rv:
            exact += 1
        for k, x in lv.items():
            d = abs(rv[k] - x)
            if not (math.isfinite(d) or (math.isnan(x) and math.isnan(rv[k]))):
                d = math.inf
            if d > worst.get(k, (0.0, None))[0]:
                worst[k] = (d, s)
            if d > tolerance(k, x) and len(bad) < 10:
                bad.append((s, k, x, rv[k]))
    initialised = sum(1 for s in common if live[s].initialised)
    print(f"bit-identical samples: {exact} of {len(common)} ({100.0 * exact / len(common):.1f} %); "
          f"EKF initialised in {initialised}")
    print("largest differences: " + ", ".join(f"{k} {d:.3g}" for k, (d, _) in sorted(worst.items()) if d > 0))
    assert initialised > 0.2 * len(common), "the EKF hardly ran: the test does not test much"
    assert not bad, "replayed states differ beyond tolerance (stamp, field, live, replay): " + repr(bad)
