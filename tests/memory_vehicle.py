"""The simulated rover (``sitl.Vehicle``, sans-I/O) and the ground side in one process, on one
test clock, with no socket and no sleeping: :class:`MemoryConnection` stands where a
pymavlink connection would, so that the link's one loop drives the ground side's machines
against the one vehicle model the project has.

Messages cross as bytes (packed by each side, parsed by the other), as on a wire. Waiting for a
message (``receive(until_s)``) advances the clock to the vehicle's next deadline, lets it work,
and so on until a message arrives or ``until_s`` is reached: simulated minutes take wall
milliseconds.

The test clock is the ground's and the link's (the wall clock of a socket run). The vehicle
lives on it times ``speedup`` (1: the same clock), with its mission protocol's and MAVFTP's
timers on the link's clock, as :class:`sitl.SimulatedRover` runs a sped-up vehicle
(``protocol_clock="wall"``).
"""

from __future__ import annotations

import math
from collections import Counter, deque
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from rover_nfs.link import VehicleLink, find_vehicle
from rover_nfs.link.loop import Heartbeat
from rover_nfs.maps.model import Map
from rover_nfs.protocol.identity import DEFAULT_SOURCE_COMPONENT, DEFAULT_SOURCE_SYSTEM
from sitl.codec import Decoder, Encoder
from sitl.collision import CollisionMonitor
from sitl.faults import FaultConfig, FaultyChannel, unknown_message_reason
from sitl.frames import EnuFrame
from sitl.mission_server import MissionServer, MissionServerConfig, Peer
from sitl.params import ParamStore
from sitl.signing import VehicleSigning
from sitl.signing import signing_timestamp as sitl_signing_timestamp
from sitl.vehicle import Vehicle, VehicleConfig

GROUND = (DEFAULT_SOURCE_SYSTEM, DEFAULT_SOURCE_COMPONENT)


class TestClock:
    """A clock that moves only when told (``now_s`` is what the loop reads)."""

    __test__ = False  # not a test class, for pytest

    def __init__(self, start_s: float = 0.0) -> None:
        self.now_s = start_s
        self.reads = 0

    def __call__(self) -> float:
        self.reads += 1
        return self.now_s

    def advance_to(self, t_s: float) -> None:
        self.now_s = max(self.now_s, t_s)


class _Unsigned:
    """The ``signatures`` of an unsigned link (what ``VehicleLink`` asks of a connection)."""

    key_set = False

    def __init__(self) -> None:
        self.unsigned_by_system: Counter[int] = Counter()

    def failure_hint(self) -> str | None:
        return None


class MemoryConnection:
    """A ground station's connection to ``vehicle``, in memory, on ``clock``; the vehicle runs
    ``speedup`` times as fast as the clock (see the module docstring)."""

    url = "memory:vehicle"

    def __init__(self, vehicle: Vehicle, clock: TestClock, *, speedup: float = 1.0) -> None:
        if not speedup > 0:
            raise ValueError(f"speedup must be positive, got {speedup!r}")
        self.vehicle = vehicle
        self.clock = clock
        self.speedup = float(speedup)
        self.sent: list[Any] = []
        self._ground = mavlink2.MAVLink(None, srcSystem=GROUND[0], srcComponent=GROUND[1])
        self._ground_seq = 0
        self._vehicle_in = Decoder()
        self._vehicle_out = Encoder(vehicle.config.sysid, vehicle.config.compid)
        self._ground_in = mavlink2.MAVLink(None)
        self._inbox: deque[Any] = deque()
        self.signatures = _Unsigned()

    def send(self, message: Any) -> None:
        self.sent.append(message)
        data = message.pack(self._ground)
        self._ground.seq = (self._ground.seq + 1) % 256
        self._hand_over(data, self.clock.now_s)

    def _hand_over(self, data: bytes, now_s: float) -> None:
        """The vehicle reads ``data`` (bytes from the ground) at clock time ``now_s``."""
        for decoded in self._vehicle_in.feed(data):
            self._deliver(self.vehicle.handle(decoded, Peer(0, *GROUND), self.vehicle_s(now_s),
                                              wall_s=now_s))

    def vehicle_s(self, now_s: float) -> float:
        """The vehicle's (simulated) time at clock time ``now_s``."""
        return now_s if self.speedup == 1.0 else now_s * self.speedup

    def _clock_s(self, vehicle_s: float) -> float:
        """The first clock time at which the vehicle's time has reached ``vehicle_s``."""
        if self.speedup == 1.0:
            return vehicle_s
        now_s = vehicle_s / self.speedup
        while now_s * self.speedup < vehicle_s:  # rounding must not leave it short, spinning
            now_s = math.nextafter(now_s, math.inf)
        return now_s

    def _vehicle_due_s(self) -> float:
        """When the vehicle next has work (its physics and telemetry, its transfer timers)."""
        protocol_s = self.vehicle.next_protocol_deadline_s()
        due_s = self._clock_s(self.vehicle.next_deadline_s())
        return due_s if protocol_s is None else min(due_s, protocol_s)

    def _update(self, now_s: float) -> None:
        self._deliver(self.vehicle.update(self.vehicle_s(now_s), wall_s=now_s))

    def prepare(self, message: Any) -> None:
        pass

    def receive(self, until_s: float) -> Any | None:
        while not self._inbox:
            step_s = max(min(self._vehicle_due_s(), until_s), self.clock.now_s)
            self.clock.advance_to(step_s)
            self._update(step_s)
            if step_s >= until_s and not self._inbox:
                return None
        return self._inbox.popleft()

    def _deliver(self, outgoing: list[Any]) -> None:
        for item in outgoing:
            data = self._vehicle_out.encode(item.message)
            for message in self._ground_in.parse_buffer(data) or []:
                self._inbox.append(message)

    def close(self) -> None:
        pass


