"""A second ground station shares the link (``--forward``): it sees the vehicle's messages as
they came, its own reach the vehicle, it can take over, and neither its messages nor the
vehicle's answers to it are taken for ours (our ids differ from QGroundControl's 255/190).

Runs on the in-memory rover go on simulated time, with the second station on a real socket on
127.0.0.1; those with MAVProxy and signing use the simulated rover over TCP.
"""

from __future__ import annotations

import contextlib
import importlib.util
import select
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from memory_vehicle import DroppingMemoryConnection, TestClock, ground_link, memory_vehicle
from pymavlink.dialects.v20 import ardupilotmega as mavlink2
from run_fixtures import rover_on_start
from sitl_fixtures import start_rover  # noqa: F401 (a fixture)

from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.main import main
from rover_nfs.errors import ErrorKind, InputError, LinkError
from rover_nfs.examples import load_example
from rover_nfs.geodesy import LocalFrame
from rover_nfs.link import connect
from rover_nfs.link.forward import (
    BACKLOG_BYTES,
    ForwardingConnection,
    open_forwards,
    parse_forward,
)
from rover_nfs.link.signing import SigningKey
from rover_nfs.protocol.commands import RoverMode, command_long, set_mode_command
from rover_nfs.protocol.exchanges import CapabilityQuery
from rover_nfs.protocol.identity import DEFAULT_SOURCE_COMPONENT, DEFAULT_SOURCE_SYSTEM
from rover_nfs.run import FieldRun
from rover_nfs.run.driver import RunResult
from rover_nfs.run.params import read_params
from sitl.codec import Decoder
from sitl.mission_server import Peer

M = mavlink2
#: QGroundControl's and Mission Planner's ids: the station that would clash with 255/190.
QGC = (255, 190)
US = (DEFAULT_SOURCE_SYSTEM, DEFAULT_SOURCE_COMPONENT)
KEY = bytes(range(32))


class SharedMemoryConnection(DroppingMemoryConnection):
    """The in-memory rover's link, where another station's bytes reach the vehicle with the
    ids they were packed with (ours go as the ground's)."""

    def __init__(self, *args: Any) -> None:
        super().__init__(*args)
        self._others = Decoder()

    def write_bytes(self, packet: bytes) -> None:
        for message in self._others.feed(packet):
            peer = Peer(0, message.get_srcSystem(), message.get_srcComponent())
            self._deliver(self.vehicle.handle(message, peer, self.clock.now_s))

    def fileno(self) -> None:
        return None


class Station:
    """A ground station on UDP 127.0.0.1 (as QGroundControl listening on 14550, ids 255/190):
    keeps what it hears, answers whoever sent to it."""

    def __init__(self, ids: tuple[int, int] = QGC, *, key: bytes | None = None) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.mav = M.MAVLink(None, srcSystem=ids[0], srcComponent=ids[1])
        self.parser = M.MAVLink(None)
        if key is not None:
            self.parser.signing.secret_key = key
        self.parser.robust_parsing = True
        self.heard: list[Any] = []
        self.reply_to: Any = None

    @property
    def url(self) -> str:
        return f"udpout:127.0.0.1:{self.sock.getsockname()[1]}"

    def drain(self) -> list[Any]:
        while True:
            try:
                data, self.reply_to = self.sock.recvfrom(65536)
            except BlockingIOError:
                return self.heard
            self.heard += [m for m in self.parser.parse_buffer(data) or []
                           if m.get_type() != "BAD_DATA"]

    def send(self, message: Any) -> None:
        assert self.reply_to is not None, "nothing heard yet: no address to answer"
        self.sock.sendto(message.pack(self.mav), self.reply_to)

    def of(self, kind: str) -> list[Any]:
        return [m for m in self.drain() if m.get_type() == kind]

    def close(self) -> None:
        self.sock.close()


def pause_until(link: Any, heard: Callable[[], bool], timeout_s: float = 5.0) -> None:
    """Serve ``link`` (and its forwards) until ``heard()``, for at most ``timeout_s``."""
    deadline_s = time.monotonic() + timeout_s
    while not heard() and time.monotonic() < deadline_s:
        link.pause(0.05)


