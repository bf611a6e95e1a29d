"""The ROS environment of a run: a private ROS_DOMAIN_ID and DDS on loopback.

rcl and the rmw read both variables when a context is initialised, and the
node binary reads them at start: set them before either (``ros_env`` for a
child's environment, ``configure_environment`` for this process).  No rclpy
here.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import random
import tempfile
from pathlib import Path
from typing import Dict, Iterator, Mapping, Optional

# Private domain ids: clear of 0 (everybody's default), and at most 101: the
# DDS ports of domain d are 7400 + 250 d and up, and above 101 they fall in
# Linux's ephemeral port range (32768-60999), where another socket can hold them.
DOMAIN_RANGE = (1, 101)
# Lock files of reserved_domain (shared with every run on this machine).
LOCK_DIR = Path(tempfile.gettempdir()) / "compliant_pivot_domains"


def pick_domain_id() -> int:
    """A random domain id in DOMAIN_RANGE, unlikely to be shared with another run."""
    return random.SystemRandom().randint(*DOMAIN_RANGE)


@contextlib.contextmanager
def reserved_domain() -> Iterator[int]:
    """A domain id in DOMAIN_RANGE that no other process holds through this
    function, for the duration of the block: an exclusive lock on
    LOCK_DIR/<id>.lock (released when the block ends or the process dies),
    tried in random order.  Parallel test runs on one machine then never
    share a domain."""
    LOCK_DIR.mkdir(exist_ok=True)
    ids = list(range(DOMAIN_RANGE[0], DOMAIN_RANGE[1] + 1))
    random.SystemRandom().shuffle(ids)
    for domain in ids:
        f = open(LOCK_DIR / f"{domain}.lock", "w")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        try:
            yield domain
        finally:
            f.close()
        return
    raise RuntimeError(f"no free ROS_DOMAIN_ID in {DOMAIN_RANGE[0]}..{DOMAIN_RANGE[1]} (locks in {LOCK_DIR})")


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
