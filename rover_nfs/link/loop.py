"""The one loop that drives a sans-I/O machine over a vehicle link, and the one clock.

Every exchange with the vehicle is a machine that takes what arrives and the time, and says
what to send and when it next needs attention (the mission transfer, the run sequencer, a
parameter read or write, a mode change, finding the vehicle, waiting for its position):

- ``messages_to_send() -> list[Message]``: what to send now;
- ``receive(message, now_s)``: one message from the link (a machine ignores what is not its
  vehicle's or not its business);
- ``handle_timer(now_s)``: time has passed (retries, timeouts);
- ``next_deadline_s() -> float | None``: when it next needs :meth:`handle_timer`;
- ``events() -> list``: what happened since the last call;
- ``finished``: it has ended (with an event saying how);
- ``cancel(now_s)``: Ctrl-C: stop what it does, telling the vehicle where that matters; it
  then finishes by itself (at once, or once the vehicle has confirmed: a run waits for HOLD).

:func:`drive` does the rest, once for every machine: it sends what the machine says and our
ground-station heartbeat once a second (:class:`Heartbeat`, shared by every loop on a link),
waits for the next message no later than the machine's deadline, hands it over with the time,
wakes the machine at its deadline, reports events and messages to the caller, and on Ctrl-C
(or SIGTERM, SIGHUP, a closed output: :mod:`rover_nfs.interrupts`) cancels the machine
and lets it finish (a second Ctrl-C gives up at once). Filtering by system
id is the machines' (they know their vehicle); signing is the connection's. The clock is
injected: tests drive a loop with a clock of their own, and nothing else in the link and run
layers reads one.

A new exchange with the vehicle is a new machine plus a call of :func:`drive`.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable
from typing import Any, Protocol

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from rover_nfs.errors import LinkError
from rover_nfs.interrupts import cause_of

__all__ = ["HEARTBEAT_INTERVAL_S", "SYSTEM_CLOCK", "Clock", "Heartbeat", "Machine", "drive",
           "gcs_heartbeat"]

Message = Any

#: A ground station's heartbeat rate (MAVLink's recommendation, what ArduPilot expects).
HEARTBEAT_INTERVAL_S = 1.0
#: Longest wait for a message while the machine has no deadline (so that ``on_tick`` runs a
#: few times a second).
POLL_S = 0.2

#: Seconds of a monotonic clock.
Clock = Callable[[], float]
#: The system's monotonic clock: the default of every loop, connection and link, and the one
#: place the link layer names it (tests hand in a clock of their own).
SYSTEM_CLOCK: Clock = time.monotonic


def gcs_heartbeat() -> Message:
    """Our heartbeat: a ground station, no autopilot, active."""
    return mavlink2.MAVLink_heartbeat_message(
        mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0,
        mavlink2.MAV_STATE_ACTIVE, 3)


class Machine(Protocol):
    """What :func:`drive` needs of a machine (see the module docstring)."""

    @property
    def finished(self) -> bool: ...

    def messages_to_send(self) -> list[Message]: ...

    def receive(self, message: Message, now_s: float) -> None: ...

    def handle_timer(self, now_s: float) -> None: ...

    def next_deadline_s(self) -> float | None: ...

    def events(self) -> list[Any]: ...

    def cancel(self, now_s: float) -> None: ...


class Connection(Protocol):
    """What :func:`drive` needs of a connection (:class:`~rover_nfs.link.MavConnection`)."""

    def send(self, message: Message) -> None: ...

    def receive(self, until_s: float) -> Message | None: ...


class Heartbeat:
    """When our next heartbeat is due; one per link, so that loops run one after another keep
    one rate between them."""

    def __init__(self, interval_s: float = HEARTBEAT_INTERVAL_S) -> None:
        self.interval_s = interval_s
        self.next_s = -math.inf

    def send_if_due(self, connection: Connection, now_s: float) -> None:
        if now_s >= self.next_s:
            connection.send(gcs_heartbeat())
            self.next_s = now_s + self.interval_s

    def sent(self, now_s: float) -> None:
        """A heartbeat went out at ``now_s`` by other means (e.g. while finding the vehicle)."""
        self.next_s = now_s + self.interval_s


def drive(
    connection: Connection,
    machine: Machine,
    *,
    clock: Clock = SYSTEM_CLOCK,
    heartbeat: Heartbeat | None = None,
    on_event: Callable[[Any], None] | None = None,
    on_message: Callable[[Message, float], None] | None = None,
    on_tick: Callable[[float], None] | None = None,
    on_cancel: Callable[[KeyboardInterrupt, float], None] | None = None,
    raise_interrupt: bool = False,
) -> KeyboardInterrupt | None:
    """Run ``machine`` over ``connection`` until it has finished; returns the interrupt that
    cancelled it (Ctrl-C, or any :class:`~rover_nfs.interrupts.Interrupted`: SIGTERM,
    SIGHUP, a closed output), or ``None``. With ``raise_interrupt`` that interrupt is raised
    once the machine has finished instead, so that no caller can drop it.

    ``on_event`` gets each event, ``on_message`` each message received (with its time, before
    the machine does), ``on_tick`` the time after every turn. An interrupt cancels the machine
    (``machine.cancel(now_s)``, or ``on_cancel(interrupt, now_s)`` when given: a run stops
    with the interrupt's words) and the loop goes on until the machine has finished: a run
    waits for HOLD. An interrupt raised by the callbacks themselves (an output that closed
    while an event was printed) is handled the same way. A second Ctrl-C gives up at once
    (``KeyboardInterrupt`` is raised again, after the machine's last words have been sent); a
    second SIGTERM or SIGHUP does not cut the stop short. A machine that expects to send a
    message next (``expected_message()``: the next upload item) has it packed while the
    vehicle works. A :class:`LinkError` from the connection ends the loop.
    """
    beat = heartbeat if heartbeat is not None else Heartbeat()
    interrupted: KeyboardInterrupt | None = None
    pending: KeyboardInterrupt | None = None  # caught, not yet handed to the machine
    expected = getattr(machine, "expected_message", None)
    prepare = getattr(connection, "prepare", None)

    def flush(now_s: float) -> None:
        for message in machine.messages_to_send():
            connection.send(message)
        for event in machine.events():
            if on_event is not None:
                on_event(event)
        if on_tick is not None:
            on_tick(now_s)

    now_s = clock()
    started = False
    while True:
        try:
            if pending is not None:
                # Cancelled inside the try, so that an interrupt raised while the cancel's
                # events are reported is caught like any other.
                interrupted, pending = pending, None
                if on_cancel is not None:
                    on_cancel(interrupted, now_s)
                else:
                    machine.cancel(now_s)
                flush(now_s)
            if not started:
                started = True
                flush(now_s)
            if machine.finished:
                break
            beat.send_if_due(connection, now_s)
            deadline_s = machine.next_deadline_s()
            until_s = min(beat.next_s, now_s + POLL_S if deadline_s is None else deadline_s)
            if expected is not None and prepare is not None:
                upcoming = expected()
                if upcoming is not None:
                    prepare(upcoming)
            message = connection.receive(until_s)
            now_s = clock()
            if message is not None:
                if on_message is not None:
                    on_message(message, now_s)
                machine.receive(message, now_s)
            machine.handle_timer(now_s)
            flush(now_s)
        except KeyboardInterrupt as interrupt:
            now_s = clock()
            if interrupted is None:
                pending = interrupt
            elif cause_of(interrupt).user_asked:
                with contextlib.suppress(LinkError):
                    for message in machine.messages_to_send():
                        connection.send(message)
                raise
            # else: a second SIGTERM/SIGHUP, or the output closing while stopping: go on.
    if raise_interrupt and interrupted is not None:
        raise interrupted
    return interrupted
