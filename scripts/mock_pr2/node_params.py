"""The mock PR2 node's own parameters (the ``node:`` section of
config/mock_pr2.yaml: rates, frames, topics, the faults it injects, lock-step
mode), validated.  The node is scripts/mock_pr2_node.py; the physics'
parameters are params.py.  No rclpy here."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, List, Mapping, Optional

from .config import ConfigError

__all__ = ["NodeParams"]


@dataclass
class NodeParams:
    """The node's parameters (``node:`` section of config/mock_pr2.yaml)."""
    loop_rate: float = 1000.0
    pose_rate: float = 1000.0
    tag_rate: float = 20.0
    tag_jitter_position: float = 0.001
    tag_jitter_angle: float = 0.002
    ee_pose_noise: float = 0.0
    ground_truth_every: int = 1
    cmd_timeout: float = 0.1
    consumer_delay: float = 0.0        # s from a twist's arrival to the arm acting on it (mock_pr2/consumer.py)
    consumer_rate: float = 0.0         # Hz at which the arm takes a new twist (held between); 0 = every step
    publish_tf: bool = True
    max_dt: float = 0.02
    status_period: float = 0.0
    base_frame: str = "base_link"
    ee_frame: str = "l_gripper_tool_frame"
    sensor_frame: str = "l_force_torque_link"
    tag_frame: str = "table_tag"
    wrench_topic: str = "/pr2/l_wrist_ft"
    ee_pose_topic: str = "/pr2/l_gripper_tool_pose"
    tag_pose_topic: str = "/pr2/table_tag_pose"
    ground_truth_topic: str = "/pr2/ground_truth"
    twist_topic: str = "/pr2/l_arm_twist"
    drop_wrench: float = 0.0
    drop_ee_pose: float = 0.0
    drop_tag_pose: float = 0.0
    delay_wrench: float = 0.0
    delay_ee_pose: float = 0.0
    delay_tag_pose: float = 0.0
    stop_wrench_after: Optional[float] = None
    nan_probability: float = 0.0
    # Lock-step (simulated time) mode: see "Lock-step mode" in the docstring.
    lockstep: bool = False
    lockstep_timeout: float = 1.0
    sim_start: float = 100.0
    lockstep_handshake: bool = True
    clock_topic: str = "/clock"
    gate_topic: str = "/pr2/sim/run_until"
    paused_topic: str = "/pr2/sim/paused"
    gate: bool = False

    @classmethod
    def field_names(cls) -> List[str]:
        return [f.name for f in dataclasses.fields(cls)]

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "NodeParams":
        unknown = sorted(set(d) - set(cls.field_names()))
        if unknown:
            raise ConfigError(f"unknown node parameter(s): {', '.join(unknown)}")
        p = cls(**dict(d))
        p.validate()
        return p

    def validate(self) -> None:
        def bad(key, why):
            raise ConfigError(f"node.{key}: {why} (got {getattr(self, key)!r})")

        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.type in ("float", "Optional[float]"):
                if v is None and f.type.startswith("Optional"):
                    continue
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                    bad(f.name, "must be a finite number")
                setattr(self, f.name, float(v))
            elif f.type == "int":
                if isinstance(v, bool) or not isinstance(v, int):
                    bad(f.name, "must be an integer")
            elif f.type == "bool":
                if not isinstance(v, bool):
                    bad(f.name, "must be true or false")
            elif f.type == "str":
                if not isinstance(v, str) or not v:
                    bad(f.name, "must be a non-empty string")
        for key in ("loop_rate", "pose_rate", "tag_rate", "cmd_timeout", "max_dt", "lockstep_timeout"):
            if getattr(self, key) <= 0:
                bad(key, "must be > 0")
        if self.pose_rate > self.loop_rate:
            bad("pose_rate", "must be <= loop_rate")
        if self.tag_rate > self.loop_rate:
            bad("tag_rate", "must be <= loop_rate")
        if self.ground_truth_every < 1:
            bad("ground_truth_every", "must be >= 1")
        for key in ("tag_jitter_position", "tag_jitter_angle", "ee_pose_noise", "status_period",
                    "delay_wrench", "delay_ee_pose", "delay_tag_pose", "consumer_delay", "consumer_rate"):
            if getattr(self, key) < 0:
                bad(key, "must be >= 0")
        for key in ("drop_wrench", "drop_ee_pose", "drop_tag_pose", "nan_probability"):
            if not 0.0 <= getattr(self, key) <= 1.0:
                bad(key, "must be a probability in [0, 1]")
        if self.stop_wrench_after is not None and self.stop_wrench_after < 0:
            bad("stop_wrench_after", "must be >= 0 or null")
        if self.sim_start < 0:
            bad("sim_start", "must be >= 0")
        if self.lockstep:
            if abs(1e9 / self.loop_rate - round(1e9 / self.loop_rate)) > 1e-6:
                bad("loop_rate", "lock-step needs a whole number of nanoseconds per step")
            for key in ("delay_wrench", "delay_ee_pose", "delay_tag_pose"):
                if getattr(self, key) > 0:
                    bad(key, "delays are not supported in lock-step mode")
