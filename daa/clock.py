"""Time for the application: the wall clock or as fast as it computes, and rate limits.

Both clocks count run seconds from the run's start (scenario time in simulation).
"""

from __future__ import annotations

import math
import time


class WallClock:
    """Run time follows the wall clock; :meth:`wait_until` sleeps."""

    fast = False

    def __init__(self) -> None:
        self.t0 = time.monotonic()

    def now(self) -> float:
        return time.monotonic() - self.t0

    def restart(self) -> None:
        self.t0 = time.monotonic()

    def wait_until(self, t: float, stop) -> None:
        """Sleep until run time ``t`` or until ``stop`` (a threading.Event) is set."""
        dt = t - self.now()
        if dt > 0:
            stop.wait(dt)


class FastClock:
    """Run time jumps to whatever is due next: as fast as it computes."""

    fast = True

    def __init__(self) -> None:
        self.t = 0.0

    def now(self) -> float:
        return self.t

    def restart(self) -> None:
        self.t = 0.0

    def wait_until(self, t: float, stop) -> None:
        self.t = max(self.t, t)


class Every:
    """Decimation to a rate: ``due(t)`` is True at the first instant and then at the first
    instant at least ``1 / rate_hz`` after the last True (the application and the replay
    share it, so replay publishes at the same instants)."""

    def __init__(self, rate_hz: float) -> None:
        self.period = 1.0 / rate_hz
        self.next_t = -math.inf

    def due(self, t: float) -> bool:
        if t + 1e-9 < self.next_t:
            return False
        self.next_t = t + self.period
        return True
