"""Test helpers for the simulated rover: a ground-station client written only with pymavlink's
codec (no sitl or rover_nfs protocol code), and fixtures that start and always stop rovers."""

from __future__ import annotations

import socket
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from sitl import SimulatedRover, SitlConfig

GCS_SYSID = 255
GCS_COMPID = 190
HOME_LAT_DEG = -35.363262
HOME_LON_DEG = 149.165237


class MavClient:
    """A minimal ground station on a real socket: send messages, wait for messages, with
    deadlines only (never a blocking receive without one)."""

    def __init__(self, url: str, sysid: int = GCS_SYSID, compid: int = GCS_COMPID) -> None:
        kind, host, port_text = url.split(":")
        self.kind = kind
        self.address = (host, int(port_text))
        if kind == "tcp":
            self.sock = socket.create_connection(self.address, timeout=2.0)
        else:
            self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.mav = mav.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.mav.robust_parsing = True
        self.received: list[Any] = []

    def send(self, message: Any) -> None:
        data = message.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        if self.kind == "tcp":
            self.sock.sendall(data)
        else:
            self.sock.sendto(data, self.address)

    def _pump(self, wait_s: float) -> list[Any]:
        deadline = time.monotonic() + wait_s
        new: list[Any] = []
        while True:
            try:
                data = self.sock.recv(65536)
            except (BlockingIOError, InterruptedError):
                if time.monotonic() >= deadline:
                    return new
                time.sleep(0.002)
                continue
            if not data:
                return new
            for message in self.mav.parse_buffer(data) or []:
                if not isinstance(message, mav.MAVLink_bad_data):
                    new.append(message)
            if new:
                self.received += new
                return new

    def recv(
        self, kinds: str | tuple[str, ...], timeout_s: float = 3.0,
        condition: Callable[[Any], bool] | None = None,
    ) -> Any | None:
        """The next message of one of ``kinds`` (and matching ``condition``), or None."""
        if isinstance(kinds, str):
            kinds = (kinds,)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for message in self._pump(min(0.05, max(deadline - time.monotonic(), 0.0))):
                if message.get_type() in kinds and (condition is None or condition(message)):
                    return message
        return None

    def collect(self, wait_s: float) -> list[Any]:
        """Everything that arrives within ``wait_s``."""
        deadline = time.monotonic() + wait_s
        got: list[Any] = []
        while time.monotonic() < deadline:
            got += self._pump(min(0.05, max(deadline - time.monotonic(), 0.0)))
        return got

    def wait_text(self, text: str, timeout_s: float = 3.0) -> bool:
        """True once a STATUSTEXT ``text`` has arrived (including earlier ones)."""
        deadline = time.monotonic() + timeout_s
        while text not in self.texts():
            if time.monotonic() >= deadline:
                return False
            self._pump(0.05)
        return True

    def texts(self) -> list[str]:
        return [m.text for m in self.received if m.get_type() == "STATUSTEXT"]

    def command(self, command: int, *params: float, timeout_s: float = 3.0) -> Any | None:
        p = list(params) + [0.0] * (7 - len(params))
        self.send(mav.MAVLink_command_long_message(1, 1, command, 0, *p))
        return self.recv("COMMAND_ACK", timeout_s, lambda m: m.command == command)

    def upload(
        self, items: list[Any], mission_type: int = 0, timeout_s: float = 10.0,
        resend_count_s: float = 1.5,
    ) -> int | None:
        """Upload MISSION_ITEM_INTs answering each request; re-sends the count if nothing
        comes back. Returns the final MISSION_ACK type, or None on timeout."""
        self.send(mav.MAVLink_mission_count_message(1, 1, len(items), mission_type))
        deadline = time.monotonic() + timeout_s
        last_s = time.monotonic()
        while time.monotonic() < deadline:
            message = self.recv(("MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"), 0.2,
                                lambda m: getattr(m, "mission_type", 0) == mission_type)
            if message is None:
                if time.monotonic() - last_s > resend_count_s:
                    self.send(mav.MAVLink_mission_count_message(
                        1, 1, len(items), mission_type))
                    last_s = time.monotonic()
                continue
            last_s = time.monotonic()
            if message.get_type() == "MISSION_ACK":
                if message.type in (mav.MAV_MISSION_INVALID_SEQUENCE,):
                    continue  # not terminal
                return int(message.type)
            self.send(items[message.seq])
        return None

    def download(self, mission_type: int = 0, timeout_s: float = 10.0) -> list[Any] | None:
        """Download with MISSION_REQUEST_INT, retrying each request; None on timeout."""
        deadline = time.monotonic() + timeout_s
        count_message = None
        while count_message is None and time.monotonic() < deadline:
            self.send(mav.MAVLink_mission_request_list_message(1, 1, mission_type))
            count_message = self.recv("MISSION_COUNT", 0.5,
                                      lambda m: m.mission_type == mission_type)
        if count_message is None:
            return None
        got: list[Any] = []
        while len(got) < count_message.count and time.monotonic() < deadline:
            seq = len(got)
            self.send(mav.MAVLink_mission_request_int_message(1, 1, seq, mission_type))
            item = self.recv("MISSION_ITEM_INT", 0.5,
                             lambda m, seq=seq: m.seq == seq and m.mission_type == mission_type)
            if item is not None:
                got.append(item)
        if len(got) < count_message.count:
            return None
        self.send(mav.MAVLink_mission_ack_message(1, 1, 0, mission_type))
        return got

    def close(self) -> None:
        self.sock.close()


