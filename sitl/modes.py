"""The simulated rover's modes and arming, as ArduPilot Rover's ``set_mode`` and
``AP_Arming_Rover`` do them (the modes' numbers and names are :mod:`sitl.vocabulary`'s):
which modes may be entered, which need the EKF, what arming checks, what leaving AUTO does to
the mission, and what entering RTL, SmartRTL and LOITER sets up (destinations from
:mod:`sitl.return_path`). :class:`RoverModes` holds the mode, arming and
the mode's destination; the vehicle holds one, and hands it what the rules read of the rest of
the vehicle (:class:`ModeSituation`) with each change. Sans-I/O, like the vehicle.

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

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

from sitl.autopilot_faults import PREARM_FAULT_TEXT, AutopilotFaults
from sitl.codec import mavlink
from sitl.mission_server import Outgoing
from sitl.params import ParamStore
from sitl.return_path import Breadcrumbs, best_rally_or_home
from sitl.telemetry import heartbeat_of
from sitl.vocabulary import (
    ACRO,
    AUTO,
    GUIDED,
    INITIALISING,
    LOITER,
    MODE_NAMES,
    RTL,
    SMART_RTL,
    statustext,
)

__all__ = ["MissionControl", "ModeSituation", "RoverModes"]

_POSITION_MODES = {AUTO, RTL, SMART_RTL, LOITER, GUIDED}
#: Modes that need the EKF's estimate: the position modes, and ACRO, which needs a velocity
#: estimate (Rover's ``ModeAcro::requires_velocity``, for a rover without skid steering).
_EKF_MODES = _POSITION_MODES | {ACRO}

_R = mavlink
_ACCEPTED = _R.MAV_RESULT_ACCEPTED
_FAILED = _R.MAV_RESULT_FAILED
_DENIED = _R.MAV_RESULT_DENIED
_FORCE_ARM_MAGIC = 21196  # param2 of ARM_DISARM that skips the checks, as on ArduPilot


class MissionControl(Protocol):
    """What the modes do to the running mission (:class:`~sitl.navigation.MissionExecutor`)."""

    def stop(self) -> None: ...

    def reset(self) -> None: ...


@dataclass(frozen=True)
class ModeSituation:
    """What Rover's mode and arming rules read of the rest of the vehicle, at one moment."""

    since_boot_s: float
    ekf_ready: bool
    home_set: bool
    mission_present: bool
    """A mission beyond home is stored."""
    here_xy: tuple[float, float]
    """The rover's position, home-local metres."""
    rally_xy: Sequence[tuple[float, float]]
    """The rally points, home-local metres."""
    mission: MissionControl


