"""Waits with a deadline (no rclpy here: also for peers that are not rclpy)."""

from __future__ import annotations

import time
from typing import Any, Callable


class WaitTimeout(AssertionError):
    """A wait ran past its deadline (an AssertionError: a test reports it as a failure)."""


def wait_for(predicate: Callable[[], Any], timeout: float, what: str, step: float = 0.01):
    """Poll ``predicate`` until it returns something true, and return that;
    WaitTimeout naming ``what`` after ``timeout`` seconds.  For futures and
    messages served by another thread (a Peer that spins in its own)."""
    deadline = time.monotonic() + timeout
    while True:
        r = predicate()
        if r:
            return r
        if time.monotonic() >= deadline:
            raise WaitTimeout(f"timed out after {timeout} s waiting for {what}")
        time.sleep(step)
