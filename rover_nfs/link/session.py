"""The link beneath its transfers: one connection to one vehicle, the link's clock, our
heartbeat and ids, and :meth:`LinkSession.run`, the link's one loop for a machine.

The mission protocol (:mod:`rover_nfs.link.mission_protocol`), MAVFTP
(:mod:`rover_nfs.link.ftp_missions`) and the storage wait (:mod:`rover_nfs.link.storage`)
are given a session, never the :class:`~rover_nfs.link.VehicleLink` above them: what they
need of the link is here, and nothing of what the link does with them.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rover_nfs.link.connection import MavConnection
from rover_nfs.link.discovery import VehicleInfo
from rover_nfs.link.forward import ForwardingConnection
from rover_nfs.link.loop import SYSTEM_CLOCK, Clock, Heartbeat, Machine, drive
from rover_nfs.protocol.codec import Message

__all__ = ["LinkSession"]


class LinkSession:
    """One vehicle over one connection, with the link's clock and heartbeat.

    ``connection`` may be replaced (a run record logs it through a wrapper); ``notice`` hears
    a sentence when the link does something the user should know of (``None``: quiet).
    """

    def __init__(self, connection: MavConnection | ForwardingConnection, vehicle: VehicleInfo,
                 *, source: tuple[int, int], clock: Clock = SYSTEM_CLOCK,
                 heartbeat: Heartbeat | None = None,
                 notice: Callable[[str], None] | None = None) -> None:
        self.connection = connection
        self.vehicle = vehicle
        #: Our (system, component), given to every machine on the link so that it ignores
        #: answers addressed to another ground station.
        self.source = source
        #: The link's one clock: every loop on it, and every wait, reads this.
        self.clock = clock
        #: Our heartbeat's schedule, kept across the loops run one after another.
        self.heartbeat = heartbeat if heartbeat is not None else Heartbeat()
        self.notice = notice

    @property
    def target(self) -> tuple[int, int]:
        """The vehicle's (system, component)."""
        return self.vehicle.system_id, self.vehicle.component_id

    def run(self, machine: Machine, *, on_event: Callable[[Any], None] | None = None,
            on_message: Callable[[Message, float], None] | None = None) -> None:
        """Run ``machine`` to its end in the link's loop; an interrupt (Ctrl-C, SIGTERM ...)
        is raised once the machine has finished stopping, so that no caller can drop it."""
        drive(self.connection, machine, clock=self.clock, heartbeat=self.heartbeat,
              on_event=on_event, on_message=on_message, raise_interrupt=True)

    def listen(self, duration_s: float, *, done: Callable[[], bool],
               on_message: Callable[[Message, float], None] | None = None) -> None:
        """Listen until ``done()`` or for ``duration_s``, whichever comes first, keeping our
        heartbeat going (what arrives goes to ``on_message``)."""
        self.run(_Listen(self.clock() + duration_s, done=done), on_message=on_message)

    def pause(self, duration_s: float) -> None:
        """Wait ``duration_s`` on the link's clock, keeping our heartbeat going."""
        self.listen(duration_s, done=lambda: False)

    def tell(self, sentence: str) -> None:
        """Say ``sentence`` to :attr:`notice` (if set)."""
        if self.notice is not None:
            self.notice(sentence)


class _Listen:
    """Listen until ``done()`` or ``until_s``, whichever comes first (what arrives goes to the
    loop's ``on_message``)."""

    def __init__(self, until_s: float, *, done: Callable[[], bool]) -> None:
        self.until_s = until_s
        self.done = done
        self._over = False

    @property
    def finished(self) -> bool:
        return self._over or self.done()

    def messages_to_send(self) -> list[Message]:
        return []

    def events(self) -> list[object]:
        return []

    def receive(self, message: Message, now_s: float) -> None:
        self.handle_timer(now_s)

    def handle_timer(self, now_s: float) -> None:
        self._over = self._over or now_s >= self.until_s

    def next_deadline_s(self) -> float | None:
        return self.until_s

    def cancel(self, now_s: float) -> None:
        self._over = True
