"""The transfer machine against a tiny fake vehicle over a seeded, lossy, in-memory link.

The fake vehicle is written here from ArduPilot's documented behaviour (and shares no code
with the client's mission model or protocol): it requests items with ``MISSION_REQUEST``
(or ``_INT``), re-requests after 1 s, cancels after 8 s of silence, answers a wrong item with
``INVALID_SEQUENCE`` and an item after the upload with ``ERROR``, stores items as they arrive
(an upload is not atomic) and reads back with ArduPilot's differences. Both sides talk through
pymavlink's real MAVLink 2 codec. Time is simulated: nothing sleeps.
"""

from __future__ import annotations

import heapq
import random
import struct
from dataclasses import dataclass, field

from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from rover_nfs.errors import ErrorKind
from rover_nfs.mission import Mission, MissionItem, MissionType, first_difference
from rover_nfs.protocol import (
    MissionResult,
    MissionTransfer,
    TransferComplete,
    TransferConfig,
    TransferFailed,
)


def f32(value: float) -> float:
    return struct.unpack("<f", struct.pack("<f", value))[0]


def expected_wire(item: MissionItem) -> tuple:
    """What a correct vehicle stores for ``item`` (computed here, independently)."""
    return (item.command, item.frame, f32(item.param1), f32(item.param2), f32(item.param3),
            f32(item.param4), round(item.lat_deg * 1e7), round(item.lon_deg * 1e7),
            f32(item.alt_m))


# -- the fake vehicle -------------------------------------------------------------------------

@dataclass
class Upload:
    mission_type: int
    count: int
    gcs: tuple[int, int]
    next_seq: int = 0
    last_item_s: float = 0.0
    last_request_s: float = 0.0


@dataclass
class FakeVehicle:
    request_kind: str = "MISSION_REQUEST"
    capacity: int = 700
    home: tuple[int, int] = (520000000, 50000000)
    alive: bool = True
    stored: dict[int, list[tuple]] = field(default_factory=lambda: {0: [], 1: [], 2: []})
    upload: Upload | None = None
    current: int = 0
    outbox: list = field(default_factory=list)

    def __post_init__(self) -> None:
        self.mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)

    def _send(self, message) -> None:
        if self.alive:
            self.outbox.append(message.pack(self.mav))

    def _ack(self, gcs: tuple[int, int], result: int, mission_type: int) -> None:
        self._send(mavlink2.MAVLink_mission_ack_message(*gcs, result, mission_type))

    def _request(self, now_s: float) -> None:
        up = self.upload
        cls = mavlink2.MAVLink_mission_request_message if self.request_kind == "MISSION_REQUEST" \
            else mavlink2.MAVLink_mission_request_int_message
        self._send(cls(*up.gcs, up.next_seq, up.mission_type))
        up.last_request_s = now_s

    def next_deadline_s(self) -> float | None:
        if self.upload is None:
            return None
        return min(self.upload.last_request_s + 1.0, self.upload.last_item_s + 8.0)

    def tick(self, now_s: float) -> None:
        up = self.upload
        if up is None:
            return
        if now_s >= up.last_item_s + 8.0:
            self._ack(up.gcs, MissionResult.OPERATION_CANCELLED, up.mission_type)
            self.upload = None
        elif now_s >= up.last_request_s + 1.0:
            self._request(now_s)

    def receive(self, msg, now_s: float) -> None:
        if not self.alive:
            return
        gcs = (msg.get_srcSystem(), msg.get_srcComponent())
        kind = msg.get_type()
        mission_type = getattr(msg, "mission_type", 0)
        if kind == "MISSION_COUNT":
            if self.upload is not None and self.upload.gcs != gcs:
                self._ack(gcs, MissionResult.DENIED, mission_type)
            elif msg.count > self.capacity:
                self._ack(gcs, MissionResult.NO_SPACE, mission_type)
            else:
                del self.stored[mission_type][msg.count:]  # truncated at once, as ArduPilot
                if msg.count == 0:
                    self.upload = None
                    self._ack(gcs, MissionResult.ACCEPTED, mission_type)
                else:
                    self.upload = Upload(mission_type, msg.count, gcs, 0, now_s, now_s)
                    self._request(now_s)
        elif kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            up = self.upload
            if up is None:
                self._ack(gcs, MissionResult.ERROR, mission_type)
            elif msg.seq != up.next_seq:
                self._ack(gcs, MissionResult.INVALID_SEQUENCE, mission_type)
            else:
                entry = (msg.command, msg.frame, msg.param1, msg.param2, msg.param3, msg.param4,
                         msg.x, msg.y, msg.z)
                items = self.stored[up.mission_type]
                if msg.seq < len(items):
                    items[msg.seq] = entry
                else:
                    items.append(entry)
                up.next_seq += 1
                up.last_item_s = now_s
                if up.next_seq == up.count:
                    self.upload = None
                    self._ack(gcs, MissionResult.ACCEPTED, mission_type)
                else:
                    self._request(now_s)
        elif kind == "MISSION_REQUEST_LIST":
            if self.upload is not None:
                self._ack(gcs, MissionResult.DENIED, mission_type)
            else:
                self._send(mavlink2.MAVLink_mission_count_message(
                    *gcs, len(self.stored[mission_type]), mission_type))
        elif kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            items = self.stored[mission_type]
            if self.upload is not None:
                self._ack(gcs, MissionResult.DENIED, mission_type)
            elif msg.seq >= len(items):
                self._ack(gcs, MissionResult.INVALID_SEQUENCE, mission_type)
            else:
                self._send(self._read_back(gcs, msg.seq, mission_type, items[msg.seq]))
        elif kind == "MISSION_CLEAR_ALL":
            ok = self.upload is None
            if ok:
                self.stored[mission_type] = []
            self._ack(gcs, MissionResult.ACCEPTED if ok else MissionResult.ERROR, mission_type)
        elif kind == "COMMAND_LONG" and msg.command == 224:
            seq = int(msg.param1)
            ok = seq < len(self.stored[0])
            self._send(mavlink2.MAVLink_command_ack_message(224, 0 if ok else 2, 0, 0, *gcs))
            if ok:
                self.current = seq
                self._send(mavlink2.MAVLink_mission_current_message(seq))

    def _read_back(self, gcs, seq: int, mission_type: int, entry: tuple):
        command, frame, p1, p2, p3, p4, x, y, z = entry
        if mission_type == 0:
            if seq == 0:  # ArduPilot: seq 0 is the current home
                command, frame, (x, y), z = 16, 0, self.home, 0.0
            frame = {6: 3, 5: 0, 11: 10}.get(frame, frame)
            if command == 16:
                p2 = p3 = p4 = 0.0  # Rover keeps only the delay
            z = int(z * 100) / 100.0  # whole centimetres, truncated
        return mavlink2.MAVLink_mission_item_int_message(
            *gcs, seq, frame, command, 0, 1, p1, p2, p3, p4, x, y, z, mission_type)