@contextlib.contextmanager
def shared_run(forward_urls: list[str], **run_options: Any
               ) -> Iterator[tuple[FieldRun, SharedMemoryConnection, list[str]]]:
    """A field run of the paper map on the in-memory rover (simulated time), its link with
    ``forward_urls``; yields the run, the rover's link and what the forwards said."""
    map_ = load_example("paper")
    assert map_.origin is not None and map_.start is not None
    lat, lon = LocalFrame(map_.origin).to_latlon(*map_.start)
    clock = TestClock()
    vehicle = memory_vehicle(home=(float(lat), float(lon), map_.origin.alt_m),
                             params={"WP_RADIUS": 1.0})
    memory = SharedMemoryConnection(vehicle, clock)
    said: list[str] = []
    connection = ForwardingConnection(memory, open_forwards(forward_urls), say=said.append)
    link = ground_link(connection)  # type: ignore[arg-type]
    with FieldRun(link, map_, **run_options) as run:
        yield run, memory, said


@dataclass
class SharedRun:
    """How a run with forwards ended: its result, the in-memory rover, what the forwards
    said, and the forwards left at the end."""

    result: RunResult
    vehicle: Any
    said: list[str]
    forwards: list[Any]


def run_shared(forward_urls: list[str], on_tick: Callable[[Any], None]) -> SharedRun:
    """Plan, upload and run the paper map on the in-memory rover with ``forward_urls``,
    ``on_tick`` called with the sequencer on every turn of the run's loop."""
    with shared_run(forward_urls) as (run, memory, said):
        run.plan()
        run.upload()
        result = run.start(on_tick=on_tick)
        forwards = list(run.link.connection.forwards)  # type: ignore[union-attr]
    return SharedRun(result, memory.vehicle, said, forwards)


def test_a_forward_sees_the_vehicles_heartbeats_and_telemetry_during_a_run() -> None:
    station = Station()
    try:
        shared = run_shared([station.url], lambda _sequencer: station.drain())
        assert shared.result.outcome == "complete", shared.result.reason
        heard = station.drain()
        from_vehicle = [m for m in heard if m.get_srcSystem() == 1]
        assert len(from_vehicle) == len(heard)  # ours go to the vehicle only
        beats = [m for m in from_vehicle if m.get_type() == "HEARTBEAT"]
        # It watched the vehicle start up, arm and drive in AUTO.
        assert {m.custom_mode for m in beats} >= {RoverMode.INITIALISING, RoverMode.AUTO}
        assert any(m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED for m in beats)
        assert sum(m.get_type() == "GLOBAL_POSITION_INT" for m in from_vehicle) > 50
        assert any(m.get_type() == "MISSION_ITEM_REACHED" for m in from_vehicle)
        assert shared.said == []
    finally:
        station.close()


def test_the_stations_request_reaches_the_vehicle_and_the_answer_comes_back() -> None:
    station = Station()
    asked: list[float] = []

    def ask(sequencer: Any) -> None:
        station.drain()
        if not asked and sequencer.driving_since_s is not None:
            asked.append(sequencer.state.last_heartbeat_s)
            station.heard.clear()  # our own reads were answered to all: count the station's
            station.send(M.MAVLink_param_request_read_message(1, 1, b"WP_RADIUS", -1))

    try:
        shared = run_shared([station.url], ask)
        assert shared.result.outcome == "complete", shared.result.reason
        values = [m for m in station.of("PARAM_VALUE") if m.param_id == "WP_RADIUS"]
        assert asked and [m.param_value for m in values] == [1.0]
    finally:
        station.close()


def test_the_station_takes_over_and_the_run_ends_as_the_vehicles_own_stop() -> None:
    station = Station()
    sent: list[bool] = []

    def take_over(sequencer: Any) -> None:
        station.drain()
        if not sent and sequencer.driving_since_s is not None:
            sent.append(True)
            station.send(set_mode_command((1, 1), RoverMode.HOLD))

    try:
        shared = run_shared([station.url], take_over)
        result = shared.result
        assert result.outcome == "failed" and result.kind is ErrorKind.VEHICLE_FAULT
        assert "left AUTO by itself: now HOLD" in str(result.reason)
        assert shared.vehicle.mode == RoverMode.HOLD
        # The vehicle acknowledged the station, addressed to it (and ours, to us).
        acks = [m for m in station.of("COMMAND_ACK") if m.command == M.MAV_CMD_DO_SET_MODE]
        assert QGC in {(m.target_system, m.target_component) for m in acks}
    finally:
        station.close()


