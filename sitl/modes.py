"""The simulated rover's modes and arming, as ArduPilot Rover's ``set_mode`` and
``AP_Arming_Rover`` do them: which modes exist, which need the EKF, what arming checks, what
leaving AUTO does to the mission, and what entering RTL, SmartRTL and LOITER sets up
(destinations from :mod:`sitl.return_path`). Functions of the :class:`~sitl.vehicle.Vehicle`
they act on (sans-I/O, like it).

Arming refusals (``AP_Arming::check_failed``): a check that fails during an arming attempt is
reported as "Arm: <reason>", severity CRITICAL, with ``COMMAND_ACK`` FAILED ("PreArm: " is the
prefix of the periodic pre-arm report, ``AP_Arming::update``, sent every 30 s while disarmed).
After each boot, for ``VehicleConfig.arm_refused_s`` seconds, arming is refused with
``arm_refused_reason`` (default "Accels/Gyros inconsistent": ArduPilot's IMU consistency checks
need the IMUs to agree for 10 s, and ArduPilot Rover SITL refused arming so for about 24 s
after boot while the SYS_STATUS pre-arm bit a ground station waited for was already healthy:
the phase is modelled as seen, at the arming attempt only). ``AutopilotFaults.refuse_arming``
refuses with "PreArm: Battery below minimum", the text older ArduPilot releases sent at an
attempt too (their ``check_failed`` always said "PreArm: "), and never clears. A forced arm
(param2 21196) skips both.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from sitl.autopilot_faults import PREARM_FAULT_TEXT
from sitl.codec import MavMessage, mavlink
from sitl.mission_items import RALLY
from sitl.mission_server import Outgoing
from sitl.return_path import best_rally_or_home
from sitl.telemetry import (
    ACRO,
    AUTO,
    GUIDED,
    HOLD,
    INITIALISING,
    LOITER,
    MANUAL,
    RTL,
    SMART_RTL,
    heartbeat,
)

if TYPE_CHECKING:
    from sitl.vehicle import Vehicle

__all__ = ["MODE_NAMES", "arm_disarm", "arming_refusal", "mission_start", "prearm_failure",
           "set_mode", "set_mode_from_command"]

MODE_NAMES = {MANUAL: "MANUAL", ACRO: "ACRO", HOLD: "HOLD", LOITER: "LOITER", AUTO: "AUTO",
              RTL: "RTL", SMART_RTL: "SMART_RTL", GUIDED: "GUIDED",
              INITIALISING: "INITIALISING"}
_POSITION_MODES = {AUTO, RTL, SMART_RTL, LOITER, GUIDED}
#: Modes that need the EKF's estimate: the position modes, and ACRO, which needs a velocity
#: estimate (Rover's ``ModeAcro::requires_velocity``, for a rover without skid steering).
_EKF_MODES = _POSITION_MODES | {ACRO}

_R = mavlink
_ACCEPTED = _R.MAV_RESULT_ACCEPTED
_FAILED = _R.MAV_RESULT_FAILED
_DENIED = _R.MAV_RESULT_DENIED
_FORCE_ARM_MAGIC = 21196  # param2 of ARM_DISARM that skips the checks, as on ArduPilot


def _text(text: str, severity: int = _R.MAV_SEVERITY_INFO) -> MavMessage:
    return mavlink.MAVLink_statustext_message(severity, text.encode("ascii")[:50])


def arm_disarm(vehicle: Vehicle, arm: float, magic: float, now_s: float
               ) -> tuple[int, list[Outgoing]]:
    """``MAV_CMD_COMPONENT_ARM_DISARM``: the result, and what to say."""
    if arm == 0.0:
        if not vehicle.armed:
            return _ACCEPTED, []
        vehicle.armed = False
        if vehicle.mode != AUTO:
            vehicle.executor.reset()  # Rover resets the mission on disarm outside AUTO
        return _ACCEPTED, [Outgoing(_text("Throttle disarmed"), None)]
    if arm != 1.0:
        return _DENIED, []
    if vehicle.armed:
        return _ACCEPTED, []
    if int(magic) != _FORCE_ARM_MAGIC:
        refusal = arming_refusal(vehicle, now_s)
        if refusal is not None:
            return _FAILED, [Outgoing(_text(refusal, _R.MAV_SEVERITY_CRITICAL), None)]
    vehicle.armed = True
    pose = vehicle.unicycle.pose
    vehicle.breadcrumbs.start((pose.x_east_m, pose.y_north_m))  # SmartRTL's path starts here
    return _ACCEPTED, [Outgoing(_text("Throttle armed"), None)]


def arming_refusal(vehicle: Vehicle, now_s: float) -> str | None:
    """The STATUSTEXT an arming attempt at ``now_s`` is refused with, or ``None``."""
    c = vehicle.config
    if now_s - vehicle._boot_at_s < c.arm_refused_s:
        return f"Arm: {c.arm_refused_reason}"  # the IMUs settling (ins_checks)
    if vehicle.faults.refuse_arming:
        return f"PreArm: {PREARM_FAULT_TEXT}"
    reason = prearm_failure(vehicle)
    return f"Arm: {reason}" if reason is not None else None

def prearm_failure(vehicle: Vehicle) -> str | None:
    """Which of Rover's own checks refuses arming now (the text after "Arm: "), or ``None``."""
    if vehicle.mode == INITIALISING:
        return "Mode not armable"
    if vehicle.mode == AUTO and not vehicle._mission_present():
        return "AUTO mode requires a mission"
    if vehicle.mode in _POSITION_MODES and not vehicle.ekf_ready:
        return "Need Position Estimate"
    if vehicle.params.get("WP_SPEED") < 0:
        return "WP_SPEED too low"
    return None