def memory_vehicle(*, home: tuple[float, float, float] = (-35.363262, 149.165237, 584.0),
                   ekf_delay_s: float = 3.0, params: dict[str, float] | None = None,
                   ftp: bool = True, storage_ready_s: float = 0.0,
                   boot_s: float = 1.0, field_map: Map | None = None,
                   **config: Any) -> Vehicle:
    """A simulated rover in memory; ``ftp=False``: one that ignores MAVFTP;
    ``storage_ready_s``: its mission storage refuses uploads for that long after boot;
    ``field_map``: watched for collisions, as ``SitlConfig.field_map``; ``config``: other
    :class:`sitl.vehicle.VehicleConfig` fields (``arm_refused_s=20.0``)."""
    origin = field_map.origin if field_map is not None else None
    vehicle = Vehicle(VehicleConfig(home_lat_deg=home[0], home_lon_deg=home[1],
                                    home_alt_m=home[2], ekf_delay_s=ekf_delay_s, ftp=ftp,
                                    storage_ready_s=storage_ready_s, boot_s=boot_s, **config),
                      params=ParamStore(overrides=dict(params or {})),
                      missions=MissionServer(MissionServerConfig(sysid=1)),
                      collision=CollisionMonitor(field_map) if field_map is not None else None,
                      collision_frame=(EnuFrame(origin.lat_deg, origin.lon_deg, origin.alt_m)
                                       if origin is not None else None))
    return vehicle


def ground_link(connection: MemoryConnection, *, timeout_s: float = 5.0) -> VehicleLink:
    """The ground side's link over ``connection``, on its clock, as ``rover_nfs.link.connect``
    makes one: the vehicle found by its heartbeat within ``timeout_s``."""
    beat = Heartbeat()
    info = find_vehicle(connection, timeout_s=timeout_s, clock=connection.clock,  # type: ignore[arg-type]
                        heartbeat=beat)
    return VehicleLink(connection, info, clock=connection.clock, heartbeat=beat)  # type: ignore[arg-type]


