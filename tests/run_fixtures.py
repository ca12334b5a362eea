"""Helpers for end-to-end run tests: a simulated rover standing on a map's start (on sockets, or
in memory on a test clock), a TCP relay that can cut the link, and an independent clearance
check of a driven track."""

from __future__ import annotations

import contextlib
import socket
import threading
from collections.abc import Iterator, Sequence

from memory_vehicle import memory_vehicle
from shapely.geometry import LineString

from rover_nfs.geodesy import LocalFrame
from rover_nfs.maps.model import Map
from sitl import SimulatedRover, SitlConfig
from sitl.vehicle import Vehicle


@contextlib.contextmanager
def rover_on_start(map_: Map, *, speedup: float = 20.0, ekf_delay_s: float = 5.0,
                   wp_radius_m: float = 1.0, listen: tuple[str, ...] = ("tcp:127.0.0.1:0",),
                   **config) -> Iterator[SimulatedRover]:
    """A simulated rover standing on ``map_.start``, watching ``map_`` for collisions."""
    rover = SimulatedRover(SitlConfig(
        listen=listen, home=(*start_home(map_), 0.0),
        speedup=speedup, ekf_delay_s=ekf_delay_s, field_map=map_,
        params={"WP_RADIUS": wp_radius_m}, **config))
    rover.start()
    try:
        yield rover
    finally:
        rover.stop()


def start_home(map_: Map) -> tuple[float, float, float]:
    """Latitude, longitude and altitude of ``map_.start``: where a rover on its start stands."""
    assert map_.origin is not None and map_.start is not None
    lat, lon = LocalFrame(map_.origin).to_latlon(*map_.start)
    return float(lat), float(lon), map_.origin.alt_m


def memory_rover_on_start(map_: Map, *, ekf_delay_s: float = 5.0, wp_radius_m: float = 1.0,
                          storage_ready_s: float = 1.5, **config) -> Vehicle:
    """The simulated rover of :func:`rover_on_start` (its start, EKF delay, ``WP_RADIUS``,
    storage delay and collision monitor), in memory, for a
    :class:`memory_vehicle.MemoryConnection`; ``config``: other ``VehicleConfig`` fields."""
    return memory_vehicle(home=start_home(map_), ekf_delay_s=ekf_delay_s,
                          params={"WP_RADIUS": wp_radius_m}, storage_ready_s=storage_ready_s,
                          field_map=map_, **config)


def closest_approach_m(map_: Map, track_xy: Sequence[tuple[float, float]]) -> float:
    """The smallest distance from the driven track (as a polyline) to any obstacle."""
    path = LineString(track_xy)
    return min(path.distance(o.polygon) for o in map_.obstacles)


class CuttableRelay:
    """A TCP relay on 127.0.0.1 between a ground station and a vehicle; ``cut`` drops all
    traffic both ways until ``restore``, as a radio out of range does."""

    def __init__(self, target_port: int) -> None:
        self.target_port = target_port
        self.cut = threading.Event()
        self._stop = threading.Event()
        self._server = socket.create_server(("127.0.0.1", 0))
        self._server.settimeout(0.2)
        self.port = self._server.getsockname()[1]
        self._threads: list[threading.Thread] = []
        self._sockets: list[socket.socket] = [self._server]
        accept = threading.Thread(target=self._accept, daemon=True)
        accept.start()
        self._threads.append(accept)

    @property
    def url(self) -> str:
        return f"tcp:127.0.0.1:{self.port}"

    def _accept(self) -> None:
        while not self._stop.is_set():
            try:
                client, _ = self._server.accept()
            except OSError:
                continue
            upstream = socket.create_connection(("127.0.0.1", self.target_port), timeout=5)
            for s in (client, upstream):
                s.settimeout(0.2)
                self._sockets.append(s)
            for a, b in ((client, upstream), (upstream, client)):
                t = threading.Thread(target=self._pump, args=(a, b), daemon=True)
                t.start()
                self._threads.append(t)

    def _pump(self, source: socket.socket, sink: socket.socket) -> None:
        while not self._stop.is_set():
            try:
                data = source.recv(4096)
            except TimeoutError:
                continue
            except OSError:
                return
            if not data:
                return
            if not self.cut.is_set():
                with contextlib.suppress(OSError):
                    sink.sendall(data)

    def close(self) -> None:
        self._stop.set()
        for s in self._sockets:
            with contextlib.suppress(OSError):
                s.close()
        for t in self._threads:
            t.join(timeout=2)
