"""The first parameter-service answer after the node appears in the graph
(docs/ros2.md, "The first parameter request is answered at once"):
    .venv/bin/python scripts/bench_param_latency.py [N] [set|get] [late|pre|fresh]
starts the debug node N times and prints, per run, the time from the node in
the graph to the service being ready and to the reply.
modes: late   - client created after the node is in the graph (same peer)
       pre    - client created before the node starts
       fresh  - a new participant (as `ros2 param set`), timed from the node in its own graph"""
import os, sys, time, statistics
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from cp_ros.env import reserved_domain
from rcl_interfaces.srv import GetParameters, SetParameters
from rcl_interfaces.msg import Parameter, ParameterValue, ParameterType

N = int(sys.argv[1]) if len(sys.argv) > 1 else 5
KIND = sys.argv[2] if len(sys.argv) > 2 else "set"
MODE = sys.argv[3] if len(sys.argv) > 3 else "late"
binary = os.environ.get("CP_BIN", os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "target", "debug", "compliant_pivot"))
rows = []

def client(peer):
    if KIND == "set":
        cli = peer.node.create_client(SetParameters, "/compliant_pivot/set_parameters")
        req = SetParameters.Request(parameters=[Parameter(name="approach.speed", value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=0.02))])
    else:
        cli = peer.node.create_client(GetParameters, "/compliant_pivot/get_parameters")
        req = GetParameters.Request(names=["approach.speed"])
    return cli, req

with reserved_domain() as dom:
    os.environ["ROS_DOMAIN_ID"] = str(dom)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    from cp_ros.peer import Peer
    from cp_ros.process import start_node
    for i in range(N):
        peer = Peer("measure_peer")
        other = None
        if MODE == "pre":
            cli, req = client(peer)
        node = start_node(binary)
        t_start = time.monotonic()
        try:
            while ("compliant_pivot", "/") not in peer.node.get_node_names_and_namespaces():
                time.sleep(0.002)
            t_graph = time.monotonic()
            if MODE == "late":
                cli, req = client(peer)
            elif MODE == "fresh":
                other = Peer("measure_fresh")
                cli, req = client(other)
                while ("compliant_pivot", "/") not in other.node.get_node_names_and_namespaces():
                    time.sleep(0.001)
                t_graph = time.monotonic()
            while not cli.service_is_ready():
                time.sleep(0.001)
                if time.monotonic() - t_graph > 20: raise SystemExit("no service")
            t_ready = time.monotonic()
            fut = cli.call_async(req)
            while not fut.done():
                time.sleep(0.001)
                if time.monotonic() - t_ready > 20: break
            t_reply = time.monotonic()
            rows.append((t_graph - t_start, t_ready - t_graph, t_reply - t_ready, t_reply - t_graph))

            print(f"run {i}: graph {rows[-1][0]:.3f}  ready +{rows[-1][1]*1e3:.0f} ms  reply +{rows[-1][2]*1e3:.0f} ms  total {rows[-1][3]*1e3:.0f} ms", flush=True)
        finally:
            node.stop()
            if other: other.close()
            peer.close()
tot = [r[3] for r in rows]
print(f"{KIND}/{MODE}: graph->reply median {statistics.median(tot)*1e3:.0f} ms, min {min(tot)*1e3:.0f}, max {max(tot)*1e3:.0f}")