def test_the_other_stations_answers_do_not_end_our_upload_or_run() -> None:
    # QGroundControl (255/190) asks for the mission while ours is being uploaded (it does on
    # connecting): the vehicle denies it, addressed to 255/190. Then, on every turn of the
    # run, once a (simulated) second, it sends a command the vehicle refuses, and reads the
    # mission's first item.
    station = Station()
    sent_s: list[float] = []

    def interfere(progress: Any) -> None:
        station.drain()
        if progress.operation.value == "upload" and progress.done == 2:
            station.send(M.MAVLink_mission_request_list_message(1, 1, 0))

    def refused_commands(sequencer: Any) -> None:
        station.drain()
        now_s = sequencer.state.last_heartbeat_s or 0.0
        if not sent_s or now_s >= sent_s[-1] + 1.0:
            sent_s.append(now_s)
            station.send(command_long((1, 1), M.MAV_CMD_REQUEST_MESSAGE, 0, 9999.0))
            station.send(M.MAVLink_mission_request_int_message(1, 1, 0, 0))

    try:
        with shared_run([station.url], transfer="mission") as (run, _memory, _said):
            run.plan()
            reports = run.upload(progress=interfere)
            result = run.start(on_tick=refused_commands)
        denied = [m for m in station.of("MISSION_ACK") if m.type == M.MAV_MISSION_DENIED]
        assert denied and {(m.target_system, m.target_component) for m in denied} == {QGC}
        assert reports[0].restarts == 0 and reports[0].acknowledged
        assert result.outcome == "complete", result.reason
        refused = [m for m in station.of("COMMAND_ACK") if m.result == M.MAV_RESULT_FAILED]
        assert refused and {(m.target_system, m.target_component) for m in refused} == {QGC}
    finally:
        station.close()


def test_a_forward_that_dies_mid_run_is_dropped_with_a_warning() -> None:
    server = socket.create_server(("127.0.0.1", 0))
    url = f"tcp:127.0.0.1:{server.getsockname()[1]}"
    accepted: list[socket.socket] = []

    def kill(sequencer: Any) -> None:
        if not accepted:
            accepted.append(server.accept()[0])
        elif sequencer.driving_since_s is not None and accepted[0].fileno() != -1:
            accepted[0].close()  # the station goes

    try:
        shared = run_shared([url], kill)
        assert shared.result.outcome == "complete", shared.result.reason
        assert shared.forwards == []
        said = shared.said
        assert len(said) == 1 and said[0].startswith(f"warning: forward {url} dropped: ")
        assert said[0].endswith("carrying on without it")
    finally:
        server.close()
        for s in accepted:
            s.close()


def test_a_udp_station_that_goes_away_is_said_once_and_sent_to_on() -> None:
    station = Station()
    url = station.url
    gone: list[bool] = []

    def close_it(sequencer: Any) -> None:
        if not gone and sequencer.driving_since_s is not None:
            station.close()
            gone.append(True)

    shared = run_shared([url], close_it)
    assert shared.result.outcome == "complete", shared.result.reason
    assert shared.said == [f"note: forward {url}: nothing listens there (yet); still sending"]
    assert len(shared.forwards) == 1


def test_a_served_forward_takes_stations_as_they_come_and_go() -> None:
    with shared_run(["tcpin:127.0.0.1:0"]) as (run, _memory, said):
        forward = run.link.connection.forwards[0]  # type: ignore[union-attr]
        port = forward.local_address[1]
        parser = M.MAVLink(None)
        for _ in range(2):
            client = socket.create_connection(("127.0.0.1", port), timeout=2.0)
            run.link.pause(2.0)  # simulated seconds: two of the vehicle's heartbeats
            heard = []
            while select.select([client], [], [], 0)[0]:
                heard += parser.parse_buffer(client.recv(65536)) or []
            client.close()
            run.link.pause(0.1)
            assert sum(m.get_type() == "HEARTBEAT" for m in heard) >= 2
        left = run.link.connection.forwards  # type: ignore[union-attr]
    assert len(left) == 1  # still serving
    connected = [s for s in said if s.startswith("note:") and s.endswith(" connected")]
    dropped = [s for s in said if "dropped: the station closed the connection" in s]
    assert len(connected) == 2 and len(dropped) == 2


