"""The command's output, guarded: a reader that goes away is a request to stop, never a crash.

``rover-nfs run … | head`` or ``| tee log`` with a ``tee`` that dies closes the pipe under our
stdout; an ssh session that drops leaves a terminal that fails every write (``EIO``). Python
ignores SIGPIPE, so the next write raises :class:`BrokenPipeError` (or :class:`OSError`),
wherever it happens: in a progress line printed from inside the run's loop, in the middle of an
upload's progress bar. :func:`guarded_output` wraps ``sys.stdout`` and ``sys.stderr`` so that the
first failed write raises :class:`~rover_nfs.interrupts.Interrupted` with
:attr:`~rover_nfs.interrupts.StopCause.OUTPUT_CLOSED` — the loop's one cancellation: a run
puts the rover in HOLD — and every later write to that stream is dropped. The stream's file
descriptor is pointed at ``os.devnull`` (as Python's ``signal`` documentation advises), so the
interpreter's own flush at exit cannot fail either.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterable, Iterator
from typing import Any, TextIO

from rover_nfs.interrupts import Interrupted, StopCause

__all__ = ["GuardedStream", "guarded_output", "say"]


class GuardedStream:
    """A text stream whose first failed write raises ``Interrupted(OUTPUT_CLOSED)``; after
    it, writes are dropped. Everything else is the wrapped stream's."""

    def __init__(self, inner: TextIO) -> None:
        self._inner = inner
        #: The reader went away: nothing written here is read any more.
        self.lost = False

    def write(self, text: str) -> int:
        if self.lost:
            return len(text)
        try:
            return self._inner.write(text)
        except OSError:  # BrokenPipeError from a pipe, EIO from a hung-up terminal
            self._lose()
            raise Interrupted(StopCause.OUTPUT_CLOSED) from None

    def writelines(self, lines: Iterable[str]) -> None:
        for line in lines:
            self.write(line)

    def flush(self) -> None:
        if self.lost:
            return
        try:
            self._inner.flush()
        except OSError:
            self._lose()
            raise Interrupted(StopCause.OUTPUT_CLOSED) from None

    def _lose(self) -> None:
        self.lost = True
        with contextlib.suppress(OSError, ValueError, AttributeError):
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, self._inner.fileno())
            os.close(devnull)
        # What the wrapped stream still buffers now goes to devnull, or nowhere.
        with contextlib.suppress(OSError, ValueError):
            self._inner.flush()

    def isatty(self) -> bool:
        return not self.lost and self._inner.isatty()

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)


@contextlib.contextmanager
def guarded_output() -> Iterator[None]:
    """Guard ``sys.stdout`` and ``sys.stderr`` while inside (restored on leaving)."""
    saved = sys.stdout, sys.stderr
    sys.stdout = GuardedStream(saved[0])
    sys.stderr = GuardedStream(saved[1])
    try:
        yield
    finally:
        sys.stdout, sys.stderr = saved


def say(text: str, *, on_stdout: bool = False) -> None:
    """Print ``text`` on stderr (or stdout) if anyone can still read it: for the last words of
    a command, which must not fail on a closed stream."""
    with contextlib.suppress(Interrupted, OSError, ValueError):
        print(text, file=sys.stdout if on_stdout else sys.stderr)
