"""Reading and setting vehicle parameters over the parameter protocol (blocking, bounded).

``PARAM_REQUEST_READ`` → ``PARAM_VALUE``, and ``PARAM_SET`` → ``PARAM_VALUE`` (the vehicle
answers a set with the value it now holds, which is how a set is confirmed). Each request is
repeated every ``retry_interval_s`` until answered or ``timeout_s`` has passed.
"""

from __future__ import annotations

import time
from collections.abc import Iterable

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from rover_nfs.errors import LinkError
from rover_nfs.link import VehicleLink

__all__ = ["read_params", "set_param"]


def _name(message: object) -> str:
    raw = message.param_id  # type: ignore[attr-defined]
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", errors="replace")
    return str(raw).rstrip("\x00")


def _exchange(link: VehicleLink, names: list[str], make: object, *, timeout_s: float,
              retry_interval_s: float) -> dict[str, float]:
    got: dict[str, float] = {}
    deadline_s = time.monotonic() + timeout_s
    next_send_s = 0.0
    system = link.vehicle.system_id
    while len(got) < len(names):
        now_s = time.monotonic()
        if now_s >= deadline_s:
            missing = ", ".join(n for n in names if n not in got)
            raise LinkError(f"the vehicle on {link.url} did not answer for parameter(s) "
                            f"{missing} within {timeout_s:g} s")
        if now_s >= next_send_s:
            for name in names:
                if name not in got:
                    link.connection.send(make(name))  # type: ignore[operator]
            next_send_s = now_s + retry_interval_s
        message = link.connection.receive(min(deadline_s, next_send_s))
        if (message is not None and message.get_type() == "PARAM_VALUE"
                and message.get_srcSystem() == system and _name(message) in names):
            got[_name(message)] = float(message.param_value)
    return got


def read_params(link: VehicleLink, names: Iterable[str], *, timeout_s: float = 5.0,
                retry_interval_s: float = 0.5) -> dict[str, float]:
    """The vehicle's values of ``names``; raises :class:`LinkError` if one never arrives."""
    wanted = list(dict.fromkeys(names))
    target = (link.vehicle.system_id, link.vehicle.component_id)

    def request(name: str) -> object:
        return mavlink2.MAVLink_param_request_read_message(target[0], target[1],
                                                           name.encode("ascii"), -1)

    return _exchange(link, wanted, request, timeout_s=timeout_s,
                     retry_interval_s=retry_interval_s)


def set_param(link: VehicleLink, name: str, value: float, *, timeout_s: float = 5.0,
              retry_interval_s: float = 0.5) -> float:
    """Set ``name`` to ``value``; returns the value the vehicle reports back."""
    target = (link.vehicle.system_id, link.vehicle.component_id)

    def request(param: str) -> object:
        return mavlink2.MAVLink_param_set_message(
            target[0], target[1], param.encode("ascii"), float(value),
            mavlink2.MAV_PARAM_TYPE_REAL32)

    deadline_s = time.monotonic() + timeout_s
    while True:
        remaining_s = deadline_s - time.monotonic()
        if remaining_s <= 0:
            raise LinkError(f"the vehicle on {link.url} did not take {name} = {value:g}")
        answered = _exchange(link, [name], request, timeout_s=remaining_s,
                             retry_interval_s=retry_interval_s)[name]
        # A PARAM_VALUE already in flight may carry the old value: ask again until it holds.
        if abs(answered - value) <= 1e-6 * max(1.0, abs(value)):
            return answered
