"""The mock PR2 node's command line (scripts/mock_pr2_node.py): its
arguments into the merged configuration (config.py) and parameters, and the
line and rate check printed at exit.  No rclpy here."""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
from typing import List

from .config import DEFAULT_CONFIG, ConfigError, load_config, physics_params
from .node_params import NodeParams

__all__ = ["build_arg_parser", "parse_args", "summary", "check_rates"]



def _floats(text: str, counts, what: str) -> List[float]:
    try:
        vals = [float(v) for v in text.replace(" ", "").split(",") if v != ""]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{what}: expected comma-separated numbers, got {text!r}")
    if len(vals) not in counts or not all(math.isfinite(v) for v in vals):
        raise argparse.ArgumentTypeError(f"{what}: expected {' or '.join(map(str, counts))} finite numbers")
    return vals


def build_arg_parser(description: str = "") -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="mock_pr2_node.py", description=description,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="Everything after --ros-args goes to ROS (remaps, __ns, __node).")
    ap.add_argument("--config", type=Path, default=DEFAULT_CONFIG, help="YAML file (default: %(default)s)")
    ap.add_argument("--profile", default=None, help="profile of the config file (default: its `profile:`)")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                    help="override a parameter: physics.friction_mu=0.1, node.loop_rate=500 (repeatable)")
    ap.add_argument("--initial-planar", type=lambda s: _floats(s, (3,), "--initial-planar"),
                    metavar="XE,YE,THETA_E", help="start: grasp point in the surface frame and ee angle")
    ap.add_argument("--initial-ee", type=lambda s: _floats(s, (3, 7), "--initial-ee"),
                    metavar="X,Y,Z[,QX,QY,QZ,QW]", help="start: ee pose in the base frame")
    ap.add_argument("--duration", type=float, default=None, help="exit (status 0) after this many seconds")
    ap.add_argument("--seed", type=int, default=None, help="seed of all random draws (noise, jitter, faults)")
    ap.add_argument("--stop-wrench-after", type=float, default=None, metavar="S",
                    help="fault: stop publishing the wrench after S seconds")
    ap.add_argument("--lockstep", action="store_true",
                    help="simulated time: publish /clock, step 1/loop_rate of sim time per step and wait for "
                         "the twist stamped with the step's wrench stamp (node.lockstep_timeout wall bound)")
    ap.add_argument("--step-timeout", type=float, default=None, metavar="S",
                    help="lock-step: wall-clock bound of the wait for a step's twist (node.lockstep_timeout)")
    ap.add_argument("--gate", action="store_true",
                    help="lock-step: step only up to the sim time last received on node.gate_topic "
                         "(rosgraph_msgs/Clock); announce each pause on node.paused_topic")
    ap.add_argument("--check-rates", action="store_true",
                    help="real-time diagnostic: on exit, check the achieved loop, wrench, pose and tag rates "
                         "against the configured ones (exit status 1 when off by more than 10%%, 25%% for the tag)")
    ap.add_argument("--print-config", action="store_true", help="print the merged configuration and exit")
    return ap


def parse_args(argv: List[str], description: str = ""):
    if "--ros-args" in argv:
        i = argv.index("--ros-args")
        own, ros = argv[:i], argv[i:]
    else:
        own, ros = argv, []
    args = build_arg_parser(description).parse_args(own)
    overrides = list(args.sets)
    if args.initial_planar is not None:
        overrides.append(f"physics.initial_planar={args.initial_planar}")
    if args.initial_ee is not None:
        overrides.append(f"physics.initial_ee_position={args.initial_ee[:3]}")
        if len(args.initial_ee) == 7:
            overrides.append(f"physics.initial_ee_quaternion={args.initial_ee[3:]}")
    if args.seed is not None:
        overrides.append(f"physics.seed={args.seed}")
    if args.stop_wrench_after is not None:
        overrides.append(f"node.stop_wrench_after={args.stop_wrench_after}")
    if args.lockstep:
        overrides.append("node.lockstep=true")
    if args.step_timeout is not None:
        overrides.append(f"node.lockstep_timeout={args.step_timeout}")
    if args.gate:
        overrides.append("node.gate=true")
    cfg = load_config(args.config, args.profile, overrides, node_fields=NodeParams.field_names())
    phys = physics_params(cfg)
    node = NodeParams.from_dict(cfg.get("node") or {})
    if args.duration is not None and not (args.duration > 0 and math.isfinite(args.duration)):
        raise ConfigError(f"--duration: must be > 0 (got {args.duration})")
    if node.gate and not node.lockstep:
        raise ConfigError("--gate (node.gate): needs --lockstep (node.lockstep)")
    if args.check_rates and node.lockstep:
        raise ConfigError("--check-rates: a real-time diagnostic, not with --lockstep")
    return args, ros, cfg, phys, node


