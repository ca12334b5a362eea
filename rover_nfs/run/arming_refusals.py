"""Why an ArduPilot vehicle refuses to arm, and whether that reason clears by itself.

ArduPilot reports each failing arming check as a STATUSTEXT of severity CRITICAL
(``AP_Arming::check_failed``): "Arm: <reason>" while an arming attempt runs its checks
(``running_arming_checks``), "PreArm: <reason>" from the periodic pre-arm report (every 30 s
while disarmed, ``AP_Arming::update``); older releases said "PreArm: " for both. One attempt
may report several reasons (every check runs).

:data:`REASONS` sorts the reasons from ``libraries/AP_Arming/AP_Arming.cpp`` and
``Rover/AP_Arming_Rover.cpp`` (and the libraries whose messages they pass on: AHRS, EKF, GPS,
fence) into those that clear by themselves, as the vehicle settles after boot (IMUs agreeing,
gyro calibration, EKF start, GPS fix, home), and those that need someone (a battery, a safety
switch, a transmitter, a calibration, a fence the vehicle is outside of, a mode, a parameter,
a reboot). A reason in neither list is unknown: worth a few more attempts, no more. Pure data
and a lookup; no I/O.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

__all__ = ["PREFIXES", "REASONS", "ArmingRefusal", "Clears", "refusal_from_text"]

#: The prefixes of ArduPilot's arming refusals.
PREFIXES = ("PreArm: ", "Arm: ")


class Clears(enum.Enum):
    """Whether a refusal's reason goes away without anyone doing anything."""

    BY_ITSELF = "clears by itself"
    NEVER = "does not clear by itself"
    UNKNOWN = "not known to clear by itself"


#: (text the reason contains, lower case; whether it clears by itself), the first match
#: deciding: the specific before the general ("fence requires position" before "fence").
REASONS: tuple[tuple[str, bool], ...] = (
    # The vehicle settling after boot: IMUs, gyro calibration, AHRS/EKF, GPS, home.
    ("accels/gyros inconsistent", True),  # ins_checks: IMUs must agree for 10 s
    ("accels inconsistent", True),
    ("gyros inconsistent", True),
    ("gyros not calibrated", True),  # the gyro calibration at boot
    ("calibrating", True),
    ("system not initialised", True),  # AP_Arming_Rover: still starting
    ("waiting for", True),  # "AHRS: waiting for home", "EKF3 waiting for GPS config data"
    ("ahrs", True),  # AP_Arming_Rover's "AHRS: ..." (EKF not started, not healthy yet)
    ("ekf", True),  # "EKF3 ...", "EKF failsafe", "EKF attitude is bad"
    ("need position estimate", True),  # AP_Arming_Rover: the EKF has no position yet
    ("fence requires position", True),  # AC_Fence: the same, for the fence's check
    # AC_PolyFence_loader loads the stored fence only once the EKF has an origin
    # (load_from_storage): until then "Polygon fence(s) invalid". Seen on Rover SITL with a
    # fence uploaded at boot: gone within a second of "EKF3 IMU0 origin set". A fence that
    # cannot load at all keeps it, and the run waits for its --ready-timeout.
    ("polygon fence(s) invalid", True),
    ("need 3d fix", True),
    ("bad gps position", True),  # gps_checks: no 3D fix, or home not set yet
    ("gps", True),  # "GPS 1: Bad fix", "GPS is not healthy", "GPS and AHRS differ by ..."
    # Someone has to act: hardware, transmitter, calibration, position, configuration.
    ("battery", False),  # "Battery below minimum", "Battery 1 voltage ... below minimum"
    ("safety switch", False),  # "Hardware safety switch": someone must press it
    ("throttle", False),  # "Throttle (RC3) is not neutral", "Non-zero throttle"
    ("radio failsafe", False),  # the transmitter is off or out of range
    ("rc not calibrated", False),
    ("radio min too high", False),
    ("radio max too low", False),
    ("is greater than trim", False),  # "RC3 minimum is greater than trim", SERVOn too
    ("is less than trim", False),
    ("fence", False),  # "Check fence", "Vehicle breaching Polygon fence"
    ("mode not armable", False),
    ("mode not rudder-armable", False),
    ("mission", False),  # "AUTO mode requires a mission"
    ("logging failed", False),
    ("no sd card", False),
    ("requires reboot", False),  # a calibration or a setting takes effect after a reboot
    ("compass not calibrated", False),
    ("3d accel calibration needed", False),
    ("compass offsets too high", False),
    ("check mag field", False),
    ("compasses inconsistent", False),
    ("check board voltage", False),
    ("internal errors", False),
    ("wp_speed too low", False),
    ("motors:", False),  # "Motors: Check frame class and type"
    ("disarm switch", False),
    ("emergency stop", False),
    ("crashdump data detected", False),
    ("sailing enabled with no windvane", False),
)


@dataclass(frozen=True)
class ArmingRefusal:
    """One refusal text: the whole text, the reason after the prefix, and whether it clears."""

    text: str
    reason: str
    clears: Clears


def refusal_from_text(text: str) -> ArmingRefusal | None:
    """The refusal ``text`` states, or ``None`` when it is no arming refusal."""
    for prefix in PREFIXES:
        if text.startswith(prefix):
            reason = text[len(prefix):].strip()
            break
    else:
        return None
    lowered = reason.lower()
    for needle, clears in REASONS:
        if needle in lowered:
            return ArmingRefusal(text, reason, Clears.BY_ITSELF if clears else Clears.NEVER)
    return ArmingRefusal(text, reason, Clears.UNKNOWN)