class RoverModes:
    """The rover's mode, arming and its mode's destination, changed as Rover changes them.

    ``arm_refused_s``, ``arm_refused_reason``: the not-ready phase after each boot (see the
    module docstring); ``params``, ``faults``, ``breadcrumbs``: the vehicle's, read (and the
    breadcrumbs started at arming) by the rules.
    """

    def __init__(self, *, params: ParamStore, faults: AutopilotFaults, breadcrumbs: Breadcrumbs,
                 arm_refused_s: float = 0.0,
                 arm_refused_reason: str = "Accels/Gyros inconsistent") -> None:
        self.params = params
        self.faults = faults
        self.breadcrumbs = breadcrumbs
        self.arm_refused_s = arm_refused_s
        self.arm_refused_reason = arm_refused_reason
        self.mode = INITIALISING
        self.armed = False
        #: AUTO was entered and its mission not yet started (or resumed).
        self.auto_waiting_to_start = False
        #: GUIDED's destination (home-local metres), ``None``: none given since entering it.
        self.guided_target_xy: tuple[float, float] | None = None
        #: Where the leg to the destination of GUIDED, RTL or SmartRTL starts.
        self.guided_origin_xy = (0.0, 0.0)
        #: RTL's destination, chosen on entering RTL (home-local metres).
        self.rtl_target_xy = (0.0, 0.0)
        #: SmartRTL's points still to drive, nearest first.
        self.return_route: list[tuple[float, float]] = []
        #: Whether "Reached destination" was said since RTL or SmartRTL was entered.
        self.destination_reported = False

    def reboot(self) -> None:
        """What a reboot forgets: initialising, disarmed, no mission waiting, no target."""
        self.mode = INITIALISING
        self.armed = False
        self.auto_waiting_to_start = False
        self.guided_target_xy = None

    def arm_disarm(self, arm: float, magic: float, situation: ModeSituation
                   ) -> tuple[int, list[Outgoing]]:
        """``MAV_CMD_COMPONENT_ARM_DISARM``: the result, and what to say."""
        if arm == 0.0:
            if not self.armed:
                return _ACCEPTED, []
            self.armed = False
            if self.mode != AUTO:
                situation.mission.reset()  # Rover resets the mission on disarm outside AUTO
            return _ACCEPTED, [Outgoing(statustext("Throttle disarmed"), None)]
        if arm != 1.0:
            return _DENIED, []
        if self.armed:
            return _ACCEPTED, []
        if int(magic) != _FORCE_ARM_MAGIC:
            refusal = self.arming_refusal(situation)
            if refusal is not None:
                return _FAILED, [Outgoing(statustext(refusal, _R.MAV_SEVERITY_CRITICAL), None)]
        self.armed = True
        self.breadcrumbs.start(situation.here_xy)  # SmartRTL's path starts here
        return _ACCEPTED, [Outgoing(statustext("Throttle armed"), None)]

    def arming_refusal(self, situation: ModeSituation) -> str | None:
        """The STATUSTEXT an arming attempt is refused with, or ``None``."""
        if situation.since_boot_s < self.arm_refused_s:
            return f"Arm: {self.arm_refused_reason}"  # the IMUs settling (ins_checks)
        if self.faults.refuse_arming:
            return f"PreArm: {PREARM_FAULT_TEXT}"
        reason = self.prearm_failure(situation)
        return f"Arm: {reason}" if reason is not None else None

    def prearm_failure(self, situation: ModeSituation) -> str | None:
        """Which of Rover's own checks refuses arming now (the text after "Arm: "), or
        ``None``."""
        if self.mode == INITIALISING:
            return "Mode not armable"
        if self.mode == AUTO and not situation.mission_present:
            return "AUTO mode requires a mission"
        if self.mode in _POSITION_MODES and not situation.ekf_ready:
            return "Need Position Estimate"
        if self.params.get("WP_SPEED") < 0:
            return "WP_SPEED too low"
        return None

    def set_mode_from_command(self, base_mode: int, custom_mode: int,
                              situation: ModeSituation) -> tuple[int, list[Outgoing]]:
        """``MAV_CMD_DO_SET_MODE`` and ``SET_MODE``: only custom modes are taken."""
        if not base_mode & _R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return _DENIED, []
        if self.faults.ignore_mode_changes:
            return _ACCEPTED, []  # acknowledged, and not made (AutopilotFaults)
        ok, out = self.set_mode(custom_mode, situation)
        return (_ACCEPTED if ok else _FAILED), out

    def set_mode(self, mode: int, situation: ModeSituation) -> tuple[bool, list[Outgoing]]:
        """Switch mode as Rover's ``set_mode`` does; returns (success, messages)."""
        if mode == self.mode:
            return True, []
        out: list[Outgoing] = []
        if mode not in MODE_NAMES or mode == INITIALISING:
            return False, [Outgoing(statustext(f"No such mode {mode}", _R.MAV_SEVERITY_WARNING),
                                    None)]
        refused = (mode in _EKF_MODES and not situation.ekf_ready) or (
            mode == AUTO and self.faults.refuse_auto)
        if mode == AUTO and not refused and not situation.mission_present:
            out.append(Outgoing(statustext("No Mission. Can't set AUTO.",
                                           _R.MAV_SEVERITY_NOTICE), None))
            refused = True
        if refused or not self._enter(mode, situation):
            out.append(Outgoing(statustext("Flight mode change failed",
                                           _R.MAV_SEVERITY_WARNING), None))
            return False, out
        if self.mode == AUTO:
            situation.mission.stop()
        self.mode = mode
        if mode == AUTO:
            self.auto_waiting_to_start = True
        if mode == GUIDED:
            self.guided_target_xy = None
        # ArduPilot sends one at once.
        out.append(Outgoing(heartbeat_of(self.mode, self.armed), None))
        return True, out

    def mission_start(self, first_item: float, last_item: float, situation: ModeSituation
                      ) -> tuple[int, list[Outgoing]]:
        """``MAV_CMD_MISSION_START``."""
        # Rover: a first or last item is not supported (DENIED); otherwise it is a switch to
        # AUTO, which in AUTO changes nothing (a completed mission is not restarted).
        if first_item != 0 or last_item != 0:
            return _DENIED, []
        if self.faults.ignore_mode_changes:
            return _ACCEPTED, []
        ok, out = self.set_mode(AUTO, situation)
        return (_ACCEPTED if ok else _FAILED), out

    def accept_guided_target(self, here_xy: tuple[float, float],
                             target_xy: tuple[float, float]) -> bool:
        """A GUIDED destination (a mission item sent with current = 2): taken in GUIDED only,
        its leg starting where the rover is."""
        if self.mode != GUIDED:
            return False
        self.guided_origin_xy = here_xy
        self.guided_target_xy = target_xy
        return True

    def _enter(self, mode: int, situation: ModeSituation) -> bool:
        """A mode's own entry (``Mode::_enter``): what it needs, and its destination; False
        when it cannot be entered."""
        here = situation.here_xy
        if mode == RTL:
            if not situation.home_set:
                return False  # ModeRTL::_enter refuses without home
            p = self.params
            self.rtl_target_xy = best_rally_or_home(
                here, (0.0, 0.0), situation.rally_xy,
                limit_km=p.get("RALLY_LIMIT_KM", 0.3),
                include_home=p.get("RALLY_INCL_HOME", 1) >= 1)
        elif mode == SMART_RTL:
            if not self.breadcrumbs.active:
                return False  # no path recorded since arming (AP_SmartRTL::is_active)
            self.return_route = self.breadcrumbs.return_route(
                max(self.params.get("SRTL_ACCURACY", 2.0), 0.0))
        if mode in (RTL, SMART_RTL, GUIDED):
            self.guided_origin_xy = here  # the first leg starts where the rover is
        self.destination_reported = False
        return True
