#!/usr/bin/env python3
"""Round-trip latency wrench-in -> twist-out: the compliant_pivot node against a
bare ros2-client relay (examples/relay.rs), in one run.

    .venv/bin/python scripts/bench_latency.py [--seconds 20] [--rate 1000] [--repeat 3] [--no-build]

For each target (relay, then node) it starts the target (release build), an
rclpy subscriber process and an rclpy publisher process (separate processes:
a subscriber sharing the publisher's interpreter lock sees a fraction of the
samples), on a private ROS_DOMAIN_ID on loopback. The publisher sends
WrenchStamped at --rate Hz, each stamped with its wall-clock send time, and
end-effector and surface poses at 100 Hz (so every sample of the node runs
the whole engine; the relay takes them and drops them); the target publishes a TwistStamped carrying the same stamp;
the subscriber records receive time - stamp. After a 2 s warm-up, --seconds of
samples are measured: p50, p99, max latency, lost samples (sent in the window,
never echoed), other twists (stamps that echo no sent wrench: the node's zero
twists while the wrench was stale, i.e. a publisher pause over timeouts.wrench),
the rate actually sent, and the target's CPU (utime+stime
from /proc over the window) and RSS (VmRSS at the end, VmHWM).
Prints a Markdown table.
"""

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from cp_ros.env import ros_env
from cp_ros.process import REPO, Child, node_argv

WARMUP = 2.0


def role_sub(args):
    """Record (stamp_ns, receive_ns) of every twist; dump them at SIGTERM."""
    from geometry_msgs.msg import TwistStamped
    from cp_ros.messages import stamp_ns
    from cp_ros.peer import Peer, matched, reliable_qos

    peer = Peer("bench_sub", spin=False)
    got = []

    def cb(msg):
        now = time.time_ns()
        got.append((stamp_ns(msg), now))

    sub = peer.node.create_subscription(TwistStamped, args.twist, cb, reliable_qos(1000))
    stop = []
    signal.signal(signal.SIGTERM, lambda *a: stop.append(1))
    ready = False
    while not stop:
        peer.spin_once(0.05)
        if not ready and matched(sub):
            print("ready", flush=True)
            ready = True
    with open(args.out, "w") as f:
        json.dump(got, f)
    peer.close()


def role_pub(args):
    """Publish the wrench at the rate, stamped with the send time; print the window."""
    from geometry_msgs.msg import PoseStamped, WrenchStamped
    from cp_ros.peer import Peer, WaitTimeout, sensor_qos

    peer = Peer("bench_pub", spin=False)
    node = peer.node
    pub_w = node.create_publisher(WrenchStamped, args.wrench, sensor_qos())
    pub_e = pub_s = None
    if args.poses:
        pub_e = node.create_publisher(PoseStamped, args.poses + "/ee_pose", sensor_qos())
        pub_s = node.create_publisher(PoseStamped, args.poses + "/surface_pose", sensor_qos())
    try:
        peer.wait_matched(*[p for p in (pub_w, pub_e, pub_s) if p is not None], timeout=20.0,
                          what="the target's subscriptions")
    except WaitTimeout as e:
        print(json.dumps({"error": str(e)}), flush=True)
        peer.close()
        return
    print("go", flush=True)
    w = WrenchStamped()
    w.header.frame_id = "l_force_torque_link"
    e, s = PoseStamped(), PoseStamped()
    for p, z in ((e, 0.9), (s, 0.75)):
        p.header.frame_id = "base_link"
        p.pose.position.x, p.pose.position.z = 0.6, z
        p.pose.orientation.w = 1.0
    period = 1.0 / args.rate
    every = max(1, int(round(args.rate / 100)))
    t0 = time.monotonic()
    start_ns = end_ns = None
    sent = 0
    stamps = []
    i = 0
    t_next = t0
    while True:
        now_m = time.monotonic()
        if now_m - t0 > WARMUP + args.seconds + 0.5:
            break
        in_window = WARMUP <= now_m - t0 < WARMUP + args.seconds
        if pub_e and i % every == 0:
            stamp = divmod(time.time_ns(), 1_000_000_000)
            for p in (e, s):
                p.header.stamp.sec, p.header.stamp.nanosec = stamp
            pub_e.publish(e)
            pub_s.publish(s)
        ns = time.time_ns()
        w.header.stamp.sec, w.header.stamp.nanosec = divmod(ns, 1_000_000_000)
        if in_window:
            start_ns = ns if start_ns is None else start_ns
            end_ns = ns
            sent += 1
            stamps.append(ns)
        pub_w.publish(w)
        i += 1
        t_next += period
        d = t_next - time.monotonic()
        if d > 0:
            time.sleep(d)
        elif d < -0.05:
            t_next = time.monotonic()
    with open(args.out, "w") as f:
        json.dump(stamps, f)
    print(json.dumps({"start_ns": start_ns, "end_ns": end_ns, "sent": sent,
                      "rate": sent / args.seconds}), flush=True)
    peer.close()