def test_a_tcp_station_that_stops_reading_is_dropped_not_waited_for() -> None:
    server = socket.socket()
    server.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)  # the station's, when accepted
    server.bind(("127.0.0.1", 0))
    server.listen()
    try:
        (forward,) = open_forwards([f"tcp:127.0.0.1:{server.getsockname()[1]}"])
        station, _ = server.accept()  # it never reads
        packet = bytes(280)  # a long MAVLink 2 packet
        started_s = time.monotonic()
        # The kernel's buffers take some megabytes first on loopback, then the backlog fills.
        for _ in range((64 << 20) // len(packet)):
            forward.deliver(packet)
            if forward.dropped is not None:
                break
        assert forward.dropped is not None and forward.dropped.startswith(
            "it stopped reading (")
        queued_kb = int(forward.dropped.split("(")[1].split()[0])
        assert queued_kb >= BACKLOG_BYTES // 1024
        assert time.monotonic() - started_s < 1.0  # never blocked
        forward.close()
        station.close()
    finally:
        server.close()


def test_the_python_api_takes_our_ids_and_forwards(start_rover: Any) -> None:  # noqa: F811
    rover = start_rover(speedup=20.0)
    station = Station()
    try:
        map_ = load_example("paper")
        with FieldRun.connect(rover.endpoints[0], map_, timeout_s=5.0, source_system=200,
                              forward=[station.url]) as run:
            assert run.link.source == (200, DEFAULT_SOURCE_COMPONENT)
            pause_until(run.link, lambda: any(
                m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1 for m in station.drain()))
        assert any(m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1
                   for m in station.drain())
    finally:
        station.close()


@pytest.mark.parametrize(("to", "asks_the_older_way"), [(QGC, False), (US, True)])
def test_a_refusal_addressed_to_another_station_does_not_steer_our_query(
        to: tuple[int, int], asks_the_older_way: bool) -> None:
    query = CapabilityQuery((1, 1), now_s=0.0, timeout_s=3.0, retry_interval_s=1.0)
    query.messages_to_send()  # the first MAV_CMD_REQUEST_MESSAGE
    refusal = M.MAVLink_command_ack_message(M.MAV_CMD_REQUEST_MESSAGE,
                                            M.MAV_RESULT_UNSUPPORTED, 0, 0, *to)
    query.receive(M.MAVLink(None).decode(bytearray(refusal.pack(M.MAVLink(None, 1, 1)))), 0.1)
    again = [int(m.command) for m in query.messages_to_send()]
    assert again == ([M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES] if asks_the_older_way else [])
    assert query.error is None


# -- opening, and the command line ------------------------------------------------------------


@pytest.mark.parametrize(("url", "why"), [
    ("udpout:127.0.0.1", "expected udpout:HOST:PORT"),
    ("serial:/dev/ttyUSB0:57600", "expected udpout:HOST:PORT"),
    ("udpout:127.0.0.1:0", "the port must be within 1..65535"),
    ("tcp:127.0.0.1:x", "the port must be a number"),
])
def test_a_bad_forward_is_named(url: str, why: str) -> None:
    with pytest.raises(LinkError) as caught:
        parse_forward(url)
    assert str(caught.value).startswith(f"bad forward {url!r}: ") and why in str(caught.value)


def test_a_forward_that_cannot_be_opened_stops_before_the_vehicles_link_is_opened() -> None:
    closed = socket.create_server(("127.0.0.1", 0))
    closed_port = closed.getsockname()[1]
    closed.close()
    vehicle = socket.create_server(("127.0.0.1", 0))  # nobody may connect to it
    busy = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    busy.bind(("127.0.0.1", 0))
    try:
        vehicle_url = f"tcp:127.0.0.1:{vehicle.getsockname()[1]}"
        for bad, why in ((f"tcp:127.0.0.1:{closed_port}", "connection refused"),
                         (f"udp:127.0.0.1:{busy.getsockname()[1]}", "address already in use")):
            with pytest.raises(LinkError) as caught:
                connect(vehicle_url, timeout_s=1.0, forward=["tcpin:127.0.0.1:0", bad])
            assert str(caught.value).startswith(f"cannot open forward {bad}: {why}")
            assert not select.select([vehicle], [], [], 0.05)[0]  # never connected to
    finally:
        vehicle.close()
        busy.close()


def test_our_ids_are_checked() -> None:
    with pytest.raises(InputError, match=r"the source component id must be a whole number "
                                         r"within 1\.\.255 \(got 0\)"):
        connect("tcp:127.0.0.1:1", source_component=0)


def test_the_command_line_refuses_bad_forwards_and_ids(capsys: Any) -> None:
    common = ["run", "example:paper", "--connect", "tcp:127.0.0.1:1"]
    assert main([*common, "--forward", "nope:1"]) == ExitCode.USAGE
    assert "argument --forward: bad forward 'nope:1': expected udpout:HOST:PORT" in \
        capsys.readouterr().err
    assert main([*common, "--source-component", "0"]) == ExitCode.USAGE
    assert "a component id is within 1..255 (got '0')" in capsys.readouterr().err
    closed = socket.create_server(("127.0.0.1", 0))
    port = closed.getsockname()[1]
    closed.close()
    assert main([*common, "--forward", f"tcp:127.0.0.1:{port}"]) == ExitCode.LINK_ERROR
    assert f"cannot open forward tcp:127.0.0.1:{port}: connection refused" in \
        capsys.readouterr().err


def test_the_defaults_are_not_a_common_ground_stations() -> None:
    assert (DEFAULT_SOURCE_SYSTEM, DEFAULT_SOURCE_COMPONENT) == (255, 195)
    assert DEFAULT_SOURCE_COMPONENT not in (190, 230)  # QGC and Mission Planner, MAVProxy


# -- over sockets: our ids on the vehicle's side, signatures, MAVProxy ------------------------


def test_the_vehicle_answers_the_ids_we_are_given(start_rover: Any) -> None:  # noqa: F811
    rover = start_rover(speedup=20.0)
    station = Station()
    try:
        with connect(rover.endpoints[0], timeout_s=5.0, source_system=200, source_component=42,
                     forward=[station.url]) as link:
            read_params(link, ["WP_RADIUS"])
            assert link.capabilities is not None  # MAV_CMD_REQUEST_MESSAGE: acknowledged
            link.pause(0.3)  # the acknowledgement comes after the answer
        acks = station.of("COMMAND_ACK")
        assert acks and {(m.target_system, m.target_component) for m in acks} == {(200, 42)}
    finally:
        station.close()


def test_signed_messages_reach_the_forward_with_their_signatures(start_rover: Any) -> None:  # noqa: F811
    rover = start_rover(speedup=20.0, signing_key=KEY)
    station = Station(key=KEY)
    try:
        with connect(rover.endpoints[0], timeout_s=5.0, signing_key=SigningKey(KEY),
                     forward=[station.url]) as link:
            pause_until(link, lambda: len(station.drain()) >= 50)  # a second of telemetry
        heard = station.drain()
        assert heard and all(m.get_signed() for m in heard)
        assert station.parser.signing.reject_count == 0  # every signature checked out
    finally:
        station.close()


HAVE_MAVPROXY = importlib.util.find_spec("MAVProxy") is not None


@pytest.mark.slow  # MAVProxy takes 2-3 s to start
@pytest.mark.skipif(not HAVE_MAVPROXY, reason="MAVProxy is not installed "
                    "(pip install --no-deps MAVProxy pyserial)")
def test_mavproxy_watches_the_run_through_the_forward_and_takes_over(tmp_path: Path) -> None:
    map_ = load_example("paper")
    lines: list[str] = []
    with rover_on_start(map_, speedup=10.0, ekf_delay_s=0.5) as rover, connect(
            rover.endpoints[0], timeout_s=5.0, forward=["udp:127.0.0.1:0"]) as link:
        port = link.connection.forwards[0].local_address[1]  # type: ignore[union-attr]
        process = subprocess.Popen(
            [sys.executable, "-m", "MAVProxy.mavproxy", f"--master=udpout:127.0.0.1:{port}",
             "--nowait", "--streamrate=-1"], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT, text=True, cwd=tmp_path, bufsize=1)
        assert process.stdin is not None and process.stdout is not None
        reader = threading.Thread(target=lambda: lines.extend(process.stdout), daemon=True)
        reader.start()
        sent: list[float] = []

        def take_over(sequencer: Any) -> None:
            if not sent and sequencer.driving_since_s is not None and any(
                    "AUTO" in line for line in lines):
                sent.append(time.monotonic())
                process.stdin.write("mode HOLD\n")  # type: ignore[union-attr]
                process.stdin.flush()  # type: ignore[union-attr]

        try:
            with FieldRun(link, map_) as run:
                run.plan()
                run.upload()
                deadline_s = time.monotonic() + 20.0
                while not any("Detected vehicle" in line for line in lines) and (
                        time.monotonic() < deadline_s):
                    link.pause(0.1)  # serving the forward while MAVProxy starts
                result = run.start(on_tick=take_over)
            mode = rover.state.mode_name
        finally:
            process.kill()  # it ignores SIGTERM for seconds
            process.wait(timeout=10)
            reader.join(timeout=5)
            process.stdin.close()
            process.stdout.close()
    assert any("Detected vehicle 1:1" in line for line in lines), lines
    assert sent, lines
    assert any("Got COMMAND_ACK: DO_SET_MODE: ACCEPTED" in line for line in lines), lines
    assert result.outcome == "failed" and result.kind is ErrorKind.VEHICLE_FAULT, result
    assert "now HOLD" in str(result.reason) and mode == "HOLD"
