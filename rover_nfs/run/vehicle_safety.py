"""Reading the vehicle's own safety state over the link: :func:`read_vehicle_safety`.

The fence it holds (mission type 1) and its rally points (type 2), downloaded the way the run
transfers (MAVFTP's ``fence.dat``/``rally.dat`` where the vehicle offers it, else the mission
protocol: :meth:`~rover_nfs.link.VehicleLink.download`), the ``FENCE_*``, ``FS_*`` and
``RALLY_*`` parameters (one it does not have is ``None``: :func:`read_params_if_present`), and
home (``HOME_POSITION``, asked for with ``MAV_CMD_REQUEST_MESSAGE`` by :class:`HomeWait`, as the
run sequencer does). The value it makes and the checks on it are
:mod:`rover_nfs.run.safety`'s.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from rover_nfs.link import TransferMethod, VehicleLink
from rover_nfs.mission.errors import FenceError
from rover_nfs.mission.fence import Fence, Rally
from rover_nfs.mission.model import Mission, MissionType
from rover_nfs.protocol.commands import request_message_command
from rover_nfs.protocol.errors import VehicleRejectedError
from rover_nfs.run.params import read_params_if_present
from rover_nfs.run.safety import SAFETY_PARAMS, VehicleSafety

__all__ = ["HomeWait", "read_home", "read_vehicle_safety"]

Message = Any
T = TypeVar("T")


class HomeWait:
    """Ask for ``HOME_POSITION`` every ``retry_interval_s`` until it comes (``result``: lat,
    lon in degrees) or ``timeout_s`` passes (``result`` stays ``None``). Sans-I/O, for the
    link's one loop."""

    def __init__(self, target: tuple[int, int], *, now_s: float, timeout_s: float,
                 retry_interval_s: float = 0.5) -> None:
        self.target = target
        self.retry_interval_s = retry_interval_s
        self.deadline_s = now_s + timeout_s
        self.result: tuple[float, float] | None = None
        #: Home's altitude above mean sea level, with ``result``.
        self.alt_m: float | None = None
        self._timed_out = False
        self._next_send_s = now_s
        self._out: list[Message] = []
        self.handle_timer(now_s)

    @property
    def finished(self) -> bool:
        return self.result is not None or self._timed_out

    def messages_to_send(self) -> list[Message]:
        out, self._out = self._out, []
        return out

    def receive(self, message: Message, now_s: float) -> None:
        if (not self.finished and message.get_type() == "HOME_POSITION"
                and message.get_srcSystem() == self.target[0]):
            self.result = (message.latitude / 1e7, message.longitude / 1e7)
            self.alt_m = message.altitude / 1e3  # millimetres

    def handle_timer(self, now_s: float) -> None:
        if self.finished:
            return
        if now_s >= self.deadline_s:
            self._timed_out = True
        elif now_s >= self._next_send_s:
            self._out.append(request_message_command(self.target,
                                                     mavlink2.MAVLINK_MSG_ID_HOME_POSITION))
            self._next_send_s = now_s + self.retry_interval_s

    def next_deadline_s(self) -> float | None:
        return None if self.finished else min(self._next_send_s, self.deadline_s)

    def events(self) -> list[object]:
        return []

    def cancel(self, now_s: float) -> None:
        self._timed_out = True


def read_home(link: VehicleLink, *, timeout_s: float = 3.0) -> tuple[float, float] | None:
    """The vehicle's home (lat, lon), or ``None`` when it reports none within ``timeout_s``."""
    wait = HomeWait((link.vehicle.system_id, link.vehicle.component_id), now_s=link.clock(),
                    timeout_s=timeout_s)
    link.run(wait)
    return wait.result


def read_vehicle_safety(link: VehicleLink, *,
                        transfer: TransferMethod | str = TransferMethod.AUTO,
                        home_timeout_s: float = 3.0) -> VehicleSafety:
    """The vehicle's fence, rally points, safety parameters and home, as it holds them now."""
    params = read_params_if_present(link, SAFETY_PARAMS)
    notes: list[str] = []
    fence = _download(link, MissionType.FENCE, Fence.from_mission, Fence(), transfer, notes)
    rally = _download(link, MissionType.RALLY, Rally.from_mission, Rally(), transfer, notes)
    home = read_home(link, timeout_s=home_timeout_s)
    return VehicleSafety(params=params, fence=fence, rally=rally, home=home, notes=tuple(notes))


def _download(link: VehicleLink, mission_type: MissionType, decode: Callable[[Mission], T],
              empty: T, transfer: TransferMethod | str, notes: list[str]) -> T:
    """The vehicle's list of ``mission_type`` decoded; one it refuses to give (built without
    fences or rally points) or that does not decode is noted, and taken as empty."""
    try:
        return decode(link.download(mission_type, transfer=transfer))
    except (VehicleRejectedError, FenceError) as error:
        notes.append(f"the vehicle's {mission_type.word} could not be read ({error}): the run "
                     "was not checked against it")
        return empty
