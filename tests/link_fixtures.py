"""Helpers the link, CLI and signing tests share: a mission in ArduPilot's numbering, transfer
timeouts scaled to a sped-up rover, a closed port, and a UDP relay that loses chosen messages
(a pytest fixture, ``udp_proxy``, that closes every relay it started)."""

from __future__ import annotations

import contextlib
import select
import socket
import threading
from collections.abc import Callable, Iterator
from dataclasses import replace
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav
from sitl_fixtures import HOME_LAT_DEG, HOME_LON_DEG

from rover_nfs.mission import Frame, Mission, MissionItem
from rover_nfs.protocol import FtpConfig, TransferConfig

__all__ = ["UdpProxy", "closed_tcp_port", "drop_first_accepted_ack", "flight_plan",
           "scaled_config", "scaled_ftp_config", "udp_proxy"]


def flight_plan(n_items: int) -> Mission:
    """ArduPilot's numbering: home at seq 0, then waypoints (and a speed change) to n items."""
    home = MissionItem(command=16, frame=Frame.GLOBAL, lat_deg=HOME_LAT_DEG,
                       lon_deg=HOME_LON_DEG, alt_m=584.0)
    items = [home]
    if n_items > 2:
        items.append(MissionItem.change_speed(1.5))
    while len(items) < n_items:
        i = len(items)
        items.append(MissionItem.waypoint(HOME_LAT_DEG + 1.1e-5 * i, HOME_LON_DEG + 3e-6 * i,
                                          0.0, hold_s=float(i % 3)))
    return Mission(tuple(items[:n_items]), home_seq0=True)


def scaled_config(speedup: float, retries: int = 10) -> TransferConfig:
    """The spec's timeouts scaled to a rover whose clock runs ``speedup`` times fast, so that
    ours keep their ratio to its 1 s re-request and 8 s cancel."""
    return TransferConfig(operation_timeout_s=1.5 / speedup, item_timeout_s=0.25 / speedup,
                          max_retries=retries)


def scaled_ftp_config(speedup: float) -> FtpConfig:
    """MAVFTP's default timeouts divided by ``speedup``, as :func:`scaled_config` divides the
    mission protocol's."""
    d = FtpConfig()
    return replace(d, initial_timeout_s=d.initial_timeout_s / speedup,
                   min_timeout_s=d.min_timeout_s / speedup,
                   max_timeout_s=d.max_timeout_s / speedup)


class UdpProxy:
    """A UDP relay between a ground station and the rover's ``udpin`` endpoint that drops the
    rover's messages for which ``drop(message)`` is true. ``url`` is where the ground station
    connects (``udpout:``). Runs a thread until :meth:`close`."""

    def __init__(self, rover_url: str, drop: Callable[[Any], bool]) -> None:
        _, host, port = rover_url.split(":")
        self.rover = (host, int(port))
        self.drop = drop
        self.dropped: list[Any] = []
        self.front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.front.bind(("127.0.0.1", 0))
        self.back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.back.bind(("127.0.0.1", 0))
        self.gcs: tuple[str, int] | None = None
        self.parser = mav.MAVLink(None)
        self.parser.robust_parsing = True
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="udp-proxy", daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        return f"udpout:127.0.0.1:{self.front.getsockname()[1]}"

    def _run(self) -> None:
        while not self._stop.is_set():
            readable, _, _ = select.select([self.front, self.back], [], [], 0.05)
            for sock in readable:
                with contextlib.suppress(OSError):
                    data, address = sock.recvfrom(65536)
                    if sock is self.front:
                        self.gcs = address
                        self.back.sendto(data, self.rover)
                        continue
                    messages = self.parser.parse_buffer(data) or []
                    if any(self.drop(m) for m in messages):
                        self.dropped += messages
                    elif self.gcs is not None:
                        self.front.sendto(data, self.gcs)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.front.close()
        self.back.close()


def drop_first_accepted_ack() -> Callable[[Any], bool]:
    """A ``drop`` that loses the vehicle's first ``MISSION_ACK ACCEPTED``, only that one."""
    state = {"dropped": False}

    def drop(message: Any) -> bool:
        if state["dropped"] or message.get_type() != "MISSION_ACK" or message.type != 0:
            return False
        state["dropped"] = True
        return True

    return drop


@pytest.fixture
def udp_proxy() -> Iterator[Callable[..., UdpProxy]]:
    """Start proxies (``udp_proxy(rover_url, drop)``); every one is closed at the end."""
    proxies: list[UdpProxy] = []

    def start(rover_url: str, drop: Callable[[Any], bool]) -> UdpProxy:
        proxy = UdpProxy(rover_url, drop)
        proxies.append(proxy)
        return proxy

    try:
        yield start
    finally:
        for proxy in proxies:
            proxy.close()


def closed_tcp_port() -> int:
    """A port on 127.0.0.1 that nothing listens on (bound, then released)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])
