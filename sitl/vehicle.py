"""The simulated autopilot: modes, arming, boot, commands, driving, fence and telemetry.

:class:`Vehicle` is the whole ArduPilot-like vehicle as a sans-I/O machine. The runtime
(:mod:`sitl.server`) feeds it every decoded message with its :class:`Peer` and the simulated
time, calls :meth:`Vehicle.update` as time passes, and sends the :class:`Outgoing` messages
both return. It dispatches mission-protocol messages to :class:`MissionServer`, parameter
messages to :class:`ParamStore`, commands to :mod:`sitl.commands` (with the parts they act
on), modes and arming to its :class:`~sitl.modes.RoverModes`, and keeps the rest (boot,
driving, fence, telemetry):

- boot: custom mode 16 (initialising) for ``boot_s``, then ``INITIAL_MODE`` (MANUAL); the
  GPS has a fix at once but the EKF has a position (and home is set) only after
  ``ekf_delay_s``. Until then arming is accepted in MANUAL/HOLD but AUTO, GUIDED, RTL (and
  ACRO, which needs a velocity estimate) are refused with "Flight mode change failed" and
  ``COMMAND_ACK`` FAILED, as ArduPilot does;
- modes MANUAL 0, ACRO 1, HOLD 4, AUTO 10, RTL 11, GUIDED 15 (``MAV_CMD_DO_SET_MODE`` or
  ``SET_MODE``); AUTO needs a mission ("No Mission. Can't set AUTO."); asking for the mode
  the vehicle is in changes nothing (``Rover::set_mode``), so "switching to AUTO" after a
  completed mission does not start it again;
- the end of a mission as Rover's ``ModeAuto::exit_mission``: "Mission Complete", then by
  ``MIS_DONE_BEHAVE`` 0 (HOLD) or 1 (LOITER, the same for a car) stop and stay armed in AUTO,
  2 switch to ACRO, 3 to MANUAL. Leaving AUTO and entering it again restarts a completed
  mission from item 1 and resumes an interrupted one (``MIS_RESTART=0``; see
  :mod:`sitl.navigation`);
- ``MAV_CMD_COMPONENT_ARM_DISARM`` (refused in AUTO with no mission, with a STATUSTEXT
  saying so), ``MAV_CMD_MISSION_START`` (enters AUTO, as Rover does: nothing more if already
  in it), ``MAV_CMD_DO_SET_MISSION_CURRENT`` and ``MISSION_SET_CURRENT``,
  ``MAV_CMD_REQUEST_MESSAGE``, ``MAV_CMD_GET_HOME_POSITION``, ``MAV_CMD_SET_MESSAGE_INTERVAL``;
  everything else gets ``COMMAND_ACK`` UNSUPPORTED;
- ``wheels_blocked``: a stalled rover. It cannot move (speed 0, position and heading fixed)
  while its autopilot carries on as before (AUTO stays AUTO and reports no progress);
- ``faults`` (:class:`~sitl.autopilot_faults.AutopilotFaults`, all off by default): an
  autopilot that misbehaves (ignores mode changes or the current item, refuses AUTO or
  arming, leaves the mission stopped in AUTO, drives in circles), settable at run time;
- time: ``now_s`` is simulated time (boot, driving, telemetry); the mission protocol's
  timers (:mod:`sitl.mission_server`) run on ``wall_s``, the link's time, which the runtime
  hands in separately (without it they run on ``now_s``);
- :meth:`Vehicle.reboot` (a power cycle or watchdog reset): the vehicle is silent for
  ``reboot_s`` (no heartbeat, every message it is sent is lost), then boots as at start
  (custom mode 16 for ``boot_s``, the EKF after ``ekf_delay_s``), disarmed, with stream
  rates back at their defaults and any transfer in progress forgotten; the stored mission
  is what had been written (:meth:`MissionServer.reboot`). ``reboot_after_items`` arms a
  one-shot reboot at the moment that many items of a mission upload have been stored, or of
  a ``mission.dat`` written over MAVFTP have been received (at least one);
- MAVFTP (:mod:`sitl.ftp_server` over the ``@MISSION`` files of :mod:`sitl.mission_files`)
  unless ``VehicleConfig.ftp`` is False: then ``FILE_TRANSFER_PROTOCOL`` is ignored, as by a
  vehicle built without it, and ``AUTOPILOT_VERSION`` does not advertise
  ``MAV_PROTOCOL_CAPABILITY_FTP``. ArduPilot's routing hands a message to the vehicle when
  its target system is 0 or the vehicle's, and its target component 0, the autopilot's, or
  one it knows no route to (``MAVLink_routing::check_and_forward``; a simulated vehicle knows
  none): an FTP request for component 2 is answered too (seen on ArduPilot Rover SITL).
  Its timers run on the mission protocol's clock (``wall_s``); a reboot forgets the open
  file (one being written is lost, not stored) and the request queue;
- the storage's boot phase: for ``storage_ready_s`` after each boot (a reboot included) the
  mission storage has no room (``MissionServer.storage_ready``): ArduPilot Rover SITL
  answered every ``MISSION_COUNT`` with NO_SPACE and "Only 0 items are supported" for its
  first 1.5 s, and a mission file written over FTP then was ACKed but left the mission
  holding home alone (seen). The default, 0, has no such phase;
- with ``FENCE_ENABLE=1`` a breach of the uploaded fence (or of ``FENCE_RADIUS`` around home)
  triggers ``FENCE_ACTION`` while armed (0 report, 1 RTL, 2 HOLD, 3 SmartRTL, 4 SmartRTL or
  HOLD, 5 disarm, 6 LOITER; each falling back as :mod:`sitl.failsafe` says), HOLD for a
  breach more than 100 m deep;
- RTL (mode 11) drives a straight line to the nearest rally point or home, SmartRTL (12)
  retraces the path driven since arming, LOITER (5) stops and stands (a car that nothing
  pushes stays where it stopped): :mod:`sitl.return_path`;
- the GCS failsafe (``FS_GCS_ENABLE``, ``FS_GCS_TIMEOUT``, ``FS_TIMEOUT``, ``FS_ACTION``): no
  ``HEARTBEAT`` from system ``MAV_GCS_SYSID`` for long enough, once one has been heard;
  :mod:`sitl.failsafe`;
- arming refusals ("Arm: ..." during an attempt, the configurable not-ready phase
  ``arm_refused_s`` after each boot): :mod:`sitl.modes`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

from sitl.autopilot_faults import AutopilotFaults
from sitl.codec import MavMessage, deg_to_e7, e7_to_deg, mavlink, text_field
from sitl.collision import CollisionEvent, CollisionMonitor
from sitl.commands import CommandParts, handle_command
from sitl.failsafe import (
    FENCE_GIVE_UP_DISTANCE_M,
    FailsafeAction,
    GcsFailsafe,
    GcsFailsafeSettings,
    action_from,
    modes_to_try,
)
from sitl.frames import EnuFrame
from sitl.ftp_server import FtpServer, FtpServerConfig
from sitl.geofence import Geofence
from sitl.kinematics import LegCommand, MotionLimits, Pose, Unicycle, circling, follow_leg
from sitl.mission_files import MissionFiles
from sitl.mission_items import MISSION, RALLY, StoredItem
from sitl.mission_server import MissionServer, Outgoing, Peer
from sitl.modes import ModeSituation, RoverModes
from sitl.navigation import MissionExecutor, NavContext
from sitl.params import ParamStore
from sitl.return_path import Breadcrumbs
from sitl.telemetry import (
    TelemetryScheduler,
    TelemetryView,
    global_position_int,
    gps_raw_int,
    heartbeat,
    home_position,
    sys_status,
)
from sitl.vocabulary import (
    ACRO,
    AUTO,
    GUIDED,
    HOLD,
    INITIALISING,
    LOITER,
    MANUAL,
    MODE_NAMES,
    RTL,
    SMART_RTL,
    statustext,
)

__all__ = [
    "ACRO",
    "AUTO",
    "GUIDED",
    "HOLD",
    "INITIALISING",
    "LOITER",
    "MANUAL",
    "MODE_NAMES",
    "RTL",
    "SMART_RTL",
    "Vehicle",
    "VehicleConfig",
]

#: ``MIS_DONE_BEHAVE`` → the mode to switch to at the end of a mission (0 HOLD and 1 LOITER
#: stay in AUTO: a car "loitering" stops where it is, as HOLD does).
_DONE_MODES = {2: ACRO, 3: MANUAL}

_R = mavlink

_MISSION_MESSAGES = {
    "MISSION_COUNT", "MISSION_ITEM", "MISSION_ITEM_INT", "MISSION_REQUEST_LIST",
    "MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_CLEAR_ALL", "MISSION_ACK",
    "MISSION_WRITE_PARTIAL_LIST", "MISSION_REQUEST_PARTIAL_LIST",
}
_PARAM_MESSAGES = {"PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"}


@dataclass(frozen=True)
class VehicleConfig:
    """Where the rover starts and how it boots."""

    home_lat_deg: float = -35.363262
    """Home (and start) latitude; the default is ArduPilot SITL's CMAC field."""
    home_lon_deg: float = 149.165237
    home_alt_m: float = 584.0
    """Home altitude above mean sea level."""
    home_heading_deg: float = 353.0
    sysid: int = 1
    compid: int = 1
    boot_s: float = 1.0
    """How long heartbeats report custom mode 16 (initialising)."""
    ekf_delay_s: float = 3.0
    """When the EKF has a position (and home is set), in simulated seconds after boot."""
    physics_step_s: float = 0.05
    """Integration step of the rover's motion."""
    reboot_s: float = 2.0
    """How long a rebooting vehicle is silent (bootloader and start-up, before the first
    heartbeat), in simulated seconds; then ``boot_s`` and ``ekf_delay_s`` run again."""
    ftp: bool = True
    """Serve MAVFTP (and advertise it); False: a vehicle without it."""
    storage_ready_s: float = 1.5
    """Simulated seconds after each boot before the mission storage has room (ArduPilot Rover
    SITL: about 1.5 s); 0: ready at once."""
    arm_refused_s: float = 0.0
    """Simulated seconds after each boot during which arming is refused with
    "Arm: ``arm_refused_reason``" (ArduPilot Rover SITL: about 24 s); 0: no such phase."""
    arm_refused_reason: str = "Accels/Gyros inconsistent"
    """What the not-ready phase says (after "Arm: ")."""