# -- the link and the simulation --------------------------------------------------------------

@dataclass
class LossyLink:
    rng: random.Random
    loss: float = 0.0
    duplicate: float = 0.0
    jitter_s: float = 0.0
    delay_s: float = 0.005
    queue: list = field(default_factory=list)
    order: int = 0

    def send(self, data: bytes, now_s: float, to_vehicle: bool) -> None:
        copies = 0 if self.rng.random() < self.loss else 1
        if copies and self.rng.random() < self.duplicate:
            copies = 2
        for _ in range(copies):
            at = now_s + self.delay_s + self.rng.random() * self.jitter_s
            self.order += 1
            heapq.heappush(self.queue, (at, self.order, to_vehicle, data))

    def next_s(self) -> float | None:
        return self.queue[0][0] if self.queue else None


GCS_MAV = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)


def run(transfer: MissionTransfer, vehicle: FakeVehicle, link: LossyLink, start,
        *, limit_s: float = 600.0):
    """Drive both sides until the transfer reports its end; returns (event, events, time)."""
    to_vehicle_parser = mavlink2.MAVLink(None)
    to_gcs_parser = mavlink2.MAVLink(None)
    now = 0.0
    start(now)
    seen = []
    while now < limit_s:
        for message in transfer.messages_to_send():
            link.send(message.pack(GCS_MAV), now, to_vehicle=True)
        for data in vehicle.outbox:
            link.send(data, now, to_vehicle=False)
        vehicle.outbox.clear()
        for event in transfer.events():
            seen.append(event)
            if isinstance(event, (TransferComplete, TransferFailed)):
                return event, seen, now
        candidates = [t for t in (link.next_s(), transfer.next_deadline_s(),
                                  vehicle.next_deadline_s()) if t is not None]
        assert candidates, "nothing left to happen: the transfer would hang"
        now = max(now, min(candidates))
        while link.queue and link.queue[0][0] <= now:
            _, _, to_vehicle, data = heapq.heappop(link.queue)
            parser = to_vehicle_parser if to_vehicle else to_gcs_parser
            for message in parser.parse_buffer(data) or []:
                if to_vehicle:
                    vehicle.receive(message, now)
                else:
                    transfer.receive(message, now)
        transfer.handle_timer(now)
        vehicle.tick(now)
    raise AssertionError(f"no end after {limit_s} s of simulated time")


