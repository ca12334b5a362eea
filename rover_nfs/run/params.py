"""Reading and setting vehicle parameters over the parameter protocol (bounded), and putting
back what a run set.

``PARAM_REQUEST_READ`` → ``PARAM_VALUE``, and ``PARAM_SET`` → ``PARAM_VALUE`` (the vehicle
answers a set with the value it now holds, which is how a set is confirmed). Each request is
repeated every ``retry_interval_s`` until answered or ``timeout_s`` has passed: a
:class:`~rover_nfs.protocol.exchanges.ParamExchange` in the link's one loop.

- :func:`read_params`: names the vehicle must have (a missing one is a :class:`LinkError`);
- :func:`read_params_if_present`: names it may lack (ArduPilot does not answer a request for a
  name it does not have): ``None`` for those;
- :class:`ParamChanges`: sets parameters remembering the values they had, and restores them
  in reverse order.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from rover_nfs.errors import LinkError
from rover_nfs.link import VehicleLink
from rover_nfs.protocol.exchanges import Message, ParamExchange

__all__ = ["ParamChanges", "RestoreReport", "read_params", "read_params_if_present", "set_param"]


class _UntilQuiet:
    """A :class:`ParamExchange` that also ends once the vehicle has answered something and then
    nothing more for a quiet time (requests repeated meanwhile): the names still unanswered are
    ones it does not have. The quiet time is ``quiet_s``, or four times as long as the vehicle
    took to give its last answer if that is longer (a slow radio). Without any answer it waits
    for the exchange's own timeout."""

    def __init__(self, exchange: ParamExchange, *, quiet_s: float, now_s: float) -> None:
        self.exchange = exchange
        self.min_quiet_s = quiet_s
        self.started_s = now_s
        self._last_answer_s: float | None = None
        self._quiet = False

    @property
    def quiet_s(self) -> float:
        if self._last_answer_s is None:
            return self.min_quiet_s
        return max(self.min_quiet_s, 4.0 * (self._last_answer_s - self.started_s))

    @property
    def finished(self) -> bool:
        return self._quiet or self.exchange.finished

    def messages_to_send(self) -> list[Message]:
        return self.exchange.messages_to_send()

    def receive(self, message: Message, now_s: float) -> None:
        before = len(self.exchange.result)
        self.exchange.receive(message, now_s)
        if len(self.exchange.result) > before:
            self._last_answer_s = now_s

    def handle_timer(self, now_s: float) -> None:
        if self._last_answer_s is not None and now_s >= self._last_answer_s + self.quiet_s:
            self._quiet = True
            return
        self.exchange.handle_timer(now_s)

    def next_deadline_s(self) -> float | None:
        deadline = self.exchange.next_deadline_s()
        if self.finished or deadline is None or self._last_answer_s is None:
            return deadline
        return min(deadline, self._last_answer_s + self.quiet_s)

    def events(self) -> list[object]:
        return []

    def cancel(self, now_s: float) -> None:
        self.exchange.cancel(now_s)


def _exchange(link: VehicleLink, names: list[str], make: Callable[[str], Message], *,
              timeout_s: float, retry_interval_s: float,
              accepts: Callable[[str, float], bool] | None = None,
              quiet_s: float | None = None) -> ParamExchange:
    exchange = ParamExchange((link.vehicle.system_id, link.vehicle.component_id), names, make,
                             now_s=link.clock(), timeout_s=timeout_s,
                             retry_interval_s=retry_interval_s, accepts=accepts)
    machine = exchange if quiet_s is None else _UntilQuiet(exchange, quiet_s=quiet_s,
                                                           now_s=link.clock())
    link.run(machine)
    return exchange


def _read_request(link: VehicleLink) -> Callable[[str], Message]:
    target = (link.vehicle.system_id, link.vehicle.component_id)

    def request(name: str) -> Message:
        return mavlink2.MAVLink_param_request_read_message(target[0], target[1],
                                                           name.encode("ascii"), -1)

    return request


def read_params(link: VehicleLink, names: Iterable[str], *, timeout_s: float = 5.0,
                retry_interval_s: float = 0.5) -> dict[str, float]:
    """The vehicle's values of ``names``; raises :class:`LinkError` if one never arrives."""
    exchange = _exchange(link, list(names), _read_request(link), timeout_s=timeout_s,
                         retry_interval_s=retry_interval_s)
    if exchange.error is not None:
        raise LinkError(f"the vehicle on {link.url} {exchange.error}")
    return exchange.result


