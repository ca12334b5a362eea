"""Every way the process is asked to stop becomes the loop's one cancellation: SIGTERM and
SIGHUP as Ctrl-C, an interrupt raised while an event is reported, a second signal that must
not cut a stop short, and the shield that holds a signal back until a bounded step is done."""

from __future__ import annotations

import os
import signal
from typing import Any

import pytest
from memory_vehicle import TestClock

from rover_nfs.interrupts import Interrupted, StopCause, cause_of, shielded, stop_signals
from rover_nfs.link.loop import drive


class Script:
    """A connection with nothing to say: every wait jumps the clock to its end."""

    def __init__(self, clock: TestClock) -> None:
        self.clock = clock
        self.sent: list[str] = []

    def send(self, message: Any) -> None:
        self.sent.append(message.get_type())

    def receive(self, until_s: float) -> Any | None:
        self.clock.advance_to(until_s)
        return None


class Stopper:
    """Ends at ``end_s``; a cancel takes ``stop_takes_s`` to finish (a run waiting for HOLD),
    and ``interrupts`` are raised at their times from inside the machine's timer."""

    def __init__(self, *, end_s: float = 10.0, stop_takes_s: float = 0.0,
                 interrupts: list[tuple[float, BaseException]] | None = None) -> None:
        self.end_s = end_s
        self.stop_takes_s = stop_takes_s
        self.interrupts = list(interrupts or [])
        self.cancelled_at: list[float] = []
        self.stop_by_s: float | None = None
        self.done = False
        self.pending_events: list[str] = []

    @property
    def finished(self) -> bool:
        return self.done

    def messages_to_send(self) -> list[Any]:
        return []

    def events(self) -> list[Any]:
        out, self.pending_events = self.pending_events, []
        return out

    def receive(self, message: Any, now_s: float) -> None:
        pass

    def handle_timer(self, now_s: float) -> None:
        if self.interrupts and now_s >= self.interrupts[0][0]:
            raise self.interrupts.pop(0)[1]
        if now_s >= self.end_s or (self.stop_by_s is not None and now_s >= self.stop_by_s):
            self.done = True

    def next_deadline_s(self) -> float | None:
        times = [self.end_s] + [t for t, _ in self.interrupts[:1]]
        if self.stop_by_s is not None:
            times.append(self.stop_by_s)
        return min(times)

    def cancel(self, now_s: float) -> None:
        self.cancelled_at.append(now_s)
        self.pending_events.append("stopping")
        self.stop_by_s = now_s + self.stop_takes_s


def test_sigterm_cancels_the_machine_as_ctrl_c_does_and_the_cause_is_kept() -> None:
    clock = TestClock()
    machine = Stopper(stop_takes_s=2.0, interrupts=[(1.0, Interrupted(StopCause.TERMINATE))])
    interrupt = drive(Script(clock), machine, clock=clock)
    assert isinstance(interrupt, Interrupted) and cause_of(interrupt) is StopCause.TERMINATE
    assert machine.cancelled_at == [pytest.approx(1.0)]
    assert clock.now_s == pytest.approx(3.0)  # the loop waited for the stop to finish


def test_a_second_sigterm_or_hangup_does_not_cut_the_stop_short_but_a_second_ctrl_c_does() -> None:
    clock = TestClock()
    machine = Stopper(stop_takes_s=3.0, interrupts=[
        (1.0, Interrupted(StopCause.TERMINATE)), (1.5, Interrupted(StopCause.HANGUP)),
        (2.0, Interrupted(StopCause.TERMINATE))])
    drive(Script(clock), machine, clock=clock)
    assert machine.cancelled_at == [pytest.approx(1.0)] and machine.done
    assert clock.now_s == pytest.approx(4.0)

    clock = TestClock()
    machine = Stopper(stop_takes_s=3.0, interrupts=[
        (1.0, Interrupted(StopCause.TERMINATE)), (1.5, KeyboardInterrupt())])
    with pytest.raises(KeyboardInterrupt):
        drive(Script(clock), machine, clock=clock)
    assert not machine.done


