"""The mission-transfer machine against the simulated rover's own mission server (``sitl``,
sans-I/O), through sitl's seeded fault-injecting channel, on simulated time.

Both sides are machines and the channel is one too, so a test runs minutes of a lossy radio in
milliseconds without sleeping. The vehicle is the project's one vehicle model, written apart
from the client: it stores items as ArduPilot does (params it does not keep read back as 0,
altitudes in whole centimetres, item 0 as home), so what a test expects it reads back from the
vehicle and compares as the client's verification does (``first_difference``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import Any

from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from rover_nfs.errors import ErrorKind
from rover_nfs.mission import Frame, Mission, MissionItem, MissionType, first_difference
from rover_nfs.protocol import (
    MissionResult,
    MissionTransfer,
    TransferComplete,
    TransferConfig,
    TransferFailed,
)
from rover_nfs.protocol.identity import DEFAULT_SOURCE_COMPONENT, DEFAULT_SOURCE_SYSTEM
from sitl.codec import Encoder
from sitl.faults import FaultConfig, FaultyChannel
from sitl.mission_server import MissionServer, MissionServerConfig, Peer
from sitl.vehicle import Vehicle, VehicleConfig

GROUND = Peer(0, DEFAULT_SOURCE_SYSTEM, DEFAULT_SOURCE_COMPONENT)
HOME = (-35.363262, 149.165237)
Outcome = tuple[TransferComplete | TransferFailed, list[Any], float]


class Side:
    """The vehicle end: a mission server, or a whole simulated vehicle (for set current)."""

    def __init__(self, machine: MissionServer | Vehicle) -> None:
        self.machine = machine
        self.alive = True
        self.encoder = Encoder(1, 1)
        self.on_message: Callable[[Any], None] | None = None
        #: The types of the messages the vehicle sent, in order.
        self.sent_types: list[str] = []

    @property
    def missions(self) -> MissionServer:
        return self.machine.missions if isinstance(self.machine, Vehicle) else self.machine

    def handle(self, message: Any, now_s: float) -> list[bytes]:
        if self.on_message is not None:
            self.on_message(message)
        if not self.alive:
            return []
        return self._encode(self.machine.handle(message, GROUND, now_s))

    def update(self, now_s: float) -> list[bytes]:
        if not self.alive:
            return []
        return self._encode(self.machine.update(now_s))

    def _encode(self, outgoing: list[Any]) -> list[bytes]:
        self.sent_types += [o.message.get_type() for o in outgoing]
        return [self.encoder.encode(o.message) for o in outgoing]

    def next_deadline_s(self) -> float | None:
        if not self.alive:
            return None  # nothing runs on a dead vehicle
        if isinstance(self.machine, Vehicle):
            return min(t for t in (self.machine.next_deadline_s(),
                                   self.machine.next_protocol_deadline_s()) if t is not None)
        return self.machine.next_deadline_s()


def run(transfer: MissionTransfer, side: Side, faults: FaultConfig,
        start: Callable[[float], None], *, limit_s: float = 600.0) -> Outcome:
    """Drive both sides until the transfer reports its end; returns (event, events, time)."""
    up: FaultyChannel[bytes] = FaultyChannel(faults, 1)
    down: FaultyChannel[bytes] = FaultyChannel(faults, 2)
    ground = mavlink2.MAVLink(None, srcSystem=GROUND.sysid, srcComponent=GROUND.compid)
    to_vehicle, to_ground = mavlink2.MAVLink(None), mavlink2.MAVLink(None)
    now = 0.0
    start(now)
    seen: list[Any] = []
    while now < limit_s:
        for message in transfer.messages_to_send():
            data = message.pack(ground)
            up.push(data, len(data), now)
        for event in transfer.events():
            seen.append(event)
            if isinstance(event, (TransferComplete, TransferFailed)):
                return event, seen, now
        candidates = [t for t in (up.next_due_s(), down.next_due_s(), transfer.next_deadline_s(),
                                  side.next_deadline_s()) if t is not None]
        assert candidates, "nothing left to happen: the transfer would hang"
        now = max(now, min(candidates))
        for data in up.pop_due(now):
            for message in to_vehicle.parse_buffer(data) or []:
                for reply in side.handle(message, now):
                    down.push(reply, len(reply), now)
        for data in down.pop_due(now):
            for message in to_ground.parse_buffer(data) or []:
                transfer.receive(message, now)
        transfer.handle_timer(now)
        for reply in side.update(now):
            down.push(reply, len(reply), now)
    raise AssertionError(f"no end after {limit_s} s of simulated time")


def route_mission(n: int, mission_type: MissionType = MissionType.MISSION) -> Mission:
    """``n`` items the vehicle accepts for ``mission_type``: waypoints (home first), fence
    circles, rally points."""
    lat, lon = HOME
    if mission_type is MissionType.FENCE:
        items = [MissionItem(command=mavlink2.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
                             frame=Frame.GLOBAL, param1=2.0 + 0.25 * i,
                             lat_deg=lat + 1e-5 * i, lon_deg=lon) for i in range(n)]
        return Mission(tuple(items), MissionType.FENCE)
    if mission_type is MissionType.RALLY:
        items = [MissionItem(command=mavlink2.MAV_CMD_NAV_RALLY_POINT, lat_deg=lat + 1e-5 * i,
                             lon_deg=lon, alt_m=float(i)) for i in range(n)]
        return Mission(tuple(items), MissionType.RALLY)
    items = [MissionItem.waypoint(lat + 1e-5 * i, lon + 3e-5 * i, 0.5 * (i % 4),
                                  hold_s=float(i % 3)) for i in range(n)]
    return Mission(tuple(items), home_seq0=bool(items))


def server(**config: Any) -> Side:
    return Side(MissionServer(MissionServerConfig(**config)))


def upload(mission: Mission, side: Side, faults: FaultConfig | None = None,
           config: TransferConfig | None = None) -> Outcome:
    transfer = MissionTransfer(config or TransferConfig(), 1, 1)
    return run(transfer, side, faults or FaultConfig(),
               lambda now: transfer.start_upload(mission, now))


def download(mission_type: MissionType, side: Side, faults: FaultConfig | None = None,
             config: TransferConfig | None = None) -> Outcome:
    transfer = MissionTransfer(config or TransferConfig(), 1, 1)
    home_seq0 = mission_type is MissionType.MISSION
    return run(transfer, side, faults or FaultConfig(),
               lambda now: transfer.start_download(mission_type, now, home_seq0=home_seq0))


def read_back(side: Side, mission_type: MissionType) -> Mission:
    """What the vehicle holds, read over a perfect link."""
    done, _, _ = download(mission_type, side)
    assert isinstance(done, TransferComplete) and done.mission is not None
    return done.mission


# -- tests ------------------------------------------------------------------------------------

def test_clean_upload_stores_the_items_and_a_changed_item_is_caught() -> None:
    mission = route_mission(100)
    side = server()
    done, _, elapsed = upload(mission, side)
    assert isinstance(done, TransferComplete) and done.count == 100
    assert elapsed < 0.01  # one exchange per item and no resend (the channel adds no delay)
    assert side.missions.count() == 100
    assert first_difference(mission, read_back(side, MissionType.MISSION)) is None
    # A vehicle that stored something else is caught: change one stored latitude.
    stored = side.missions._items[0]
    stored[5] = replace(stored[5], lat_e7=stored[5].lat_e7 + 3)
    difference = first_difference(mission, read_back(side, MissionType.MISSION))
    assert difference is not None and difference.seq == 5 and difference.field == "lat_deg"


def test_upload_to_a_vehicle_that_requests_with_request_int() -> None:
    mission = route_mission(10)
    side = server(request_int=True)
    done, _, _ = upload(mission, side)
    assert isinstance(done, TransferComplete)
    assert side.sent_types.count("MISSION_REQUEST_INT") == 10
    assert "MISSION_REQUEST" not in side.sent_types
    assert first_difference(mission, read_back(side, MissionType.MISSION)) is None


def test_fence_and_rally_uploads_are_stored_separately() -> None:
    side = server()
    fence, rally = route_mission(7, MissionType.FENCE), route_mission(3, MissionType.RALLY)
    assert isinstance(upload(fence, side)[0], TransferComplete)
    assert isinstance(upload(rally, side)[0], TransferComplete)
    assert side.missions.count(1) == 7 and side.missions.count(2) == 3
    assert side.missions.count(0) == 0
    assert first_difference(fence, read_back(side, MissionType.FENCE)) is None
    assert first_difference(rally, read_back(side, MissionType.RALLY)) is None


def test_clear_and_set_current_against_the_vehicle() -> None:
    vehicle = Vehicle(VehicleConfig(home_lat_deg=HOME[0], home_lon_deg=HOME[1],
                                    storage_ready_s=0.0))
    side = Side(vehicle)
    assert isinstance(upload(route_mission(5), side)[0], TransferComplete)
    transfer = MissionTransfer(TransferConfig(), 1, 1)
    done, _, _ = run(transfer, side, FaultConfig(),
                     lambda now: transfer.start_set_current(3, now))
    assert isinstance(done, TransferComplete) and vehicle.executor.current_index == 3
    done, _, _ = run(transfer, side, FaultConfig(),
                     lambda now: transfer.start_clear(MissionType.MISSION, now))
    assert isinstance(done, TransferComplete) and side.missions.count() == 0


def test_capacity_is_reported_as_no_space() -> None:
    done, _, _ = upload(route_mission(20), server(mission_capacity_items=10))
    assert isinstance(done, TransferFailed) and done.result is MissionResult.NO_SPACE
    assert done.error().kind is ErrorKind.VEHICLE_REJECTED


def test_a_dead_vehicle_times_out_within_the_retry_budget() -> None:
    config = TransferConfig()
    side = server()
    side.alive = False
    done, _, elapsed = upload(route_mission(3), side, config=config)
    assert isinstance(done, TransferFailed) and done.result is MissionResult.TIMEOUT
    assert elapsed == (config.max_retries + 1) * config.operation_timeout_s


def test_a_vehicle_dying_mid_upload_fails_and_never_claims_success() -> None:
    side = server()

    def die_after_item_20(message: Any) -> None:
        if message.get_type() == "MISSION_ITEM_INT" and message.seq == 20:
            side.alive = False

    side.on_message = die_after_item_20
    done, events, _ = upload(route_mission(50), side)
    assert isinstance(done, TransferFailed) and done.result is MissionResult.TIMEOUT
    assert not any(isinstance(e, TransferComplete) for e in events)


def test_twenty_percent_loss_both_ways_still_uploads_and_verifies_100_items() -> None:
    config = TransferConfig(max_retries=10)  # the setting recommended for lossy links
    for seed in range(5):
        mission = route_mission(100)
        side = server()
        faults = FaultConfig(loss=0.2, latency_ms=5.0, reorder=0.05, seed=seed)
        done, _, _ = upload(mission, side, faults, config)
        if isinstance(done, TransferFailed):
            assert done.maybe_completed, done.reason  # only a lost final ACK is acceptable
        back, _, _ = download(MissionType.MISSION, side, faults, config)
        assert isinstance(back, TransferComplete), back.reason
        assert back.mission is not None and first_difference(mission, back.mission) is None


_OLD_ITEMS = 15  # rally points: ArduPilot stores 20 at most


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n_items=st.integers(0, 20),
    loss=st.floats(0.0, 0.35),
    dup=st.floats(0.0, 0.3),
    reorder=st.floats(0.0, 0.3),
    request_int=st.booleans(),
    mission_type=st.sampled_from(list(MissionType)),
)
def test_an_upload_completes_with_exactly_the_items_or_fails(
    seed: int, n_items: int, loss: float, dup: float, reorder: float, request_int: bool,
    mission_type: MissionType,
) -> None:
    side = server(request_int=request_int)
    # Something else was stored before: a failed upload may leave a mix, a success may not.
    old = route_mission(_OLD_ITEMS, mission_type)
    assert isinstance(upload(old, side)[0], TransferComplete)
    mission = route_mission(n_items, mission_type)
    if mission_type is MissionType.MISSION and n_items == 1:
        mission = route_mission(2)  # home alone is not a mission a test can tell apart
    faults = FaultConfig(loss=loss, dup=dup, reorder=reorder, latency_ms=2.0, seed=seed)
    done, events, _ = upload(mission, side, faults)
    assert sum(isinstance(e, (TransferComplete, TransferFailed)) for e in events) == 1
    if isinstance(done, TransferComplete):
        assert first_difference(mission, read_back(side, mission_type)) is None
    else:
        assert done.result in (MissionResult.TIMEOUT, MissionResult.ERROR,
                               MissionResult.OPERATION_CANCELLED), done.reason


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n_items=st.integers(0, 20),
    loss=st.floats(0.0, 0.35),
    dup=st.floats(0.0, 0.3),
    reorder=st.floats(0.0, 0.3),
)
def test_a_download_returns_exactly_the_stored_items_or_fails(
    seed: int, n_items: int, loss: float, dup: float, reorder: float,
) -> None:
    side = server()
    fence = route_mission(n_items, MissionType.FENCE)
    assert isinstance(upload(fence, side)[0], TransferComplete)
    faults = FaultConfig(loss=loss, dup=dup, reorder=reorder, latency_ms=2.0, seed=seed)
    done, _, _ = download(MissionType.FENCE, side, faults)
    if isinstance(done, TransferComplete):
        assert done.mission is not None and first_difference(fence, done.mission) is None
        assert len(done.mission) == side.missions.count(1)
    else:
        assert done.result is MissionResult.TIMEOUT, done.reason
