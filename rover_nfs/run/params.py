"""Reading and setting vehicle parameters over the parameter protocol (bounded).

``PARAM_REQUEST_READ`` → ``PARAM_VALUE``, and ``PARAM_SET`` → ``PARAM_VALUE`` (the vehicle
answers a set with the value it now holds, which is how a set is confirmed). Each request is
repeated every ``retry_interval_s`` until answered or ``timeout_s`` has passed: a
:class:`~rover_nfs.protocol.exchanges.ParamExchange` in the link's one loop.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from rover_nfs.errors import LinkError
from rover_nfs.link import VehicleLink
from rover_nfs.link.loop import drive
from rover_nfs.protocol.exchanges import Message, ParamExchange

__all__ = ["read_params", "set_param"]


def _exchange(link: VehicleLink, names: list[str], make: Callable[[str], Message], *,
              timeout_s: float, retry_interval_s: float,
              accepts: Callable[[str, float], bool] | None = None) -> ParamExchange:
    exchange = ParamExchange((link.vehicle.system_id, link.vehicle.component_id), names, make,
                             now_s=link.clock(), timeout_s=timeout_s,
                             retry_interval_s=retry_interval_s, accepts=accepts)
    drive(link.connection, exchange, clock=link.clock, heartbeat=link.heartbeat,
          raise_interrupt=True)
    return exchange


def read_params(link: VehicleLink, names: Iterable[str], *, timeout_s: float = 5.0,
                retry_interval_s: float = 0.5) -> dict[str, float]:
    """The vehicle's values of ``names``; raises :class:`LinkError` if one never arrives."""
    target = (link.vehicle.system_id, link.vehicle.component_id)

    def request(name: str) -> Message:
        return mavlink2.MAVLink_param_request_read_message(target[0], target[1],
                                                           name.encode("ascii"), -1)

    exchange = _exchange(link, list(names), request, timeout_s=timeout_s,
                         retry_interval_s=retry_interval_s)
    if exchange.error is not None:
        raise LinkError(f"the vehicle on {link.url} {exchange.error}")
    return exchange.result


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