@dataclass
class _Fix:
    """Latest computed geographic position (kept so telemetry does not recompute it)."""

    lat_deg: float
    lon_deg: float


@dataclass
class VehicleEvents:
    """What happened, for the runtime's state snapshot and summary."""

    statustexts: list[tuple[float, str]] = field(default_factory=list)
    collisions: list[CollisionEvent] = field(default_factory=list)
    reached: list[int] = field(default_factory=list)
    fence_breaches: list[tuple[float, str]] = field(default_factory=list)


class Vehicle:
    """One simulated ArduPilot Rover; see the module docstring."""

    def __init__(
        self,
        config: VehicleConfig | None = None,
        *,
        params: ParamStore | None = None,
        missions: MissionServer | None = None,
        collision: CollisionMonitor | None = None,
        collision_frame: EnuFrame | None = None,
        start_s: float = 0.0,
        ftp_config: FtpServerConfig | None = None,
        faults: AutopilotFaults | None = None,
    ) -> None:
        self.config = c = config or VehicleConfig()
        #: How the autopilot misbehaves (all off: as ArduPilot); a test may change it mid-run.
        self.faults = faults if faults is not None else AutopilotFaults()
        self.params = params or ParamStore()
        self.missions = missions or MissionServer()
        self.missions.guided_handler = self._accept_guided_target
        #: The MAVFTP server (``None``: a vehicle without FTP, ``VehicleConfig.ftp=False``).
        self.ftp: FtpServer | None = None
        #: The ``@MISSION`` files the MAVFTP server serves.
        self.mission_files = MissionFiles(self.missions)
        if c.ftp:
            self.ftp = FtpServer(self.mission_files, ftp_config)
        self.frame = EnuFrame(c.home_lat_deg, c.home_lon_deg, c.home_alt_m)
        self.ekf_ready = False
        self.home_set = False
        self.unicycle = Unicycle(Pose(0.0, 0.0, c.home_heading_deg % 360.0, 0.0), MotionLimits())
        self.executor = MissionExecutor()
        self.telemetry = TelemetryScheduler()
        self.events = VehicleEvents()
        self.collision = collision
        self._to_map_xy = self._affine_to(collision_frame)
        self.geofence = Geofence()
        self._fence_revision = -1
        self._fence_breached = False
        self._booted = False
        self._physics_s = start_s
        self._last_mission_current = (-1, -1)
        self._fix = _Fix(c.home_lat_deg, c.home_lon_deg)
        self._fix_pose: Pose | None = None
        self._start_s = start_s
        #: When the current boot began (``_start_s`` stays the start of the whole run).
        self._boot_at_s = start_s
        self._size_fence_storage()
        #: While rebooting: until when the vehicle is silent (``None``: it is running).
        self._down_until_s: float | None = None
        #: How many times the vehicle has rebooted.
        self.reboots = 0
        #: One-shot trigger: reboot as soon as this many items of a mission upload have been
        #: stored (``0``: right after its ``MISSION_COUNT``); ``None``: disarmed.
        self.reboot_after_items: int | None = None
        #: A stalled rover: it cannot move, while its autopilot carries on.
        self.wheels_blocked = False
        #: The GCS failsafe's state (when the ground station was last heard).
        self.gcs_failsafe = GcsFailsafe()
        #: SmartRTL's path, recorded since arming.
        self.breadcrumbs = Breadcrumbs()
        #: The mode, arming and the mode's destination, with Rover's rules for changing them.
        self.modes = RoverModes(params=self.params, faults=self.faults,
                                breadcrumbs=self.breadcrumbs, arm_refused_s=c.arm_refused_s,
                                arm_refused_reason=c.arm_refused_reason)

    @property
    def mode(self) -> int:
        """Rover's custom mode number (:mod:`sitl.vocabulary`)."""
        return self.modes.mode

    @property
    def armed(self) -> bool:
        return self.modes.armed

    # -- geometry -------------------------------------------------------------------------

    def _affine_to(
        self, other: EnuFrame | None
    ) -> Callable[[float, float], tuple[float, float]]:
        """Home-local metres → ``other``'s local metres (identity when ``other`` is None).

        An affine map fitted on three points: both are tangent planes a few km apart at most,
        so the error is far below a centimetre, and it avoids a geodetic solve per step.
        """
        if other is None:
            return lambda x, y: (x, y)
        pts = [(0.0, 0.0), (100.0, 0.0), (0.0, 100.0)]
        mapped = []
        for x, y in pts:
            lat, lon = self.frame.to_latlon(x, y)
            mx, my = other.to_local(float(lat), float(lon))
            mapped.append((float(mx), float(my)))
        (ox, oy), (ex, ey), (nx, ny) = mapped
        a, b = (ex - ox) / 100.0, (nx - ox) / 100.0
        cc, d = (ey - oy) / 100.0, (ny - oy) / 100.0
        return lambda x, y: (ox + a * x + b * y, oy + cc * x + d * y)

    def _to_local(self, lat_e7: int, lon_e7: int) -> tuple[float, float]:
        x, y = self.frame.to_local(e7_to_deg(lat_e7), e7_to_deg(lon_e7))
        return float(x), float(y)

    def position_deg(self) -> tuple[float, float]:
        """The rover's (lat, lon), recomputed when it has moved."""
        pose = self.unicycle.pose
        if self._fix_pose is None or (pose.x_east_m, pose.y_north_m) != (
            self._fix_pose.x_east_m, self._fix_pose.y_north_m
        ):
            lat, lon = self.frame.to_latlon(pose.x_east_m, pose.y_north_m)
            self._fix = _Fix(float(lat), float(lon))
            self._fix_pose = pose
        return self._fix.lat_deg, self._fix.lon_deg

    # -- views ----------------------------------------------------------------------------

    def view(self, now_s: float) -> TelemetryView:
        """The state telemetry is built from."""
        c = self.config
        lat, lon = self.position_deg()
        pose = self.unicycle.pose
        return TelemetryView(
            now_s=now_s - self._boot_at_s, mode=self.mode, armed=self.armed,
            ekf_ready=self.ekf_ready, lat_deg=lat, lon_deg=lon, alt_amsl_m=c.home_alt_m,
            home_alt_m=c.home_alt_m, heading_deg=pose.heading_deg, speed_m_s=pose.speed_m_s,
            home=(c.home_lat_deg, c.home_lon_deg, c.home_alt_m) if self.home_set else None,
            fence_enabled=self.params.get("FENCE_ENABLE") >= 1,
            fence_breached=self._fence_breached,
        )

    def _nav_context(self) -> NavContext:
        speed = self.params.get("WP_SPEED")
        if speed <= 0:
            speed = self.params.get("CRUISE_SPEED", 2.0)
        return NavContext(
            wp_radius_m=max(self.params.get("WP_RADIUS", 2.0), 0.1),
            speed_m_s=speed,
            accel_max_m_s2=max(self.params.get("ATC_ACCEL_MAX", 1.0), 0.05),
            home_xy=(0.0, 0.0),
            to_local=self._to_local,
        )

    def _mission_items(self) -> tuple[StoredItem, ...]:
        return self.missions.items(MISSION)

    def _mission_present(self) -> bool:
        return self.missions.count(MISSION) > 1

    # -- input ----------------------------------------------------------------------------

    def handle(self, message: MavMessage, peer: Peer, now_s: float, *,
               wall_s: float | None = None) -> list[Outgoing]:
        """Process one received message at simulated time ``now_s``; returns what to send.

        ``wall_s`` is the link's (wall-clock) time, for the mission protocol's timers;
        ``None``: they run on ``now_s``.
        """
        if self.rebooting(now_s):
            return []  # nothing runs to hear it: the message is lost, as on the real thing
        self._update_storage(now_s)
        kind = message.get_type()
        if kind == "FILE_TRANSFER_PROTOCOL":
            if self.ftp is None or getattr(message, "target_system", 0) not in (
                    0, self.config.sysid):
                return []
            out = self.ftp.handle(message, peer, now_s if wall_s is None else wall_s)
            trigger = self.reboot_after_items
            if trigger is not None and self.mission_files.items_received(MISSION) >= max(
                    trigger, 1):
                self.reboot_after_items = None
                self.reboot(now_s)
                return []  # the autopilot died before it could answer
            return out
        if kind in _MISSION_MESSAGES:
            out = self.missions.handle(message, peer, now_s if wall_s is None else wall_s)
            trigger = self.reboot_after_items
            if trigger is not None and self.missions.uploading(MISSION) and (
                    self.missions.items_received(MISSION) >= trigger):
                self.reboot_after_items = None
                self.reboot(now_s)
                return []  # the autopilot died before it could answer
            return out
        if kind in _PARAM_MESSAGES:
            if not self._targets_us(message):
                return []
            return [Outgoing(m, peer.link) for m in self.params.handle(message)]
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            if not self._targets_us(message):
                return []
            return self._noted(handle_command(self._command_parts(now_s), message, peer), now_s)
        if kind == "SET_MODE":
            if getattr(message, "target_system", 0) not in (0, self.config.sysid):
                return []
            result, out = self.modes.set_mode_from_command(
                int(message.base_mode), int(message.custom_mode), self._situation(now_s))
            # ArduPilot acks the SET_MODE message with a COMMAND_ACK whose command is 11.
            ack = mavlink.MAVLink_command_ack_message(
                mavlink.MAVLINK_MSG_ID_SET_MODE, result, 0, 0, peer.sysid, peer.compid)
            return [*out, Outgoing(ack, peer.link)]
        if kind == "HEARTBEAT":
            # GCS_MAVLINK::handle_heartbeat: only the ground station's system id counts.
            if peer.sysid == int(self.params.get("MAV_GCS_SYSID", 255)):
                self.gcs_failsafe.heard(now_s)
            return []
        if kind == "MISSION_SET_CURRENT":
            if not self._targets_us(message):
                return []
            seq = int(message.seq)
            ok, out = self._set_current(seq, now_s)
            if not ok:
                return out  # a message, not a command: ArduPilot says nothing
            # ArduPilot answers this message with a MISSION_CURRENT carrying exactly the seq
            # asked for, as the acknowledgement older ground stations wait for
            # (GCS_MAVLINK::handle_mission_set_current), even where its current navigation
            # item differs (a "do" item asked for); the stream then reports the navigation
            # item. So the echo replaces the executor's report here.
            count = self.missions.count(MISSION)
            echo = mavlink.MAVLink_mission_current_message(
                seq, max(count - 1, 0), int(self.executor.state(count)), 0)
            out = [o for o in out if o.message.get_type() != "MISSION_CURRENT"]
            return [*out, *self._broadcast([echo], now_s)]
        return []

    def _targets_us(self, message: MavMessage) -> bool:
        return getattr(message, "target_system", 0) in (0, self.config.sysid) and getattr(
            message, "target_component", 0) in (0, self.config.compid)

    # -- arming and modes (sitl.modes) -----------------------------------------------------

    def set_mode(self, mode: int, now_s: float) -> tuple[bool, list[Outgoing]]:
        """Switch mode as Rover's ``set_mode`` does; returns (success, messages)."""
        return self.modes.set_mode(mode, self._situation(now_s))

    def _situation(self, now_s: float) -> ModeSituation:
        """What the mode and arming rules read of the rest of the vehicle at ``now_s``."""
        pose = self.unicycle.pose
        rally = [self._to_local(item.lat_e7, item.lon_e7) for item in self.missions.items(RALLY)
                 if item.lat_e7 != 0 or item.lon_e7 != 0]
        return ModeSituation(
            since_boot_s=now_s - self._boot_at_s, ekf_ready=self.ekf_ready,
            home_set=self.home_set, mission_present=self._mission_present(),
            here_xy=(pose.x_east_m, pose.y_north_m), rally_xy=rally, mission=self.executor)

    def _command_parts(self, now_s: float) -> CommandParts:
        return CommandParts(
            modes=self.modes, situation=self._situation(now_s), view=self.view(now_s),
            executor=self.executor, telemetry=self.telemetry,
            mission_count=self.missions.count(MISSION), serves_ftp=self.ftp is not None,
            set_current=lambda seq: self._set_current(seq, now_s))

    def _set_current(self, seq: int, now_s: float) -> tuple[bool, list[Outgoing]]:
        if self.faults.ignore_set_current:
            return False, []  # refused: the current item stays (AutopilotFaults)
        ok, messages = self.executor.set_current(
            seq, self._mission_items(), now_s, self.unicycle.pose, self._nav_context())
        return ok, self._broadcast(messages, now_s)

    def _accept_guided_target(self, item: StoredItem) -> bool:
        if not item.has_location:
            return False
        pose = self.unicycle.pose
        return self.modes.accept_guided_target((pose.x_east_m, pose.y_north_m),
                                               self._to_local(item.lat_e7, item.lon_e7))

    # -- time -----------------------------------------------------------------------------

    def _broadcast(self, messages: list[MavMessage], now_s: float) -> list[Outgoing]:
        out = []
        for m in messages:
            if m.get_type() == "STATUSTEXT":
                self.events.statustexts.append((now_s, text_field(m.text)))
            elif m.get_type() == "MISSION_ITEM_REACHED":
                self.events.reached.append(int(m.seq))
            elif m.get_type() == "MISSION_CURRENT":
                # What was last said: the telemetry reports again only what differs from it.
                self._last_mission_current = (int(m.seq), int(m.mission_state))
            out.append(Outgoing(m, None))
        return out

    def _noted(self, out: list[Outgoing], now_s: float) -> list[Outgoing]:
        """``out`` unchanged, its status texts noted in :attr:`events` (a command's answer
        goes to the peer that sent it, not through :meth:`_broadcast`)."""
        for item in out:
            if item.message.get_type() == "STATUSTEXT":
                self.events.statustexts.append((now_s, text_field(item.message.text)))
        return out

    def rebooting(self, now_s: float) -> bool:
        """True while the vehicle is silent after :meth:`reboot`."""
        return self._down_until_s is not None and now_s < self._down_until_s

    def reboot(self, now_s: float) -> None:
        """Reboot now, as ArduPilot after a power cycle, watchdog or ``PREFLIGHT_REBOOT``.

        What survives is what ArduPilot keeps in storage: the parameters and the items
        written so far (a mission upload in progress is forgotten half-written, see
        :meth:`MissionServer.reboot`). Everything in RAM starts afresh: mode, arming, the
        EKF and home, the running mission, stream rates. The rover stops where it is.
        """
        self.reboots += 1
        self.missions.reboot()
        self._size_fence_storage()
        if self.ftp is not None:
            self.ftp.reboot()
        self._down_until_s = now_s + self.config.reboot_s
        self._boot_at_s = self._down_until_s
        self.modes.reboot()
        self.ekf_ready = False
        self.home_set = False
        self._booted = False
        self.executor = MissionExecutor()
        self.telemetry = TelemetryScheduler()
        self._last_mission_current = (-1, -1)
        self.unicycle.pose = replace(self.unicycle.pose, speed_m_s=0.0)
        self.gcs_failsafe.reset()
        self.breadcrumbs.clear()

    def update(self, now_s: float, *, wall_s: float | None = None) -> list[Outgoing]:
        """Advance the simulation to ``now_s``; returns telemetry and event messages.

        ``wall_s``: the link's time for the mission protocol's timers (``None``: ``now_s``).
        """
        if self._down_until_s is not None:
            if now_s < self._down_until_s:
                self._physics_s = now_s  # a powered-down rover neither moves nor reports
                return []
            self._down_until_s = None
        out: list[Outgoing] = []
        elapsed_s = now_s - self._boot_at_s
        self._update_storage(now_s)
        if not self._booted and elapsed_s >= self.config.boot_s:
            self._booted = True
            initial = int(self.params.get("INITIAL_MODE", MANUAL))
            self.modes.mode = initial if initial in (MANUAL, HOLD) else MANUAL
            out.append(Outgoing(heartbeat(self.view(now_s)), None))
        if not self.ekf_ready and elapsed_s >= self.config.ekf_delay_s:
            self.ekf_ready = True
            self.home_set = True
            c = self.config
            self.missions.set_home(deg_to_e7(c.home_lat_deg), deg_to_e7(c.home_lon_deg),
                                   c.home_alt_m)
            out += self._broadcast([statustext("EKF3 IMU0 is using GPS")], now_s)
            home = home_position(self.view(now_s))
            if home is not None:
                out.append(Outgoing(home, None))
        protocol_s = now_s if wall_s is None else wall_s
        out += self.missions.update(protocol_s)
        if self.ftp is not None:
            out += self.ftp.update(protocol_s)
        out += self._physics(now_s)
        out += self._check_gcs_failsafe(now_s)
        out += self._telemetry(now_s)
        return out

    def next_deadline_s(self) -> float:
        """The next simulated time at which :meth:`update` has work (the mission protocol's
        timers apart: :meth:`next_protocol_deadline_s`)."""
        if self._down_until_s is not None:
            return self._down_until_s
        return min(self._physics_s + self.config.physics_step_s,
                   self.telemetry.next_deadline_s())

    def next_protocol_deadline_s(self) -> float | None:
        """When the mission protocol's or MAVFTP's timers next need :meth:`update`, on the
        clock its ``wall_s`` is on (``None``: no transfer is waiting)."""
        deadlines = [self.missions.next_deadline_s(),
                     self.ftp.next_deadline_s() if self.ftp is not None else None]
        due = [d for d in deadlines if d is not None]
        return min(due) if due else None

    def _size_fence_storage(self) -> None:
        """``BRD_SD_FENCE`` kB on the SD card, read at boot as ArduPilot does
        (``AC_PolyFence_loader::init``; at most 65535 bytes, ``StorageAccess::attach_file``),
        else the board's storage."""
        sd_kb = int(self.params.get("BRD_SD_FENCE", 0))
        self.missions.fence_storage_bytes = (min(sd_kb * 1024, 0xFFFF) if sd_kb > 0
                                             else self.missions.config.fence_storage_bytes)

    def _update_storage(self, now_s: float) -> None:
        """The mission storage has room once ``storage_ready_s`` of this boot have passed."""
        self.missions.storage_ready = now_s - self._boot_at_s >= self.config.storage_ready_s

    def _physics(self, now_s: float) -> list[Outgoing]:
        out: list[Outgoing] = []
        step_s = self.config.physics_step_s
        # Bound the work per call: after a long stall the simulation lags rather than spins.
        for _ in range(4000):
            if self._physics_s + step_s > now_s:
                break
            self._physics_s += step_s
            out += self._physics_step(self._physics_s, step_s)
        else:
            self._physics_s = now_s
        return out

    def _physics_step(self, t_s: float, dt_s: float) -> list[Outgoing]:
        out: list[Outgoing] = []
        pose = self.unicycle.pose
        self.unicycle.limits = MotionLimits(
            speed_max_m_s=max(self._nav_context().speed_m_s,
                              self.executor.speed_override_m_s or 0.0),
            accel_max_m_s2=max(self.params.get("ATC_ACCEL_MAX", 1.0), 0.05),
            turn_rate_max_deg_s=max(self.params.get("ATC_STR_RAT_MAX", 120.0), 1.0),
        )
        command: LegCommand | None = None
        if self.mode == AUTO and self.ekf_ready:
            ctx = self._nav_context()
            items = self._mission_items()
            was_complete = self.executor.complete
            if (self.modes.auto_waiting_to_start
                    and not self.faults.mission_stays_stopped_in_auto):
                self.modes.auto_waiting_to_start = False
                was_complete = False  # a complete mission starts again on entering AUTO
                restart = self.params.get("MIS_RESTART") >= 1
                out += self._broadcast(
                    self.executor.start_or_resume(restart, items, t_s, pose, ctx), t_s)
            if self.armed:
                command, messages = self.executor.update(items, t_s, pose, ctx)
                out += self._broadcast(messages, t_s)
            if self.executor.complete and not was_complete:
                out += self._mission_done(t_s)
        elif self.mode == RTL and self.armed:
            command = self._drive_to(self.modes.rtl_target_xy, self.modes.guided_origin_xy)
            if command is None:
                out += self._reached_destination(t_s)
        elif self.mode == SMART_RTL and self.armed:
            command = self._follow_return_route()
            if command is None:
                out += self._reached_destination(t_s)
        elif self.mode == GUIDED and self.armed and self.modes.guided_target_xy is not None:
            command = self._drive_to(self.modes.guided_target_xy, self.modes.guided_origin_xy)
        self.missions.mission_running = self.mode == AUTO and self.executor.running
        if command is None or not self.armed:
            command = LegCommand(pose.heading_deg, 0.0)
        elif self.faults.circling:
            command = circling(pose, self.unicycle.limits.speed_max_m_s)
        if self.wheels_blocked:
            # Stalled: whatever the controller asks, the rover stays where it is.
            new_pose = self.unicycle.pose = replace(pose, speed_m_s=0.0)
        else:
            new_pose = self.unicycle.step(dt_s, command)
        if self.mode != SMART_RTL:  # ModeSmartRTL::save_position: not while retracing
            gave_up = self.breadcrumbs.record(
                (new_pose.x_east_m, new_pose.y_north_m),
                max(self.params.get("SRTL_ACCURACY", 2.0), 0.0),
                int(self.params.get("SRTL_POINTS", 300)))
            if gave_up is not None:
                out += self._broadcast([statustext(gave_up, _R.MAV_SEVERITY_WARNING)], t_s)
        out += self._watch(t_s, new_pose)
        return out

    def _mission_done(self, t_s: float) -> list[Outgoing]:
        """``MIS_DONE_BEHAVE`` once a mission has completed (after "Mission Complete")."""
        mode = _DONE_MODES.get(int(self.params.get("MIS_DONE_BEHAVE", 0)))
        if mode is None:
            return []  # HOLD (or LOITER): stopped, armed, still in AUTO
        _ok, out = self.set_mode(mode, t_s)
        return out

    def _drive_to(
        self, destination_xy: tuple[float, float], origin_xy: tuple[float, float], *,
        stop: bool = True,
    ) -> LegCommand | None:
        """Steer along the leg to ``destination_xy``; ``None`` once within ``WP_RADIUS``."""
        pose = self.unicycle.pose
        ctx = self._nav_context()
        if math.hypot(destination_xy[0] - pose.x_east_m,
                      destination_xy[1] - pose.y_north_m) <= ctx.wp_radius_m:
            return None
        return follow_leg(pose, origin_xy, destination_xy, speed_m_s=ctx.speed_m_s,
                          accel_max_m_s2=ctx.accel_max_m_s2,
                          lookahead_m=max(ctx.wp_radius_m, 1.0), stop_at_destination=stop)

    def _follow_return_route(self) -> LegCommand | None:
        """SmartRTL: the next breadcrumb, turning on at each one without stopping (the
        navigator is given the point after it too); ``None`` at the last."""
        modes = self.modes
        while modes.return_route:
            target = modes.return_route[0]
            command = self._drive_to(target, modes.guided_origin_xy,
                                     stop=len(modes.return_route) == 1)
            if command is not None:
                return command
            modes.guided_origin_xy = target
            modes.return_route.pop(0)
        return None

    def _reached_destination(self, t_s: float) -> list[Outgoing]:
        """RTL's and SmartRTL's "Reached destination", once."""
        if self.modes.destination_reported:
            return []
        self.modes.destination_reported = True
        return self._broadcast([statustext("Reached destination")], t_s)

    def _watch(self, t_s: float, pose: Pose) -> list[Outgoing]:
        """Collision monitor and fence, after each step."""
        out: list[Outgoing] = []
        if self.collision is not None:
            mx, my = self._to_map_xy(pose.x_east_m, pose.y_north_m)
            for event in self.collision.update(t_s - self._start_s, mx, my):
                self.events.collisions.append(event)
                out += self._broadcast(
                    [statustext(event.describe(), _R.MAV_SEVERITY_CRITICAL)], t_s)
        if self.params.get("FENCE_ENABLE") >= 1:
            if self._fence_revision != self.missions.revision:
                self._fence_revision = self.missions.revision
                self.geofence.load(self.missions.items(1), self._to_local)
            here = (pose.x_east_m, pose.y_north_m)
            fence_type = int(self.params.get("FENCE_TYPE", 6))
            radius_m = self.params.get("FENCE_RADIUS", 300.0)
            breach = self.geofence.breach(here, fence_type, radius_m)
            if breach is not None and not self._fence_breached:
                self.events.fence_breaches.append((t_s, breach))
                out += self._broadcast(
                    [statustext(f"{breach} fence breached", _R.MAV_SEVERITY_CRITICAL)], t_s)
                depth_m = self.geofence.breach_distance_m(here, fence_type, radius_m)
                out += self._fence_action(t_s, depth_m)
            self._fence_breached = breach is not None
        else:
            self._fence_breached = False
        return out

    def _fence_action(self, t_s: float, depth_m: float) -> list[Outgoing]:
        """``FENCE_ACTION`` at a new breach ``depth_m`` deep (``Rover::fence_check``)."""
        action = action_from(self.params.get("FENCE_ACTION", 1))
        if not self.armed or action is FailsafeAction.NONE:
            return []
        if depth_m > FENCE_GIVE_UP_DISTANCE_M:
            action = FailsafeAction.HOLD  # too far out to come back: stop
        return self._take_action(action, t_s)

    def _take_action(self, action: FailsafeAction, t_s: float) -> list[Outgoing]:
        """A failsafe action: the first of its modes the vehicle accepts, or a disarm."""
        if action is FailsafeAction.TERMINATE:
            _result, said = self.modes.arm_disarm(0.0, 0.0, self._situation(t_s))
            return self._broadcast([o.message for o in said], t_s)
        out: list[Outgoing] = []
        for mode in modes_to_try(action):
            ok, tried = self.set_mode(mode, t_s)
            out += tried
            if ok:
                break
        return out

    def _check_gcs_failsafe(self, now_s: float) -> list[Outgoing]:
        """The GCS failsafe (:mod:`sitl.failsafe`), run as time passes."""
        p = self.params
        settings = GcsFailsafeSettings(
            enable=int(p.get("FS_GCS_ENABLE", 0)), gcs_timeout_s=p.get("FS_GCS_TIMEOUT", 5.0),
            fs_timeout_s=p.get("FS_TIMEOUT", 1.5),
            active_in_hold=bool(int(p.get("FS_OPTIONS", 0)) & 1))
        verdict = self.gcs_failsafe.check(now_s, settings, self.mode, self.mode == AUTO)
        out = self._broadcast([statustext(text, severity) for severity, text in verdict.texts],
                              now_s)
        if verdict.act:
            out += self._take_action(action_from(p.get("FS_ACTION", 2)), now_s)
        return out

    def _telemetry(self, now_s: float) -> list[Outgoing]:
        due = self.telemetry.due(now_s)
        count = self.missions.count(MISSION)
        current = (self.executor.current_index, int(self.executor.state(count)))
        changed = current != self._last_mission_current
        self._last_mission_current = current
        if not due and not changed:
            return []
        view = self.view(now_s)
        out: list[Outgoing] = []
        builders = {
            "HEARTBEAT": heartbeat, "SYS_STATUS": sys_status, "GPS_RAW_INT": gps_raw_int,
            "GLOBAL_POSITION_INT": global_position_int,
        }
        for name in due:
            if name == "MISSION_CURRENT":
                continue
            out.append(Outgoing(builders[name](view), None))
        if "MISSION_CURRENT" in due or changed:
            out.append(Outgoing(self.executor.current_message(count), None))
        return out
