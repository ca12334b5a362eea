"""The runtime: sockets, the fault-injecting link and the clock around a :class:`Vehicle`.

:class:`SimulatedRover` runs one selector loop in a background thread. Each turn it advances
the vehicle to the clock's time, moves packets through each connection's fault channels,
and sleeps until the next socket event, vehicle deadline or packet delivery. The vehicle is a
sans-I/O machine (:mod:`sitl.vehicle`); everything that touches a socket is here.

Two clocks: the vehicle lives on simulated time (the :class:`~sitl.clock.SimClock`, sped up
by ``speedup``), the link on wall time (the radio and the ground station at its other end
are real). The mission protocol's timers (re-request after 1 s, cancel after 8 s) run on the
link's clock by default (``SitlConfig.protocol_clock="wall"``), as on a real vehicle talking
to a real ground station, so a sped-up rover does not give up on an upload that a ground
station paces in real time. ``protocol_clock="simulated"`` runs them on simulated time, as
ArduPilot SITL does under ``--speedup`` (its ``AP_HAL::millis()`` is the simulation's clock).
MAVFTP's timers (the session timeout, the pacing of bursts) run on the same clock.

Every message passes the fault channels, MAVFTP's as much as the rest; with a ``baud`` the
FTP server paces its bursts as ArduPilot does on a radio without flow control.

A ``pty`` listen address serves on a pseudo-terminal instead of a socket (:mod:`sitl.pty_link`):
a serial device for the ground station, paced at its baud rate, with the ground radio's
``RADIO_STATUS`` inserted; :meth:`SimulatedRover.unplug` and :meth:`SimulatedRover.replug`
take the device away and bring it back, as a USB radio pulled out and plugged in again.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import selectors
import socket
import threading
import time
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import TracebackType

from rover_nfs.maps.model import Map
from sitl.clock import RealClock, SimClock
from sitl.codec import Decoder, Encoder, MavMessage
from sitl.collision import CollisionEvent, CollisionMonitor
from sitl.faults import FaultConfig, FaultyChannel
from sitl.frames import EnuFrame
from sitl.ftp_server import FtpServerConfig
from sitl.mission_items import FENCE, MISSION, RALLY, StoredItem
from sitl.mission_server import MissionServer, MissionServerConfig, Outgoing, Peer
from sitl.params import ParamStore, check_param_name
from sitl.pty_link import PtyConnection, PtyPort, RadioReports, parse_pty
from sitl.signing import KEY_BYTES, VehicleSigning
from sitl.transport import Connection, Listener, parse_endpoint
from sitl.vehicle import MODE_NAMES, Vehicle, VehicleConfig

__all__ = ["DEFAULT_HOME", "PROTOCOL_CLOCKS", "RoverState", "SimulatedRover", "SitlConfig",
           "arm_refused_reason_problem", "home_problem"]

#: select(2)'s FD_SETSIZE on Linux and macOS.
_SELECT_FD_LIMIT = 1024

log = logging.getLogger("sitl")

#: ArduPilot SITL's default location (CMAC, Canberra): lat, lon, alt above MSL, heading.
DEFAULT_HOME = (-35.363262, 149.165237, 584.0, 353.0)

#: What the mission protocol's timers can run on (see :attr:`SitlConfig.protocol_clock`).
PROTOCOL_CLOCKS = ("wall", "simulated")

#: Altitudes a home may have, metres above mean sea level: the Dead Sea shore to above the
#: highest roads; anything outside is a typo (or a value in feet, or an ellipsoid height).
HOME_ALT_RANGE_M = (-500.0, 9000.0)


#: STATUSTEXT holds 50 characters; "Arm: " takes 5 of them.
ARM_REFUSED_REASON_MAX = 45


def arm_refused_reason_problem(text: str) -> str | None:
    """What is wrong with a not-ready reason (empty, not ASCII, too long); ``None``: fine."""
    if not text.strip():
        return "must not be empty"
    if not text.isascii() or not text.isprintable():
        return f"must be printable ASCII (a STATUSTEXT), got {text!r}"
    if len(text) > ARM_REFUSED_REASON_MAX:
        return (f"must fit a STATUSTEXT after \"Arm: \" ({ARM_REFUSED_REASON_MAX} characters), "
                f"got {len(text)}")
    return None


def home_problem(home: Sequence[float]) -> str | None:
    """What is wrong with a home (lat °, lon °, alt m above MSL, heading °); ``None``: fine."""
    if len(home) != 4:
        return f"home must be (lat, lon, alt, heading), got {tuple(home)!r}"
    lat, lon, alt, heading = home
    if not all(math.isfinite(v) for v in home):
        return f"home values must be finite numbers, got {tuple(home)!r}"
    if not -90.0 <= lat <= 90.0:
        return f"latitude must be within -90..90 degrees, got {lat:g} (latitude comes first)"
    if not -180.0 <= lon <= 180.0:
        return f"longitude must be within -180..180 degrees, got {lon:g}"
    low_m, high_m = HOME_ALT_RANGE_M
    if not low_m <= alt <= high_m:
        return (f"altitude must be within {low_m:g}..{high_m:g} m above mean sea level, "
                f"got {alt:g}")
    if not 0.0 <= heading <= 360.0:
        return f"heading must be within 0..360 degrees, got {heading:g}"
    return None


@dataclass(frozen=True)
class SitlConfig:
    """Everything a simulated rover is started with (the CLI options, as fields)."""

    listen: Sequence[str] = ("tcp:127.0.0.1:5760",)
    """Endpoints to serve (``tcp:``, ``udp:``/``udpin:``, ``udpout:``); port 0 picks a free one.
    ``pty``, ``pty:BAUD`` or ``pty:BAUD:LINK``: a serial device (a pseudo-terminal, see
    :mod:`sitl.pty_link`), its name in :attr:`SimulatedRover.serial_devices`."""
    home: tuple[float, float, float, float] = DEFAULT_HOME
    """Start and home: latitude °, longitude °, altitude m above MSL, heading °."""
    speedup: float = 1.0
    """Simulated seconds per wall second (ignored when ``clock`` is given)."""
    clock: SimClock | None = None
    """A clock to run on instead of ``RealClock(speedup)`` (e.g. :class:`sitl.ManualClock`)."""
    ekf_delay_s: float = 3.0
    """Simulated seconds until the EKF has a position (AUTO refused until then)."""
    boot_s: float = 1.0
    """Simulated seconds of custom mode 16 (initialising) after start."""
    request_int: bool = False
    """Request upload items with MISSION_REQUEST_INT instead of ArduPilot's MISSION_REQUEST."""
    faults: FaultConfig = field(default_factory=FaultConfig)
    """What the link does to packets, both directions."""
    field_map: Map | None = None
    """Map for the collision monitor (local metres; its origin, or home if it has none)."""
    summary_path: str | None = None
    """Write the JSON run summary here when stopped."""
    params: Mapping[str, float] = field(default_factory=dict)
    """Parameter values to start with, e.g. ``{"WP_RADIUS": 1.0}``."""
    mission_capacity_items: int = 655
    """Mission storage (home included); larger counts get NO_SPACE."""
    sysid: int = 1
    """MAVLink system id of the vehicle."""
    signing_key: bytes | None = field(default=None, repr=False)
    """MAVLink 2 signing key (32 bytes; see :mod:`sitl.signing`): sign everything sent, drop
    what arrives unsigned or wrongly signed. Never shown in the repr."""
    reboot_s: float = 2.0
    """Simulated seconds a rebooting vehicle is silent before it boots again."""
    reboot_after_items: int | None = None
    """Reboot once, when this many items of a mission upload have been stored (a scripted
    mid-transfer reboot; :meth:`SimulatedRover.schedule_reboot` arms it again)."""
    protocol_clock: str = "wall"
    """What the mission protocol's timers (re-request 1 s, cancel 8 s) run on: ``"wall"``,
    the link's time, as a real vehicle with a real ground station; or ``"simulated"``, the
    vehicle's sped-up time, as ArduPilot SITL under ``--speedup``. MAVFTP's timers too."""
    ftp: bool = True
    """Serve MAVFTP and the ``@MISSION`` files (:mod:`sitl.ftp_server`); False: a vehicle
    without FTP, which ignores ``FILE_TRANSFER_PROTOCOL`` and does not advertise it."""
    storage_ready_s: float = 1.5
    """Simulated seconds after each boot before the mission storage has room: until then a
    ``MISSION_COUNT`` gets NO_SPACE ("Only 0 items are supported") and an FTP mission file
    leaves home alone, as ArduPilot's first 1.5 s or so; 0: no such phase."""
    arm_refused_s: float = 0.0
    """Simulated seconds after each boot during which arming is refused with STATUSTEXT
    "Arm: ``arm_refused_reason``" and ``COMMAND_ACK`` FAILED, as ArduPilot while its IMUs
    settle (Rover SITL: about 24 s); 0: no such phase."""
    arm_refused_reason: str = "Accels/Gyros inconsistent"
    """The reason the not-ready phase gives (ASCII, at most 45 characters)."""

    def __post_init__(self) -> None:
        if isinstance(self.listen, str):
            object.__setattr__(self, "listen", (self.listen,))
        object.__setattr__(self, "listen", tuple(self.listen))
        if not self.listen:
            raise ValueError("at least one listen endpoint is needed")
        for text in self.listen:
            if parse_pty(text) is None:
                parse_endpoint(text)  # fail early, with the reason
        problem = home_problem(self.home)
        if problem is not None:
            raise ValueError(problem)
        object.__setattr__(self, "home", tuple(float(v) for v in self.home))
        if not self.speedup > 0:
            raise ValueError(f"speedup must be positive, got {self.speedup!r}")
        if self.signing_key is not None and len(self.signing_key) != KEY_BYTES:
            raise ValueError(f"signing_key must be {KEY_BYTES} bytes, "
                             f"got {len(self.signing_key)}")
        if not self.reboot_s >= 0:
            raise ValueError(f"reboot_s must not be negative, got {self.reboot_s!r}")
        if not (math.isfinite(self.storage_ready_s) and self.storage_ready_s >= 0):
            raise ValueError(
                f"storage_ready_s must be a number >= 0, got {self.storage_ready_s!r}")
        if not (math.isfinite(self.arm_refused_s) and self.arm_refused_s >= 0):
            raise ValueError(
                f"arm_refused_s must be a number >= 0, got {self.arm_refused_s!r}")
        problem = arm_refused_reason_problem(self.arm_refused_reason)
        if problem is not None:
            raise ValueError(f"arm_refused_reason: {problem}")
        if self.reboot_after_items is not None and self.reboot_after_items < 0:
            raise ValueError(
                f"reboot_after_items must not be negative, got {self.reboot_after_items!r}")
        if self.protocol_clock not in PROTOCOL_CLOCKS:
            raise ValueError(f"protocol_clock must be one of {', '.join(PROTOCOL_CLOCKS)}, "
                             f"got {self.protocol_clock!r}")
        object.__setattr__(self, "params", dict(self.params))
        for name in self.params:
            check_param_name(name)