class LossyMemoryConnection(MemoryConnection):
    """:class:`MemoryConnection` through sitl's own fault model: each direction a seeded
    :class:`sitl.faults.FaultyChannel` (loss, duplication, reordering, latency), optionally
    MAVLink 2 signing on both sides (``signing_key``: 32 bytes), as a signed radio link.

    ``up`` is the ground-to-vehicle direction, ``down`` the other (``None``: as ``up``). The
    channels' times are the test clock's. The vehicle's messages of a type in ``down``'s
    ``drop_types`` never reach the ground, as the socket runtime drops them
    (``dropped_by_type`` counts them). With signing, duplicated and overtaken packets are
    dropped by the receiver's replay check (their timestamp is not newer), as on a real link:
    ``ground_rejected`` counts the vehicle's packets the ground side dropped so.
    """

    def __init__(self, vehicle: Vehicle, clock: TestClock, *, up: FaultConfig,
                 down: FaultConfig | None = None, signing_key: bytes | None = None,
                 unix_time_s: float = 1.8e9, speedup: float = 1.0) -> None:
        super().__init__(vehicle, clock, speedup=speedup)
        down = down if down is not None else up
        self._up: FaultyChannel[bytes] = FaultyChannel(up, 1)
        self._down: FaultyChannel[bytes] = FaultyChannel(down, 2)
        self._drop_types = down.drop_types
        self.dropped_by_type: Counter[str] = Counter()
        self.signing: VehicleSigning | None = None
        if signing_key is not None:
            self.signing = VehicleSigning(signing_key, unix_time_s=unix_time_s)
            self._vehicle_in = Decoder(self.signing.codec())
            self._vehicle_out = Encoder(vehicle.config.sysid, vehicle.config.compid,
                                        mav=self.signing.codec(vehicle.config.sysid,
                                                               vehicle.config.compid))
            for mav in (self._ground, self._ground_in):
                mav.signing.secret_key = bytes(signing_key)
                mav.signing.timestamp = sitl_signing_timestamp(unix_time_s)
            self._ground.signing.sign_outgoing = True
            self._ground.signing.link_id = 1
            self._ground_in.robust_parsing = True  # a bad signature drops, not raises

    @property
    def ground_rejected(self) -> int:
        return int(self._ground_in.signing.reject_count)

    def send(self, message: Any) -> None:
        self.sent.append(message)
        data = message.pack(self._ground)
        self._ground.seq = (self._ground.seq + 1) % 256
        self._up.push(data, len(data), self.clock.now_s)
        self._pump(self.clock.now_s)

    def _pump(self, now_s: float) -> None:
        for data in self._up.pop_due(now_s):
            self._hand_over(data, now_s)
        for data in self._down.pop_due(now_s):
            for message in self._ground_in.parse_buffer(data) or []:
                if not isinstance(message, mavlink2.MAVLink_bad_data):
                    self._inbox.append(message)

    def _deliver(self, outgoing: list[Any]) -> None:
        for item in outgoing:
            kind = item.message.get_type()
            if kind in self._drop_types:
                self.dropped_by_type[kind] += 1
                continue
            data = self._vehicle_out.encode(item.message)
            self._down.push(data, len(data), self.clock.now_s)

    def receive(self, until_s: float) -> Any | None:
        while not self._inbox:
            self._pump(self.clock.now_s)
            if self._inbox:
                break
            due = [t for t in (self._up.next_due_s(), self._down.next_due_s()) if t is not None]
            step_s = max(min([self._vehicle_due_s(), until_s, *due]), self.clock.now_s)
            self.clock.advance_to(step_s)
            self._pump(step_s)
            self._update(step_s)
            self._pump(step_s)
            if step_s >= until_s and not self._inbox:
                return None
        return self._inbox.popleft()


class DroppingMemoryConnection(MemoryConnection):
    """:class:`MemoryConnection` whose vehicle-to-ground direction a test bends as a radio link
    would, while the vehicle goes on as before: a message of a type in ``drop_types`` is lost
    (a set the test may change during a run, named as ``sitl.faults.FaultConfig.drop_types``
    names them for the socket runtime), so is one for which ``lose(message)`` is true, and from
    ``silent_from_s`` on every one is (a radio gone quiet). The ground's messages all arrive;
    ``commands`` keeps each ``COMMAND_LONG`` sent, as (time_s, command, param1, param2).

    A message is judged as it reaches the ground, against the vehicle's state then.
    """

    def __init__(self, vehicle: Vehicle, clock: TestClock) -> None:
        super().__init__(vehicle, clock)
        self.drop_types: set[str] = set()
        self._checked: frozenset[str] = frozenset()
        self.lose: Callable[[Any], bool] | None = None
        self.silent_from_s: float | None = None
        self.commands: list[tuple[float, int, float, float]] = []

    def send(self, message: Any) -> None:
        if message.get_type() == "COMMAND_LONG":
            self.commands.append((self.clock.now_s, int(message.command),
                                  float(message.param1), float(message.param2)))
        super().send(message)

    def receive(self, until_s: float) -> Any | None:
        while True:
            message = super().receive(until_s)
            if message is None or not self._lost(message):
                return message

    def _lost(self, message: Any) -> bool:
        if self.drop_types != self._checked:  # a misspelt name would drop nothing, silently
            for name in self.drop_types - self._checked:
                reason = unknown_message_reason(name)
                if reason is not None:
                    raise ValueError(f"drop_types: {reason}")
            self._checked = frozenset(self.drop_types)
        silent = self.silent_from_s is not None and self.clock.now_s >= self.silent_from_s
        return silent or message.get_type() in self.drop_types or (
            self.lose is not None and self.lose(message))