def proc_cpu_ticks(pid):
    """utime + stime of a process and all its threads, in clock ticks."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return int(fields[11]) + int(fields[12])


def proc_mem(pid):
    out = {}
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            k, _, v = line.partition(":")
            if k in ("VmRSS", "VmHWM"):
                out[k] = int(v.split()[0])  # kB
    return out


def percentile(sorted_vals, q):
    if not sorted_vals:
        return float("nan")
    k = min(len(sorted_vals) - 1, max(0, int(round(q / 100.0 * (len(sorted_vals) - 1)))))
    return sorted_vals[k]


def run_target(name, cmd, wrench, twist, poses, args, env):
    me = [sys.executable, str(Path(__file__).resolve())]
    with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as f:
        out = f.name
    with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as f:
        sent_out = f.name
    target = Child(cmd, env=env)
    sub = subprocess.Popen(me + ["--role", "sub", "--twist", twist, "--out", out], env=env,
                           stdout=subprocess.PIPE, text=True)
    try:
        line = sub.stdout.readline().strip()
        if line != "ready":
            raise RuntimeError(f"{name}: subscriber did not match the target's twist publisher")
        pub = subprocess.Popen(me + ["--role", "pub", "--wrench", wrench, "--out", sent_out, "--seconds", str(args.seconds),
                                     "--rate", str(args.rate)] + (["--poses", poses] if poses else []),
                               env=env, stdout=subprocess.PIPE, text=True)
        # CPU over the measured window: sample at its start and end.
        go = pub.stdout.readline().strip()
        if go != "go":
            raise RuntimeError(f"{name}: publisher: {go}")
        time.sleep(WARMUP)
        c0, w0 = proc_cpu_ticks(target.pid), time.monotonic()
        time.sleep(args.seconds)
        c1, w1 = proc_cpu_ticks(target.pid), time.monotonic()
        mem = proc_mem(target.pid)
        window = json.loads(pub.stdout.readline() or "{}")
        pub.wait(timeout=30)
        if "error" in window or not window:
            raise RuntimeError(f"{name}: publisher: {window}")
        time.sleep(0.5)
    finally:
        sub.send_signal(signal.SIGTERM)
        sub.wait(timeout=30)
        target.stop(timeout=10)
    with open(out) as f:
        got = json.load(f)
    with open(sent_out) as f:
        sent = set(json.load(f))
    os.unlink(out)
    os.unlink(sent_out)
    lo, hi = window["start_ns"], window["end_ns"]
    seen = {}
    extra = 0  # twists in the window not echoing a sent wrench (e.g. zero twists of a stale-wrench fault)
    for stamp, recv in got:
        if stamp in sent:
            seen.setdefault(stamp, (recv - stamp) / 1000.0)  # us
        elif lo <= stamp <= hi:
            extra += 1
    lat = sorted(seen.values())
    tck = os.sysconf("SC_CLK_TCK")
    return {
        "target": name,
        "sent": window["sent"],
        "rate": window["rate"],
        "received": len(lat),
        "lost": len(sent) - len(lat),
        "extra": extra,
        "p50": percentile(lat, 50),
        "p99": percentile(lat, 99),
        "max": lat[-1] if lat else float("nan"),
        "cpu": 100.0 * (c1 - c0) / tck / (w1 - w0),
        "rss_mb": mem.get("VmRSS", 0) / 1024.0,
        "hwm_mb": mem.get("VmHWM", 0) / 1024.0,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--role", choices=["sub", "pub"])
    ap.add_argument("--twist")
    ap.add_argument("--wrench")
    ap.add_argument("--poses")
    ap.add_argument("--out")
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--repeat", type=int, default=3,
                    help="alternate relay and node this many times; the table shows medians (default %(default)s)")
    ap.add_argument("--no-build", action="store_true", help="use the existing release binaries")
    args = ap.parse_args()
    if args.role == "sub":
        return role_sub(args)
    if args.role == "pub":
        return role_pub(args)

    if not args.no_build:
        subprocess.run(["cargo", "build", "--release", "--quiet", "--bin", "compliant_pivot", "--example", "relay"],
                       cwd=REPO, check=True)
    rel = REPO / "target" / "release"
    env = dict(ros_env(inherit_domain=False), RUST_LOG="warn")
    # The relay takes the node's pose traffic too, and drops it (examples/relay.rs), as in load_gen.
    relay = ("bare ros2-client relay",
             [str(rel / "examples" / "relay"), "/relay/wrench", "/relay/cmd_twist", "10",
              "/relay/ee_pose", "/relay/surface_pose"],
             "/relay/wrench", "/relay/cmd_twist", "/relay")
    node = ("compliant_pivot node", node_argv(rel / "compliant_pivot", ["-r", "__ns:=/bench"]),
            "/bench/compliant_pivot/wrench", "/bench/compliant_pivot/cmd_twist", "/bench/compliant_pivot")
    runs = []
    for k in range(args.repeat):
        for t in (relay, node) if k % 2 == 0 else (node, relay):
            r = run_target(*t, args, env)
            r["run"] = k + 1
            runs.append(r)
            print(f"run {k + 1}: {r['target']}: p50 {r['p50']:.0f} us, p99 {r['p99']:.0f} us, lost {r['lost']}, "
                  f"CPU {r['cpu']:.1f} %", file=sys.stderr, flush=True)
    results = []
    for name in (relay[0], node[0]):
        rs = [r for r in runs if r["target"] == name]
        med = {k: statistics.median(r[k] for r in rs) for k in ("p50", "p99", "max", "cpu", "rss_mb", "hwm_mb", "rate")}
        results.append(dict(med, target=name, sent=sum(r["sent"] for r in rs), lost=sum(r["lost"] for r in rs),
                            extra=sum(r["extra"] for r in rs)))
    cpu = os.cpu_count()
    model = ""
    try:
        with open("/proc/cpuinfo") as f:
            model = next((l.split(":", 1)[1].strip() for l in f if l.startswith("model name")), "")
    except OSError:
        pass
    print(f"\nRound trip wrench -> twist, rclpy peer at {args.rate:.0f} Hz, {args.repeat} x {args.seconds:.0f} s "
          f"measured per target (after {WARMUP:.0f} s warm-up each, relay and node alternated; medians of the "
          f"runs, sums of sent/lost); {time.strftime('%Y-%m-%d')}, {cpu} CPUs, {model}\n")
    print("| target | sent (median rate) | lost | other twists | p50 [us] | p99 [us] | max [us] | CPU [% of a core] | RSS [MB] (peak) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in results:
        print(f"| {r['target']} | {r['sent']} ({r['rate']:.0f} Hz) | {r['lost']} | {r['extra']} | {r['p50']:.0f} "
              f"| {r['p99']:.0f} | {r['max']:.0f} | {r['cpu']:.1f} | {r['rss_mb']:.1f} ({r['hwm_mb']:.1f}) |")
    print("\nPer run:\n")
    print("| run | target | p50 [us] | p99 [us] | max [us] | lost | CPU [%] |")
    print("|---|---|---|---|---|---|---|")
    for r in runs:
        print(f"| {r['run']} | {r['target']} | {r['p50']:.0f} | {r['p99']:.0f} | {r['max']:.0f} | {r['lost']} "
              f"| {r['cpu']:.1f} |")
    a, b = results
    print(f"\nnode - relay: p50 {b['p50'] - a['p50']:+.0f} us, p99 {b['p99'] - a['p99']:+.0f} us; "
          f"CPU node/relay {b['cpu'] / a['cpu'] if a['cpu'] else float('nan'):.2f}x")


if __name__ == "__main__":
    sys.exit(main())
