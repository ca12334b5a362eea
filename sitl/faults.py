"""A fault-injecting radio link, per MAVLink packet and per direction.

Models what a telemetry radio does to packets: loses some (``loss``), delivers some twice
(``dup``), delivers some late so they overtake nothing but are overtaken (``reorder``), adds a
fixed ``latency_ms``, and limits throughput to ``baud`` bits/s (10 bits per byte, so 57600
baud carries 5760 bytes/s) with a bounded transmit buffer that drops what does not fit. Every
decision comes from a seeded RNG, so a failing run can be replayed with the same seed.

``drop_types`` is not chance: the vehicle's messages of those types never reach the ground
(the runtime drops them before they enter the channel), for tests of a ground station that
must cope without, say, ``MISSION_ITEM_REACHED``.

Times here are *wall-clock* seconds: the link to the ground station is real even when the
vehicle runs sped up. :class:`FaultyChannel` is sans-I/O: push packets in, pop those due.
"""

from __future__ import annotations

import difflib
import heapq
import random
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Generic, TypeVar

from sitl.codec import mavlink

__all__ = ["FaultConfig", "FaultyChannel", "message_type_names", "unknown_message_reason"]

T = TypeVar("T")


@dataclass(frozen=True)
class FaultConfig:
    """What the link does to packets; the defaults are a perfect link."""

    loss: float = 0.0
    """Probability that a packet is lost."""
    dup: float = 0.0
    """Probability that a packet is delivered twice."""
    reorder: float = 0.0
    """Probability that a packet is held back by ``reorder_delay_ms`` (later ones overtake it)."""
    latency_ms: float = 0.0
    """Added one-way delay."""
    baud: int | None = None
    """Link rate in bits/s (10 bits per byte); ``None``: unlimited."""
    seed: int = 0
    """Seed of the fault decisions."""
    reorder_delay_ms: float = 60.0
    """How long a reordered packet is held back."""
    buffer_s: float = 2.0
    """Transmit buffer of a rate-limited link, in seconds of traffic; packets beyond it drop."""
    drop_types: frozenset[str] = field(default_factory=frozenset)
    """MAVLink message type names (``"MISSION_ITEM_REACHED"``, ``"STATUSTEXT"``) that the
    link drops from vehicle to ground, every one of them; the ground's messages pass."""

    def __post_init__(self) -> None:
        names = self.drop_types
        if isinstance(names, str):
            names = [n for n in names.split(",") if n.strip()]  # "A,B" as the CLI writes it
        object.__setattr__(self, "drop_types", frozenset(n.strip() for n in names))
        for name in self.drop_types:
            reason = unknown_message_reason(name)
            if reason is not None:
                raise ValueError(f"drop_types: {reason}")
        for name in ("loss", "dup", "reorder"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must be a probability in [0, 1], got {value!r}")
        if self.latency_ms < 0 or self.reorder_delay_ms < 0:
            raise ValueError("latency_ms and reorder_delay_ms must not be negative")
        if self.baud is not None and self.baud <= 0:
            raise ValueError(f"baud must be positive, got {self.baud!r}")

    @property
    def is_perfect(self) -> bool:
        """True when the link changes nothing."""
        return (self.loss == 0 and self.dup == 0 and self.reorder == 0
                and self.latency_ms == 0 and self.baud is None and not self.drop_types)


def message_type_names() -> frozenset[str]:
    """Every message type name of the dialect the simulated rover speaks."""
    return frozenset(cls.msgname for cls in mavlink.mavlink_map.values())


def unknown_message_reason(name: str, known: Iterable[str] | None = None) -> str | None:
    """Why ``name`` is not a MAVLink message type, with the closest names (``None``: it is)."""
    names = sorted(message_type_names() if known is None else known)
    if name in names:
        return None
    close = difflib.get_close_matches(name.upper(), names, n=3, cutoff=0.6)
    hint = f"; did you mean {' or '.join(close)}?" if close else ""
    return f"{name!r} is not a MAVLink message type{hint}"


class FaultyChannel(Generic[T]):
    """One direction of one link."""

    def __init__(self, config: FaultConfig, stream_id: int = 0) -> None:
        self.config = config
        # One RNG per direction and link, derived from the seed, so runs replay exactly.
        self._rng = random.Random(f"{config.seed}:{stream_id}")
        self._queue: list[tuple[float, int, T]] = []
        self._counter = 0
        self._busy_until_s = 0.0
        self.sent = 0
        self.dropped = 0

    def push(self, packet: T, size_bytes: int, now_s: float) -> None:
        """Offer one packet to the link at wall time ``now_s``."""
        c = self.config
        self.sent += 1
        if self._rng.random() < c.loss:
            self.dropped += 1
            return
        copies = 2 if self._rng.random() < c.dup else 1
        for _ in range(copies):
            start_s = now_s
            if c.baud is not None:
                start_s = max(now_s, self._busy_until_s)
                if start_s - now_s > c.buffer_s:
                    self.dropped += 1  # the radio's buffer is full
                    continue
                self._busy_until_s = start_s + size_bytes * 10.0 / c.baud
                start_s = self._busy_until_s
            deliver_s = start_s + c.latency_ms / 1000.0
            if self._rng.random() < c.reorder:
                deliver_s += c.reorder_delay_ms / 1000.0
            self._counter += 1
            heapq.heappush(self._queue, (deliver_s, self._counter, packet))

    def pop_due(self, now_s: float) -> list[T]:
        """Packets whose delivery time has come, in delivery order."""
        due = []
        while self._queue and self._queue[0][0] <= now_s:
            due.append(heapq.heappop(self._queue)[2])
        return due

    def backlog_s(self, now_s: float) -> float:
        """Seconds of traffic waiting in a rate-limited link's transmit buffer at ``now_s``."""
        return max(self._busy_until_s - now_s, 0.0)

    def next_due_s(self) -> float | None:
        """When the next packet is due (``None``: nothing queued)."""
        return self._queue[0][0] if self._queue else None
