"""The twist's consumer on the robot side: the arm controller between the
node's command and the arm's motion, as a real one behaves (MoveIt Servo,
a ros2_control velocity controller, the PR2's Cartesian controller through
ros1_bridge): it acts on a command ``delay`` seconds after it arrived, and
takes a new one only at its own ``rate`` (holding the last between), both
in the mock's time. ``delay = 0`` and ``rate = 0``: every step's command at
once (the default). The Rust mock of the headless runs has the same model
(src/headless/mock.rs, ``Consumer``)."""

from __future__ import annotations

import collections
import math
from typing import Deque, Optional, Sequence, Tuple

Command = Tuple[Optional[Sequence[float]], str]


class Consumer:
    def __init__(self, delay: float = 0.0, rate: float = 0.0):
        if not (delay >= 0.0 and math.isfinite(delay)):
            raise ValueError(f"consumer delay must be >= 0, got {delay}")
        if not (rate >= 0.0 and math.isfinite(rate)):
            raise ValueError(f"consumer rate must be >= 0, got {rate}")
        self.delay = delay
        self.period = 1.0 / rate if rate > 0.0 else 0.0
        self._queue: Deque[Tuple[float, Command]] = collections.deque()
        self._current: Command = (None, "base")
        self._held: Command = (None, "base")
        self._next_tick: Optional[float] = None

    def take(self, now: float, command: Command) -> Command:
        """What the arm executes at ``now`` given the ``command`` in force now
        (``(None, frame)``: none, a zero twist)."""
        self._queue.append((now, command))
        # 1e-9: the step grid's rounding must not delay a command by a step.
        while self._queue and self._queue[0][0] <= now - self.delay + 1e-9:
            self._current = self._queue.popleft()[1]
        if self.period <= 0.0:
            return self._current
        if self._next_tick is None or now >= self._next_tick - 1e-9:
            self._held = self._current
            self._next_tick = (now if self._next_tick is None else self._next_tick) + self.period
        return self._held
