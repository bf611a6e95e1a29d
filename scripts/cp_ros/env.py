"""The ROS environment of a run: a private ROS_DOMAIN_ID and DDS on loopback.

rcl and the rmw read both variables when a context is initialised, and the
node binary reads them at start: set them before either (``ros_env`` for a
child's environment, ``configure_environment`` for this process).  No rclpy
here.
"""

from __future__ import annotations

import os
import random
from typing import Dict, Mapping, Optional

# Private domain ids: clear of 0 (everybody's default) and well inside DDS's
# 0..232 (participant p of domain d listens on 7400 + 250 d + 10 + 2 p).
DOMAIN_RANGE = (100, 199)


def pick_domain_id() -> int:
    """A random domain id in DOMAIN_RANGE, unlikely to be shared with another run."""
    return random.SystemRandom().randint(*DOMAIN_RANGE)


def ros_env(domain: Optional[int] = None, base: Optional[Mapping[str, str]] = None,
            inherit_domain: bool = True) -> Dict[str, str]:
    """A copy of ``base`` (default: this process's environment) with
    ROS_DOMAIN_ID = ``domain``, else (``inherit_domain``) the one already in
    ``base``, else a random one, and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST."""
    env = dict(os.environ if base is None else base)
    if domain is None:
        inherited = env.get("ROS_DOMAIN_ID") if inherit_domain else None
        domain = int(inherited) if inherited else pick_domain_id()
    env["ROS_DOMAIN_ID"] = str(domain)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return env


def configure_environment(domain: Optional[int] = None, inherit_domain: bool = True) -> int:
    """Set ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST in this
    process (as ``ros_env``); returns the domain id."""
    env = ros_env(domain, inherit_domain=inherit_domain)
    for key in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE"):
        os.environ[key] = env[key]
    return int(env["ROS_DOMAIN_ID"])