def route_mission(n: int, mission_type: MissionType = MissionType.MISSION) -> Mission:
    items = [MissionItem.waypoint(52.0 + 1e-5 * i, 5.0 + 3e-5 * i, 0.5 * (i % 4),
                                  hold_s=float(i % 3)) for i in range(n)]
    return Mission(tuple(items), mission_type)


DEFAULT_CONFIG = TransferConfig()


def upload(mission: Mission, vehicle: FakeVehicle, link: LossyLink, config=DEFAULT_CONFIG):
    transfer = MissionTransfer(config, 1, 1)
    return run(transfer, vehicle, link, lambda now: transfer.start_upload(mission, now))


def download(mission_type: MissionType, vehicle: FakeVehicle, link: LossyLink,
             config=DEFAULT_CONFIG, home_seq0: bool = False):
    transfer = MissionTransfer(config, 1, 1)
    return run(transfer, vehicle, link,
               lambda now: transfer.start_download(mission_type, now, home_seq0=home_seq0))


# -- tests ------------------------------------------------------------------------------------

def test_clean_upload_stores_exactly_the_items_and_verifies() -> None:
    mission = route_mission(100)
    mission = Mission(mission.items, home_seq0=True)
    vehicle = FakeVehicle()
    link = LossyLink(random.Random(1))
    done, _, elapsed = upload(mission, vehicle, link)
    assert isinstance(done, TransferComplete) and done.count == 100
    assert vehicle.stored[0] == [expected_wire(i) for i in mission.items]
    assert elapsed < 2.0  # one round trip per item, no resends
    back, _, _ = download(MissionType.MISSION, vehicle, link, home_seq0=True)
    assert isinstance(back, TransferComplete)
    assert first_difference(mission, back.mission) is None
    # A vehicle that stored something else is caught: corrupt one stored latitude.
    vehicle.stored[0][5] = (*vehicle.stored[0][5][:6], vehicle.stored[0][5][6] + 3,
                            *vehicle.stored[0][5][7:])
    back, _, _ = download(MissionType.MISSION, vehicle, link, home_seq0=True)
    difference = first_difference(mission, back.mission)
    assert difference is not None and difference.seq == 5 and difference.field == "lat_deg"


def test_upload_with_request_int_vehicle() -> None:
    mission = route_mission(10)
    vehicle = FakeVehicle(request_kind="MISSION_REQUEST_INT")
    done, _, _ = upload(mission, vehicle, LossyLink(random.Random(2)))
    assert isinstance(done, TransferComplete)
    assert vehicle.stored[0] == [expected_wire(i) for i in mission.items]


def test_fence_and_rally_uploads_are_stored_separately() -> None:
    vehicle = FakeVehicle()
    link = LossyLink(random.Random(3))
    fence, rally = route_mission(7, MissionType.FENCE), route_mission(3, MissionType.RALLY)
    assert isinstance(upload(fence, vehicle, link)[0], TransferComplete)
    assert isinstance(upload(rally, vehicle, link)[0], TransferComplete)
    assert len(vehicle.stored[1]) == 7 and len(vehicle.stored[2]) == 3 and not vehicle.stored[0]
    back, _, _ = download(MissionType.FENCE, vehicle, link)
    assert back.mission.mission_type == MissionType.FENCE and back.count == 7


def test_clear_and_set_current_against_the_vehicle() -> None:
    vehicle = FakeVehicle()
    link = LossyLink(random.Random(4))
    upload(route_mission(5), vehicle, link)
    transfer = MissionTransfer(TransferConfig(), 1, 1)
    done, _, _ = run(transfer, vehicle, link, lambda now: transfer.start_set_current(3, now))
    assert isinstance(done, TransferComplete) and vehicle.current == 3
    done, _, _ = run(transfer, vehicle, link,
                     lambda now: transfer.start_clear(MissionType.MISSION, now))
    assert isinstance(done, TransferComplete) and vehicle.stored[0] == []


def test_capacity_is_reported_as_no_space() -> None:
    done, _, _ = upload(route_mission(20), FakeVehicle(capacity=10), LossyLink(random.Random(5)))
    assert isinstance(done, TransferFailed) and done.result is MissionResult.NO_SPACE
    assert done.error().kind is ErrorKind.VEHICLE_REJECTED