def summary(stats: dict, P: NodeParams) -> str:
    """The line printed at exit: what was published and received, and (in
    real time) the achieved rates and the loop's period jitter."""
    if stats.get("lockstep"):
        return (f"mock_pr2: lock-step, {stats['sim_time']:.3f} s of sim time in {stats['elapsed']:.2f} s of wall "
            f"time ({stats['realtime_factor']:.3f}x real time, {stats['steps_per_s']:.0f} steps/s), "
            f"steps {stats['loop']}, wrench published {stats['wrench']}, ee poses {stats['pose']}, "
            f"tag poses {stats['tag']}, ground truth {stats['gt']}, dropped {stats['dropped']}, "
            f"commands received {stats['commands']}, step timeouts {stats['step_timeouts']}, "
            f"late twists {stats['late_twists']}, other twists {stats['other_twists']}")
    return (f"mock_pr2: {stats['elapsed']:.2f} s, loop {stats['loop_rate']:.1f} Hz "
            f"(target {P.loop_rate:g}), wrench published {stats['wrench']} = "
            f"{stats['wrench_rate']:.1f} Hz, ee poses {stats['pose']}, tag poses {stats['tag']}, "
            f"ground truth {stats['gt']}, dropped {stats['dropped']}, commands received {stats['commands']}; "
            f"period p50 {stats['period_p50'] * 1e3:.3f} ms p99 {stats['period_p99'] * 1e3:.3f} ms "
            f"max {stats['period_max'] * 1e3:.2f} ms, stalls {stats['overruns']}")


def check_rates(stats: dict, P: NodeParams) -> bool:
    """``--check-rates``: the achieved wall-clock rates against the
    configured ones (loop, wrench, ee pose within 10%, tag within 25%; the
    wrench and pose only when no fault drops or stops them).  Printed; True
    when all hold.  A diagnostic of the machine, not a test: on a loaded
    machine the Python loop falls behind."""
    el = stats["elapsed"]
    checks = [("loop", stats["loop"] / el, P.loop_rate, 0.10)]
    if P.drop_wrench == 0 and P.stop_wrench_after is None:
        checks.append(("wrench", stats["wrench"] / el, P.loop_rate, 0.10))
    if P.drop_ee_pose == 0:
        checks.append(("ee pose", stats["pose"] / el, P.pose_rate, 0.10))
    if P.drop_tag_pose == 0:
        checks.append(("tag pose", stats["tag"] / el, P.tag_rate, 0.25))
    ok = True
    for name, got, want, tol in checks:
        good = abs(got - want) <= tol * want
        ok &= good
        print(f"mock_pr2: check-rates: {name} {got:.1f} Hz (target {want:g} Hz +-{tol * 100:.0f}%): "
              f"{'ok' if good else 'OFF'}", flush=True)
    print(f"mock_pr2: check-rates: {'ok' if ok else 'FAILED'} (period p99 {stats['period_p99'] * 1e3:.3f} ms, "
          f"max {stats['period_max'] * 1e3:.2f} ms, stalls {stats['overruns']}; load average "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())})", flush=True)
    return ok
