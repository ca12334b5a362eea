"""How the process is asked to stop, as one exception the link's loop already handles.

Ctrl-C (SIGINT), SIGTERM (``kill``, ``systemctl stop``), SIGHUP (an ssh session or terminal
that went away) and an output that can no longer be written (``| head``, a ``tee`` that died)
all mean the same for a rover that may be driving: nobody is watching any more, stop it. Each
becomes :class:`Interrupted`, a :class:`KeyboardInterrupt` that says its :class:`StopCause`, so
that :func:`~rover_nfs.link.loop.drive` turns every one of them into the machine's cancel (a
run: HOLD until the heartbeat shows it) and no end has code of its own.

:func:`stop_signals` installs the handlers (main thread only; it restores the previous ones on
exit, and nests). Inside :func:`shielded` a signal is held back until the block ends: the few
steps that must not be cut short (confirming HOLD after a run, writing its record) run whole,
and the signal is raised as soon as they are done.

SIGKILL cannot be caught: a process killed by it leaves the vehicle to its own failsafes
(``FS_GCS_ENABLE``), which is why a run reads them before it moves.
"""

from __future__ import annotations

import contextlib
import enum
import signal
import threading
from collections.abc import Iterator
from types import FrameType

__all__ = ["Interrupted", "StopCause", "cause_of", "shielded", "stop_signals"]


class StopCause(enum.Enum):
    """Why the process was asked to stop; ``value`` is the words for messages."""

    INTERRUPT = "interrupted (Ctrl-C)"
    TERMINATE = "terminated (SIGTERM)"
    HANGUP = "hung up (SIGHUP: the terminal or ssh session closed)"
    OUTPUT_CLOSED = "the output was closed (nobody is reading it any more)"

    @property
    def user_asked(self) -> bool:
        """Only a person at the keyboard asks twice to give up at once; a second SIGTERM or
        SIGHUP (a supervisor, a shell tearing down) must not cut the stop short."""
        return self is StopCause.INTERRUPT


_SIGNAL_CAUSES = {
    signal.SIGINT: StopCause.INTERRUPT,
    signal.SIGTERM: StopCause.TERMINATE,
}
if hasattr(signal, "SIGHUP"):  # not on Windows
    _SIGNAL_CAUSES[signal.SIGHUP] = StopCause.HANGUP


class Interrupted(KeyboardInterrupt):
    """The process was asked to stop, for ``cause``."""

    def __init__(self, cause: StopCause) -> None:
        super().__init__(cause.value)
        self.cause = cause


def cause_of(interrupt: BaseException) -> StopCause:
    """The cause of an interrupt: a plain :class:`KeyboardInterrupt` is Ctrl-C."""
    return interrupt.cause if isinstance(interrupt, Interrupted) else StopCause.INTERRUPT


class _State:
    """The handlers' state: how deep the shields are, and a signal held back by one."""

    def __init__(self) -> None:
        self.installed = 0
        self.shield_depth = 0
        self.held: StopCause | None = None


_state = _State()


def _handle(signum: int, _frame: FrameType | None) -> None:
    cause = _SIGNAL_CAUSES[signal.Signals(signum)]
    if _state.shield_depth > 0:
        if _state.held is None or cause.user_asked:
            _state.held = cause
        return
    raise Interrupted(cause)


@contextlib.contextmanager
def stop_signals() -> Iterator[None]:
    """While inside, SIGINT, SIGTERM and SIGHUP raise :class:`Interrupted` in the main thread.

    Outside the main thread (signals are delivered there only) it does nothing. Nested uses
    share the outermost one's handlers.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    if _state.installed:
        _state.installed += 1
        try:
            yield
        finally:
            _state.installed -= 1
        return
    previous = {signum: signal.signal(signum, _handle) for signum in _SIGNAL_CAUSES}
    _state.installed = 1
    try:
        yield
    finally:
        _state.installed = 0
        for signum, handler in previous.items():
            signal.signal(signum, handler)


@contextlib.contextmanager
def shielded() -> Iterator[None]:
    """Hold back the stop signals while inside; raise the first held one on leaving.

    For the bounded steps that end a run (HOLD confirmed, parameters put back, the record
    written): cutting them short would be the one thing worse than waiting for them.
    """
    _state.shield_depth += 1
    try:
        yield
    except BaseException:
        _state.shield_depth -= 1
        if _state.shield_depth == 0:
            _state.held = None  # the process is unwinding already
        raise
    _state.shield_depth -= 1
    if _state.shield_depth == 0 and _state.held is not None:
        cause, _state.held = _state.held, None
        raise Interrupted(cause)