@dataclass(frozen=True)
class RoverState:
    """A consistent snapshot of the simulated rover, for tests and monitors."""

    time_s: float
    mode: int
    mode_name: str
    armed: bool
    ekf_ready: bool
    lat_deg: float
    lon_deg: float
    x_east_m: float
    y_north_m: float
    heading_deg: float
    speed_m_s: float
    mission_items: tuple[StoredItem, ...]
    fence_items: tuple[StoredItem, ...]
    rally_items: tuple[StoredItem, ...]
    mission_current: int
    mission_running: bool
    mission_complete: bool
    uploading: bool
    reached: tuple[int, ...]
    statustexts: tuple[tuple[float, str], ...]
    collisions: tuple[CollisionEvent, ...]
    fence_breaches: tuple[tuple[float, str], ...]
    track: tuple[tuple[float, float, float], ...]  #: (t_s, x_m, y_m) in the map frame
    params: Mapping[str, float]
    connections: int
    reboots: int = 0  #: how many times the vehicle has rebooted
    wheels_blocked: bool = False  #: see :meth:`SimulatedRover.set_wheels_blocked`


@dataclass
class _Link:
    connection: Connection | PtyConnection
    decoder: Decoder
    inbound: FaultyChannel[MavMessage]
    outbound: FaultyChannel[bytes]
    radio: RadioReports | None = None  #: a serial link's ground radio