def test_dead_vehicle_times_out_within_the_retry_budget() -> None:
    config = TransferConfig()
    done, _, elapsed = upload(route_mission(3), FakeVehicle(alive=False),
                              LossyLink(random.Random(6)), config)
    assert isinstance(done, TransferFailed) and done.result is MissionResult.TIMEOUT
    assert elapsed == (config.max_retries + 1) * config.operation_timeout_s


def test_vehicle_dying_mid_upload_fails_and_never_claims_success() -> None:
    vehicle = FakeVehicle()
    link = LossyLink(random.Random(7))
    transfer = MissionTransfer(TransferConfig(), 1, 1)
    mission = route_mission(50)

    original_receive = vehicle.receive

    def receive_then_die(message, now_s):
        original_receive(message, now_s)
        if message.get_type() == "MISSION_ITEM_INT" and message.seq == 20:
            vehicle.alive = False

    vehicle.receive = receive_then_die  # type: ignore[method-assign]
    done, events, _ = run(transfer, vehicle, link, lambda now: transfer.start_upload(mission, now))
    assert isinstance(done, TransferFailed) and done.result is MissionResult.TIMEOUT
    assert not any(isinstance(e, TransferComplete) for e in events)


def test_twenty_percent_loss_both_ways_still_uploads_and_verifies_100_items() -> None:
    config = TransferConfig(max_retries=10)  # the setting recommended for lossy links
    for seed in range(5):
        mission = Mission(route_mission(100).items, home_seq0=True)
        vehicle = FakeVehicle()
        link = LossyLink(random.Random(seed), loss=0.2, jitter_s=0.02)
        done, _, _ = upload(mission, vehicle, link, config)
        if isinstance(done, TransferFailed):
            assert done.maybe_completed, done.reason  # only a lost final ACK is acceptable
        back, _, _ = download(MissionType.MISSION, vehicle, link, config, home_seq0=True)
        assert isinstance(back, TransferComplete), back.reason
        assert first_difference(mission, back.mission) is None


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n_items=st.integers(0, 25),
    loss=st.floats(0.0, 0.35),
    duplicate=st.floats(0.0, 0.3),
    jitter_s=st.floats(0.0, 0.4),
    request_kind=st.sampled_from(["MISSION_REQUEST", "MISSION_REQUEST_INT"]),
    mission_type=st.sampled_from(list(MissionType)),
)
def test_upload_completes_with_exactly_the_items_or_fails(
    seed: int, n_items: int, loss: float, duplicate: float, jitter_s: float,
    request_kind: str, mission_type: MissionType,
) -> None:
    mission = route_mission(n_items, mission_type)
    vehicle = FakeVehicle(request_kind=request_kind)
    # Something else was stored before: a failed upload may leave a mix, a success may not.
    vehicle.stored[mission_type] = [(16, 6, 0.0, 0.0, 0.0, 0.0, 1, 1, 0.0)] * 30
    link = LossyLink(random.Random(seed), loss=loss, duplicate=duplicate, jitter_s=jitter_s)
    done, events, _ = upload(mission, vehicle, link)
    assert sum(isinstance(e, (TransferComplete, TransferFailed)) for e in events) == 1
    if isinstance(done, TransferComplete):
        assert vehicle.stored[mission_type] == [expected_wire(i) for i in mission.items]
    else:
        assert done.result in (MissionResult.TIMEOUT, MissionResult.ERROR,
                               MissionResult.OPERATION_CANCELLED), done.reason


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n_items=st.integers(0, 25),
    loss=st.floats(0.0, 0.35),
    duplicate=st.floats(0.0, 0.3),
    jitter_s=st.floats(0.0, 0.4),
)
def test_download_returns_exactly_the_stored_items_or_fails(
    seed: int, n_items: int, loss: float, duplicate: float, jitter_s: float,
) -> None:
    mission = route_mission(n_items, MissionType.FENCE)  # fence: read back unchanged
    vehicle = FakeVehicle()
    vehicle.stored[1] = [expected_wire(i) for i in mission.items]
    link = LossyLink(random.Random(seed), loss=loss, duplicate=duplicate, jitter_s=jitter_s)
    done, _, _ = download(MissionType.FENCE, vehicle, link)
    if isinstance(done, TransferComplete):
        assert [expected_wire(i) for i in done.mission.items] == vehicle.stored[1]
    else:
        assert done.result is MissionResult.TIMEOUT, done.reason