def test_an_interrupt_raised_while_the_cancel_is_reported_still_lets_the_stop_finish() -> None:
    """A closed stdout raises while the "stopping" event is printed: the stop goes on."""
    clock = TestClock()
    machine = Stopper(stop_takes_s=2.0, interrupts=[(1.0, Interrupted(StopCause.TERMINATE))])
    printed: list[str] = []

    def on_event(event: str) -> None:
        if not printed:
            printed.append(event)
            raise Interrupted(StopCause.OUTPUT_CLOSED)

    interrupt = drive(Script(clock), machine, clock=clock, on_event=on_event)
    assert cause_of(interrupt) is StopCause.TERMINATE
    assert machine.done and clock.now_s == pytest.approx(3.0)


def test_on_cancel_replaces_the_machines_cancel_and_gets_the_interrupt() -> None:
    clock = TestClock()
    machine = Stopper(interrupts=[(1.0, Interrupted(StopCause.HANGUP))])
    seen: list[tuple[StopCause, float]] = []

    def on_cancel(interrupt: KeyboardInterrupt, now_s: float) -> None:
        seen.append((cause_of(interrupt), now_s))
        machine.cancel(now_s)

    drive(Script(clock), machine, clock=clock, on_cancel=on_cancel)
    assert seen == [(StopCause.HANGUP, pytest.approx(1.0))]


def test_raise_interrupt_raises_once_the_machine_has_finished() -> None:
    """The bug this fixes: pauses and text waits dropped a Ctrl-C, and the upload retried."""
    clock = TestClock()
    machine = Stopper(stop_takes_s=0.5, interrupts=[(1.0, KeyboardInterrupt())])
    with pytest.raises(KeyboardInterrupt):
        drive(Script(clock), machine, clock=clock, raise_interrupt=True)
    assert machine.done and clock.now_s == pytest.approx(1.5)


def test_a_plain_keyboard_interrupt_is_ctrl_c() -> None:
    assert cause_of(KeyboardInterrupt()) is StopCause.INTERRUPT
    assert StopCause.INTERRUPT.user_asked and not StopCause.TERMINATE.user_asked


def test_stop_signals_turn_sigterm_and_sighup_into_interrupted_and_restore_the_handlers() -> None:
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    for signum, cause in ((signal.SIGTERM, StopCause.TERMINATE),
                          (signal.SIGHUP, StopCause.HANGUP),
                          (signal.SIGINT, StopCause.INTERRUPT)):
        with pytest.raises(Interrupted) as caught, stop_signals(), stop_signals():  # nested
            os.kill(os.getpid(), signum)
            for _ in range(1000):  # the handler runs between bytecodes
                pass
        assert caught.value.cause is cause
    assert {s: signal.getsignal(s) for s in before} == before


def test_a_shield_holds_a_signal_back_until_its_block_is_done() -> None:
    done: list[str] = []
    with pytest.raises(Interrupted) as caught, stop_signals():
        with shielded():
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(1000):
                pass
            done.append("hold confirmed")
            with shielded():  # nested: still held
                os.kill(os.getpid(), signal.SIGINT)
                done.append("record written")
        done.append("not reached")
    assert done == ["hold confirmed", "record written"]
    assert caught.value.cause is StopCause.INTERRUPT  # Ctrl-C, the person, wins


def test_heartbeats_go_on_while_a_stop_waits() -> None:
    clock = TestClock()
    connection = Script(clock)
    machine = Stopper(stop_takes_s=3.0, interrupts=[(1.0, Interrupted(StopCause.TERMINATE))])
    drive(connection, machine, clock=clock)
    assert connection.sent.count("HEARTBEAT") == 4  # 0, 1, 2, 3 s: the vehicle still hears us
