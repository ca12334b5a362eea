"""Simulated time: the clock the vehicle runs on, real (optionally sped up) or driven by hand.

What the vehicle does — boot delays, telemetry rates, driving, reboots — happens in
*simulated* seconds read from a :class:`SimClock`: with :class:`RealClock` and ``speedup=20``
the 30 s of an EKF delay pass in 1.5 s of wall time, as under ArduPilot SITL's ``--speedup``.
The link is not sped up: the fault channels and (by default) the mission protocol's
re-request and cancel timers run on wall time (see :mod:`sitl.server`). :class:`ManualClock`
only moves when told to, for tests.
"""

from __future__ import annotations

import threading
import time
from typing import Protocol, runtime_checkable

__all__ = ["ManualClock", "RealClock", "SimClock"]


@runtime_checkable
class SimClock(Protocol):
    """A source of simulated time in seconds (monotonic, starts near 0)."""

    def now_s(self) -> float:
        """Simulated seconds since the clock started."""
        ...

    def wall_delay_s(self, sim_delay_s: float) -> float:
        """How long to wait in wall time for ``sim_delay_s`` simulated seconds to pass."""
        ...


class RealClock:
    """Wall-clock time multiplied by ``speedup`` (1.0: real time)."""

    def __init__(self, speedup: float = 1.0) -> None:
        if not speedup > 0.0:
            raise ValueError(f"speedup must be positive, got {speedup!r}")
        self.speedup = float(speedup)
        self._start_s = time.monotonic()

    def now_s(self) -> float:
        return (time.monotonic() - self._start_s) * self.speedup

    def wall_delay_s(self, sim_delay_s: float) -> float:
        return max(sim_delay_s, 0.0) / self.speedup


class ManualClock:
    """A clock that moves only through :meth:`advance` or :meth:`set`; thread-safe.

    A runtime driven by a manual clock polls its sockets every few milliseconds of wall time
    (:meth:`wall_delay_s` is constant), so a test decides exactly when simulated time passes.
    """

    def __init__(self, start_s: float = 0.0, poll_s: float = 0.005) -> None:
        self._now_s = float(start_s)
        self._poll_s = poll_s
        self._lock = threading.Lock()

    def now_s(self) -> float:
        with self._lock:
            return self._now_s

    def advance(self, dt_s: float) -> float:
        """Move time forward by ``dt_s`` (≥ 0); returns the new time."""
        if dt_s < 0:
            raise ValueError(f"time only moves forward, got dt_s={dt_s!r}")
        with self._lock:
            self._now_s += dt_s
            return self._now_s

    def set(self, now_s: float) -> None:
        """Jump to ``now_s`` (not earlier than the current time)."""
        with self._lock:
            if now_s < self._now_s:
                raise ValueError(f"time only moves forward: {now_s!r} < {self._now_s!r}")
            self._now_s = now_s

    def wall_delay_s(self, sim_delay_s: float) -> float:
        return self._poll_s