def set_mode_from_command(vehicle: Vehicle, base_mode: int, custom_mode: int, now_s: float
                          ) -> tuple[int, list[Outgoing]]:
    """``MAV_CMD_DO_SET_MODE`` and ``SET_MODE``: only custom modes are taken."""
    if not base_mode & _R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return _DENIED, []
    if vehicle.faults.ignore_mode_changes:
        return _ACCEPTED, []  # acknowledged, and not made (AutopilotFaults)
    ok, out = set_mode(vehicle, custom_mode, now_s)
    return (_ACCEPTED if ok else _FAILED), out

def set_mode(vehicle: Vehicle, mode: int, now_s: float) -> tuple[bool, list[Outgoing]]:
    """Switch mode as Rover's ``set_mode`` does; returns (success, messages)."""
    if mode == vehicle.mode:
        return True, []
    out: list[Outgoing] = []
    if mode not in MODE_NAMES or mode == INITIALISING:
        return False, [Outgoing(_text(f"No such mode {mode}", _R.MAV_SEVERITY_WARNING),
                                None)]
    refused = (mode in _EKF_MODES and not vehicle.ekf_ready) or (
        mode == AUTO and vehicle.faults.refuse_auto)
    if mode == AUTO and not refused and not vehicle._mission_present():
        out.append(Outgoing(_text("No Mission. Can't set AUTO.", _R.MAV_SEVERITY_NOTICE),
                            None))
        refused = True
    if refused:
        out.append(Outgoing(_text("Flight mode change failed", _R.MAV_SEVERITY_WARNING),
                            None))
        return False, out
    if not _enter(vehicle, mode):
        out.append(Outgoing(_text("Flight mode change failed", _R.MAV_SEVERITY_WARNING),
                            None))
        return False, out
    if vehicle.mode == AUTO:
        vehicle.executor.stop()
    vehicle.mode = mode
    if mode == AUTO:
        vehicle._auto_waiting_to_start = True
    if mode == GUIDED:
        vehicle._guided_target_xy = None
    out.append(Outgoing(heartbeat(vehicle.view(now_s)), None))  # ArduPilot sends one at once
    return True, out

def _enter(vehicle: Vehicle, mode: int) -> bool:
    """A mode's own entry (``Mode::_enter``): what it needs, and its destination; False when
    it cannot be entered."""
    pose = vehicle.unicycle.pose
    here = (pose.x_east_m, pose.y_north_m)
    if mode == RTL:
        if not vehicle.home_set:
            return False  # ModeRTL::_enter refuses without home
        p = vehicle.params
        rally = [vehicle._to_local(item.lat_e7, item.lon_e7)
                 for item in vehicle.missions.items(RALLY)
                 if item.lat_e7 != 0 or item.lon_e7 != 0]
        vehicle._rtl_target_xy = best_rally_or_home(
            here, (0.0, 0.0), rally, limit_km=p.get("RALLY_LIMIT_KM", 0.3),
            include_home=p.get("RALLY_INCL_HOME", 1) >= 1)
    elif mode == SMART_RTL:
        if not vehicle.breadcrumbs.active:
            return False  # no path recorded since arming (AP_SmartRTL::is_active)
        vehicle._return_route = vehicle.breadcrumbs.return_route(
            max(vehicle.params.get("SRTL_ACCURACY", 2.0), 0.0))
    if mode in (RTL, SMART_RTL, GUIDED):
        vehicle._guided_origin_xy = here  # the first leg starts where the rover is
    vehicle._destination_reported = False
    return True


def mission_start(vehicle: Vehicle, first_item: float, last_item: float, now_s: float
                  ) -> tuple[int, list[Outgoing]]:
    """``MAV_CMD_MISSION_START``."""
    # Rover: a first or last item is not supported (DENIED); otherwise it is a switch to
    # AUTO, which in AUTO changes nothing (a completed mission is not restarted).
    if first_item != 0 or last_item != 0:
        return _DENIED, []
    if vehicle.faults.ignore_mode_changes:
        return _ACCEPTED, []
    ok, out = set_mode(vehicle, AUTO, now_s)
    return (_ACCEPTED if ok else _FAILED), out