class SimulatedRover:
    """A simulated ArduPilot Rover serving MAVLink on sockets, in a background thread.

    Use it as a context manager, or call :meth:`start` and :meth:`stop` (idempotent).
    """

    def __init__(self, config: SitlConfig | None = None) -> None:
        self.config = c = config or SitlConfig()
        self.clock: SimClock = c.clock if c.clock is not None else RealClock(c.speedup)
        lat, lon, alt, heading = c.home
        self.params = ParamStore(overrides=dict(c.params))
        self.params.set("SYSID_THISMAV", c.sysid)
        self.missions = MissionServer(MissionServerConfig(
            sysid=c.sysid, request_int=c.request_int,
            mission_capacity_items=c.mission_capacity_items,
        ))
        field_map = c.field_map if c.field_map is not None else Map()
        self.collision = CollisionMonitor(field_map)
        origin = field_map.origin
        map_frame = (EnuFrame(origin.lat_deg, origin.lon_deg, origin.alt_m)
                     if origin is not None else None)
        # A radio without flow control makes ArduPilot pace FTP bursts to a third of it.
        link_bytes_per_s = c.faults.baud / 10.0 if c.faults.baud is not None else None
        self.vehicle = Vehicle(
            VehicleConfig(home_lat_deg=lat, home_lon_deg=lon, home_alt_m=alt,
                          home_heading_deg=heading, sysid=c.sysid,
                          boot_s=c.boot_s, ekf_delay_s=c.ekf_delay_s, reboot_s=c.reboot_s,
                          ftp=c.ftp, storage_ready_s=c.storage_ready_s,
                          arm_refused_s=c.arm_refused_s,
                          arm_refused_reason=c.arm_refused_reason),
            params=self.params, missions=self.missions, collision=self.collision,
            collision_frame=map_frame, start_s=self.clock.now_s(),
            ftp_config=FtpServerConfig(link_bytes_per_s=link_bytes_per_s),
        )
        self.vehicle.reboot_after_items = c.reboot_after_items
        #: The key and signing state of every connection (``signing.rejected`` counts drops).
        self.signing = VehicleSigning(c.signing_key, unix_time_s=time.time())
        self._encoder = Encoder(c.sysid, 1, mav=self.signing.codec(c.sysid, 1))
        self._lock = threading.RLock()
        self._listeners: list[Listener | PtyPort] = []
        #: Work for the loop's thread (unplugging a pty), each with the event it sets when done.
        self._loop_calls: list[tuple[Callable[[], object], threading.Event]] = []
        self._links: dict[int, _Link] = {}
        self._selector: selectors.BaseSelector | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._wake_r: socket.socket | None = None
        self._wake_w: socket.socket | None = None
        self._stopped = False
        self.error: BaseException | None = None
        #: Messages the link dropped by type (``FaultConfig.drop_types``), by name.
        self.dropped_by_type: Counter[str] = Counter()
        self._drop_types = c.faults.drop_types

    # -- lifecycle ------------------------------------------------------------------------

    def __enter__(self) -> SimulatedRover:
        self.start()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()

    def start(self) -> SimulatedRover:
        """Bind every endpoint and start the loop thread; returns self."""
        if self._thread is not None:
            return self
        try:
            for text in self.config.listen:
                pty = parse_pty(text)
                if pty is not None and pty.baud is None:  # paced at --baud, if given
                    pty = replace(pty, baud=self.config.faults.baud)
                self._listeners.append(Listener(parse_endpoint(text)) if pty is None
                                       else PtyPort(pty))
        except OSError:
            for listener in self._listeners:
                listener.close()
            self._listeners.clear()
            raise
        self._selector = selectors.SelectSelector()
        self._wake_r, self._wake_w = socket.socketpair()
        self._wake_r.setblocking(False)
        self._register(self._wake_r, None)
        for listener in self._listeners:
            if isinstance(listener, PtyPort):
                self._add_pty_link(listener)
            elif listener.connection is not None:
                self._add_link(listener.connection)
            else:
                self._register(listener.sock, listener)
        self._thread = threading.Thread(target=self._run, name="sitl-rover", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop the thread, close every socket, write the summary if asked; idempotent."""
        if self._stopped:
            return
        self._stopped = True
        self._stop.set()
        if self._wake_w is not None:
            with contextlib.suppress(OSError):
                self._wake_w.send(b"x")
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        for link in list(self._links.values()):
            link.connection.close()
        self._links.clear()
        for listener in self._listeners:
            listener.close()
        for sock in (self._wake_r, self._wake_w):
            if sock is not None:
                sock.close()
        if self._selector is not None:
            self._selector.close()
        if self.config.summary_path:
            self.write_summary(self.config.summary_path)

    @property
    def endpoints(self) -> list[str]:
        """The endpoints being served, with the real ports (``tcp:127.0.0.1:40123``); a serial
        device as a ground station's connection string (``/dev/pts/3,57600``)."""
        return [listener.url for listener in self._listeners]

    @property
    def serial_devices(self) -> list[str]:
        """The serial devices (pseudo-terminals) served, in the order of their ``pty`` listen
        addresses: the device a ground station opens (its symbolic link, if it has one)."""
        return [listener.name for listener in self._listeners if isinstance(listener, PtyPort)]

    def unplug(self, index: int = 0) -> None:
        """Take serial device ``index`` away, as a USB radio pulled out: the pseudo-terminal
        closes and its device disappears (and its symbolic link, if it has one); what the
        vehicle sends meanwhile is lost. :meth:`replug` brings it back."""
        pty = self._pty(index)

        def pull() -> None:
            self._drop_link(pty.connection.id)
            pty.close()

        self._in_loop(pull)

    def replug(self, index: int = 0, *, link: str | None = None) -> str:
        """Bring serial device ``index`` back: a new pseudo-terminal (the kernel may give it
        the old name or another), its symbolic link pointed at it again, or ``link`` made
        instead (a device back under another name). Returns its connection string."""
        old = self._pty(index)

        def plug() -> None:
            if not old.connection.closed:
                self._drop_link(old.connection.id)
                old.close()
            new = PtyPort(old.spec, link=link)
            self._listeners[self._listeners.index(old)] = new
            self._add_pty_link(new)

        self._in_loop(plug)
        return self._pty(index).url

    def _pty(self, index: int) -> PtyPort:
        ptys = [listener for listener in self._listeners if isinstance(listener, PtyPort)]
        if not 0 <= index < len(ptys):
            raise ValueError(f"no serial device {index}: the rover serves {len(ptys)}")
        return ptys[index]

    def _in_loop(self, call: Callable[[], object]) -> None:
        """Run ``call`` in the loop's thread (its selector is not to be changed under it) and
        wait for it; at once when the loop does not run."""
        if self._thread is None or not self._thread.is_alive():
            with self._lock:
                call()
            return
        done = threading.Event()
        with self._lock:
            self._loop_calls.append((call, done))
        self._wake()
        if not done.wait(5.0):
            raise TimeoutError("the simulated rover's loop did not answer")

    # -- API for tests and monitors -------------------------------------------------------

    @property
    def state(self) -> RoverState:
        """A consistent snapshot of the rover now."""
        with self._lock:
            v = self.vehicle
            pose = v.unicycle.pose
            lat, lon = v.position_deg()
            return RoverState(
                time_s=self.clock.now_s() - v._start_s,
                mode=v.mode, mode_name=MODE_NAMES.get(v.mode, str(v.mode)),
                armed=v.armed, ekf_ready=v.ekf_ready, lat_deg=lat, lon_deg=lon,
                x_east_m=pose.x_east_m, y_north_m=pose.y_north_m,
                heading_deg=pose.heading_deg, speed_m_s=pose.speed_m_s,
                mission_items=self.missions.items(MISSION),
                fence_items=self.missions.items(FENCE),
                rally_items=self.missions.items(RALLY),
                mission_current=v.executor.current_index,
                mission_running=v.executor.running, mission_complete=v.executor.complete,
                uploading=any(self.missions.uploading(t) for t in (MISSION, FENCE, RALLY)),
                reached=tuple(v.events.reached),
                statustexts=tuple(v.events.statustexts),
                collisions=tuple(v.events.collisions),
                fence_breaches=tuple(v.events.fence_breaches),
                track=tuple(self.collision.track),
                params=self.params.as_dict(),
                connections=sum(1 for link in self._links.values()
                                if not link.connection.closed),
                reboots=v.reboots,
                wheels_blocked=v.wheels_blocked,
            )

    def wait_for(
        self, predicate: Callable[[RoverState], bool], timeout_s: float = 10.0,
        poll_s: float = 0.01,
    ) -> RoverState:
        """Wait (wall time) until ``predicate(state)``; TimeoutError with the last state."""
        deadline = time.monotonic() + timeout_s
        while True:
            state = self.state
            if predicate(state):
                return state
            if self.error is not None:
                raise RuntimeError("the simulated rover's loop failed") from self.error
            if time.monotonic() >= deadline:
                raise TimeoutError(
                    f"condition not met within {timeout_s} s; last state: mode "
                    f"{state.mode_name}, armed {state.armed}, ekf {state.ekf_ready}, "
                    f"current {state.mission_current}, t {state.time_s:.1f} s"
                )
            time.sleep(poll_s)

    def reboot(self) -> None:
        """Reboot the vehicle now, as ArduPilot after a power cycle (see
        :meth:`sitl.vehicle.Vehicle.reboot`): silent for ``reboot_s``, then the boot sequence
        again; an upload in progress is forgotten with what it had written so far.

        Connections stay open. The socket stands for the ground station's radio (or the
        serial/UDP link of a companion computer), and that link does not break when the
        autopilot behind it restarts: the ground station sees silence, then heartbeats
        again. Packets already on the link are still delivered; those arriving while the
        vehicle is down are lost.
        """
        with self._lock:
            self.vehicle.reboot(self.clock.now_s())
        self._wake()

    def schedule_reboot(self, after_items: int | None) -> None:
        """Reboot once, as soon as ``after_items`` items of a mission upload have been
        stored (``0``: just after its ``MISSION_COUNT``; ``None``: disarm), or as many items
        of a ``mission.dat`` written over MAVFTP received (at least one). The trigger stays
        armed until an upload reaches it."""
        if after_items is not None and after_items < 0:
            raise ValueError(f"after_items must not be negative, got {after_items!r}")
        with self._lock:
            self.vehicle.reboot_after_items = after_items

    def set_drop_types(self, names: frozenset[str] | set[str] | tuple[str, ...]) -> None:
        """From now on lose every message of these types on the way to the ground (replacing
        ``FaultConfig.drop_types``): e.g. the end of a mission's reports, and only those."""
        checked = replace(self.config.faults, drop_types=frozenset(names)).drop_types
        with self._lock:
            self._drop_types = checked

    def set_wheels_blocked(self, blocked: bool) -> None:
        """Block the wheels (``True``) or free them: a stalled rover.

        While blocked the rover cannot move (speed 0, position and heading fixed) but its
        autopilot carries on: it stays in its mode (AUTO stays AUTO, armed) and reports what
        it sees, a position that makes no progress. Freed, it drives on from where it is.
        """
        with self._lock:
            self.vehicle.wheels_blocked = bool(blocked)
        self._wake()

    def _wake(self) -> None:
        """Make the loop recompute its sleep (its deadline may have moved)."""
        if self._wake_w is not None and not self._stopped:
            with contextlib.suppress(OSError):
                self._wake_w.send(b"x")

    def set_param(self, name: str, value: float) -> float:
        """Set a parameter directly (not over MAVLink); returns the stored value."""
        with self._lock:
            return self.params.set(name, value)

    def summary(self) -> dict[str, object]:
        """The run summary: collisions, driven track, reached waypoints, texts, breaches."""
        with self._lock:
            data = self.collision.summary()
            v = self.vehicle
            data.update({
                "home": {"lat_deg": self.config.home[0], "lon_deg": self.config.home[1],
                         "alt_m": self.config.home[2]},
                "duration_s": self.clock.now_s() - v._start_s,
                "reached": list(v.events.reached),
                "mission_complete": v.executor.complete,
                "fence_breaches": [{"t_s": t, "fence": f} for t, f in v.events.fence_breaches],
                "statustexts": [{"t_s": t, "text": s} for t, s in v.events.statustexts],
            })
            return data

    def write_summary(self, path: str | Path) -> None:
        """Write :meth:`summary` as JSON."""
        Path(path).write_text(json.dumps(self.summary(), indent=2) + "\n", encoding="utf-8")

    # -- the loop -------------------------------------------------------------------------

    def _add_link(self, connection: Connection | PtyConnection,
                  faults: FaultConfig | None = None) -> _Link:
        assert self._selector is not None
        seed_base = connection.id * 2
        faults = faults if faults is not None else self.config.faults
        link = self._links[connection.id] = _Link(
            connection, Decoder(self.signing.codec()),
            FaultyChannel(faults, seed_base), FaultyChannel(faults, seed_base + 1),
        )
        self._register(connection, connection)
        return link

    def _add_pty_link(self, pty: PtyPort) -> None:
        faults = pty.faults(self.config.faults)
        self._add_link(pty.connection, faults).radio = RadioReports(faults)

    def _register(self, sock: socket.socket | Connection | PtyConnection, data: object) -> None:
        """Watch ``sock`` for reading.

        The loop waits with select(2), whose timeout has microsecond resolution: epoll and poll
        take whole milliseconds, and epoll woke about 2 ms late on an 8 ms wait on Linux, which
        would make the radio model deliver every packet late (a 57600-baud exchange takes about
        11 ms). select only takes descriptors below ``FD_SETSIZE``; a process with more files
        open than that gets the platform's default selector instead.
        """
        assert self._selector is not None
        if (isinstance(self._selector, selectors.SelectSelector)
                and sock.fileno() >= _SELECT_FD_LIMIT):
            fallback = selectors.DefaultSelector()
            for key in self._selector.get_map().values():
                fallback.register(key.fileobj, key.events, key.data)
            self._selector.close()
            self._selector = fallback
        self._selector.register(sock, selectors.EVENT_READ, data)

    def _drop_link(self, link_id: int) -> None:
        link = self._links.pop(link_id, None)
        if link is None or self._selector is None:
            return
        with contextlib.suppress(KeyError, ValueError, OSError):
            self._selector.unregister(link.connection)
        link.connection.close()
        if isinstance(link.connection, Connection) and link.connection.datagram:
            log.warning("UDP endpoint %s closed", link.connection.spec.url())

    def _send(self, outgoing: list[Outgoing], wall_s: float) -> None:
        if outgoing:
            self.signing.advance(time.time())
        drop_types = self._drop_types
        for item in outgoing:
            if drop_types and item.message.get_type() in drop_types:
                self.dropped_by_type[item.message.get_type()] += 1
                continue  # lost on the way to the ground, every time (FaultConfig.drop_types)
            data = self._encoder.encode(item.message)
            targets = (self._links.values() if item.link is None
                       else [self._links[item.link]] if item.link in self._links else [])
            for link in targets:
                link.outbound.push(data, len(data), wall_s)

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                self._turn()
        except BaseException as error:  # keep it for wait_for() and the CLI, then stop
            self.error = error
            log.exception("simulated rover loop failed")

    def _protocol_s(self, wall_s: float) -> float | None:
        """The time the mission protocol's timers get (``None``: the simulated time)."""
        return wall_s if self.config.protocol_clock == "wall" else None

    def _turn(self) -> None:
        assert self._selector is not None
        wall_s = time.monotonic()
        with self._lock:
            calls, self._loop_calls = self._loop_calls, []
            for call, done in calls:
                try:
                    call()
                finally:
                    done.set()
            now_s = self.clock.now_s()
            protocol_s = self._protocol_s(wall_s)
            self._send(self.vehicle.update(now_s, wall_s=protocol_s), wall_s)
            for link_id, link in list(self._links.items()):
                for message in link.inbound.pop_due(wall_s):
                    if self.signing.handle_setup(message, self.config.sysid, time.time()):
                        continue  # signing belongs to the link, not the sans-I/O vehicle
                    peer = Peer(link_id, message.get_srcSystem(), message.get_srcComponent())
                    self._send(self.vehicle.handle(message, peer, now_s, wall_s=protocol_s),
                               wall_s)
                for data in link.outbound.pop_due(wall_s):
                    link.connection.send(data)
                if link.radio is not None and link.radio.due(wall_s):
                    # The ground radio's own report: it does not cross the air, so the
                    # link's loss and pacing do not apply to it.
                    link.connection.send(link.radio.report(link.inbound, wall_s))
                if link.connection.closed:
                    self._drop_link(link_id)
            timeout_s = self._timeout_s(now_s, wall_s)
        events = self._selector.select(timeout_s)
        wall_s = time.monotonic()
        with self._lock:
            for key, _mask in events:
                if key.data is None:
                    with contextlib.suppress(OSError):
                        self._wake_r.recv(64)  # type: ignore[union-attr]
                elif isinstance(key.data, Listener):
                    connection = key.data.accept()
                    if connection is not None:
                        self._add_link(connection)
                else:
                    self._read(key.data, wall_s)
            for link_id, link in list(self._links.items()):
                if link.connection.wants_write:
                    link.connection.flush()
                if link.connection.closed:
                    self._drop_link(link_id)

    def _read(self, connection: Connection, wall_s: float) -> None:
        link = self._links.get(connection.id)
        if link is None:
            return
        for _ in range(64):  # drain a burst of datagrams, but stay responsive
            data = connection.receive()
            if data is None:
                self._drop_link(connection.id)  # the ground station disconnected
                return
            if not data:
                return
            for message in link.decoder.feed(data):
                link.inbound.push(message, len(message.get_msgbuf()), wall_s)
            if not connection.datagram:
                return

    def _timeout_s(self, now_s: float, wall_s: float) -> float:
        deadline_s = self.vehicle.next_deadline_s()
        timeout = self.clock.wall_delay_s(deadline_s - now_s)
        protocol_deadline_s = self.vehicle.next_protocol_deadline_s()
        if protocol_deadline_s is not None:
            protocol_s = self._protocol_s(wall_s)
            timeout = min(timeout, protocol_deadline_s - protocol_s if protocol_s is not None
                          else self.clock.wall_delay_s(protocol_deadline_s - now_s))
        for link in self._links.values():
            if link.connection.wants_write:
                timeout = min(timeout, 0.005)
            for channel in (link.inbound, link.outbound):
                due = channel.next_due_s()
                if due is not None:
                    timeout = min(timeout, due - wall_s)
        if math.isnan(timeout):
            timeout = 0.01
        return min(max(timeout, 0.0), 0.05)