def read_params_if_present(link: VehicleLink, names: Iterable[str], *, timeout_s: float = 5.0,
                           retry_interval_s: float = 0.1,
                           quiet_s: float = 0.3) -> dict[str, float | None]:
    """The vehicle's values of ``names``, ``None`` for each it does not have.

    ArduPilot does not answer a request for a name it lacks, so a name still unanswered
    ``quiet_s`` after the vehicle's last answer (or four times as long as that answer took to
    come, if longer), asked again every ``retry_interval_s`` meanwhile, is taken as missing.
    A vehicle that answers nothing within ``timeout_s`` is a :class:`LinkError`: silence
    says nothing about its parameters.
    """
    wanted = list(dict.fromkeys(names))
    exchange = _exchange(link, wanted, _read_request(link), timeout_s=timeout_s,
                         retry_interval_s=retry_interval_s, quiet_s=quiet_s)
    if not exchange.result and wanted:
        raise LinkError(f"the vehicle on {link.url} {exchange.error or 'did not answer'}")
    return {name: exchange.result.get(name) for name in wanted}


def set_param(link: VehicleLink, name: str, value: float, *, timeout_s: float = 5.0,
              retry_interval_s: float = 0.5) -> float:
    """Set ``name`` to ``value``; returns the value the vehicle reports back."""
    target = (link.vehicle.system_id, link.vehicle.component_id)

    def request(param: str) -> Message:
        return mavlink2.MAVLink_param_set_message(
            target[0], target[1], param.encode("ascii"), float(value),
            mavlink2.MAV_PARAM_TYPE_REAL32)

    def holds(_name: str, answered: float) -> bool:
        # A PARAM_VALUE already in flight may carry the old value: ask again until it holds.
        return abs(answered - value) <= 1e-6 * max(1.0, abs(value))

    exchange = _exchange(link, [name], request, timeout_s=timeout_s,
                         retry_interval_s=retry_interval_s, accepts=holds)
    if exchange.error is not None:
        heard = exchange.last_heard.get(name)
        still = f" (it still reports {heard:g})" if heard is not None else ""
        raise LinkError(f"the vehicle on {link.url} did not take {name} = {value:g}{still}")
    return exchange.result[name]


@dataclass
class RestoreReport:
    """What :meth:`ParamChanges.restore` did: ``restored`` and ``failed`` as
    ``(name, value)`` pairs (the value put back, or that could not be), ``kept`` the changes
    left as set and ``reason`` why (``--keep-params``, or a rover that may still be moving)."""

    restored: list[tuple[str, float]] = field(default_factory=list)
    failed: list[tuple[str, float, str]] = field(default_factory=list)
    kept: list[tuple[str, float]] = field(default_factory=list)
    reason: str | None = None

    def lines(self) -> list[str]:
        """Sentences for the user: what was put back, what could not be, what was kept."""
        out = []
        if self.restored:
            out.append("parameters put back: " + ", ".join(
                f"{name} {value:g}" for name, value in self.restored))
        for name, value, why in self.failed:
            out.append(f"could not put {name} back to {value:g}: {why}")
        if self.kept:
            out.append("parameters left as the run set them (" + ", ".join(
                f"{name} was {value:g}" for name, value in self.kept) + f"): {self.reason}")
        return out


class ParamChanges:
    """The parameters a run sets, each with the value it had before, put back in reverse
    order by :meth:`restore` (a parameter set twice goes back to its first value)."""

    def __init__(self, link: VehicleLink) -> None:
        self.link = link
        #: (name, value before the run's first set of it, value set), in the order set.
        self.changes: list[tuple[str, float, float]] = []

    def set(self, name: str, value: float, *, before: float | None = None) -> float:
        """Set ``name`` to ``value`` remembering its old value (``before``, when already read;
        else it is read first). A value already held is not written again."""
        old = before if before is not None else read_params(self.link, [name])[name]
        if abs(old - value) <= 1e-6 * max(1.0, abs(value)):
            return old
        held = set_param(self.link, name, value)
        if not any(done == name for done, _old, _new in self.changes):
            self.changes.append((name, old, held))
        else:
            self.changes = [(n, o, held if n == name else v) for n, o, v in self.changes]
        return held

    def previous(self, name: str) -> float | None:
        """The value ``name`` had before the run set it (``None``: not set by the run)."""
        return next((old for done, old, _new in self.changes if done == name), None)

    def restore(self) -> RestoreReport:
        """Put every changed parameter back, last set first; a value that cannot be put back
        is reported, and the others are still tried."""
        report = RestoreReport()
        for name, old, _new in reversed(self.changes):
            try:
                set_param(self.link, name, old)
            except LinkError as error:
                report.failed.append((name, old, str(error)))
            else:
                report.restored.append((name, old))
        self.changes = []
        return report

    def keep(self, reason: str) -> RestoreReport:
        """Leave every change as set (and forget them), saying why."""
        report = RestoreReport(kept=[(name, old) for name, old, _new in self.changes],
                               reason=reason)
        self.changes = []
        return report