def waypoint(seq: int, lat_deg: float, lon_deg: float, alt_m: float = 0.0,
             frame: int = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command: int = 16,
             params: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0),
             mission_type: int = 0) -> Any:
    """A MISSION_ITEM_INT addressed to the rover."""
    return mav.MAVLink_mission_item_int_message(
        1, 1, seq, frame, command, 0, 1, *params,
        round(lat_deg * 1e7), round(lon_deg * 1e7), alt_m, mission_type)


def offset_deg(north_m: float, east_m: float) -> tuple[float, float]:
    """Home plus a small local offset (flat-earth; fine for tests over tens of metres)."""
    import math

    lat = HOME_LAT_DEG + north_m / 111_320.0
    lon = HOME_LON_DEG + east_m / (111_320.0 * math.cos(math.radians(HOME_LAT_DEG)))
    return lat, lon


@pytest.fixture
def start_rover() -> Iterator[Callable[..., SimulatedRover]]:
    """Start rovers on 127.0.0.1 port 0 (``start_rover(speedup=20, ...)``); all are stopped
    at the end of the test, whatever happens."""
    started: list[SimulatedRover] = []
    clients: list[MavClient] = []

    def start(**kwargs: Any) -> SimulatedRover:
        kwargs.setdefault("listen", ["tcp:127.0.0.1:0"])
        kwargs.setdefault("speedup", 10.0)
        kwargs.setdefault("ekf_delay_s", 0.5)
        kwargs.setdefault("boot_s", 0.2)
        # Booted at once, its storage ready: the boot phase has tests of its own.
        kwargs.setdefault("storage_ready_s", 0.0)
        rover = SimulatedRover(SitlConfig(**kwargs))
        started.append(rover)
        rover.start()
        rover.clients = clients  # type: ignore[attr-defined]
        return rover

    try:
        yield start
    finally:
        for client in clients:
            client.close()
        for rover in started:
            rover.stop()


def connect(rover: SimulatedRover, index: int = 0, **kwargs: Any) -> MavClient:
    """A client on the rover's ``index``-th endpoint, closed by the ``start_rover`` fixture."""
    client = MavClient(rover.endpoints[index], **kwargs)
    rover.clients.append(client)  # type: ignore[attr-defined]
    if client.kind != "tcp":
        client.send(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))  # let udpin learn us
    return client
