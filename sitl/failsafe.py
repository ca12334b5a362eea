"""What the simulated rover does when something goes wrong: the failsafe actions and the GCS
failsafe, as ArduPilot Rover's ``Rover/failsafe.cpp``, ``Rover/fence.cpp`` and
``Rover/Rover.cpp`` (``gcs_failsafe_check``) do them. Sans-I/O: it reads no clock and changes
no mode itself; :mod:`sitl.vehicle` feeds it the time and carries out what it says.

Actions (``FS_ACTION`` and ``FENCE_ACTION`` share Rover's ``FailsafeAction`` numbers): 0 none,
1 RTL (else HOLD), 2 HOLD, 3 SmartRTL (else RTL, else HOLD), 4 SmartRTL (else HOLD),
5 Terminate (disarm), 6 LOITER (else HOLD). Each mode is tried in turn and the first that the
vehicle accepts is kept (``set_mode`` refuses RTL without home, SmartRTL without a recorded
path, LOITER without a position).

The fence (``Rover::fence_check``): only armed, only at a new breach, and only while the
breach is at most 100 m deep (``AC_FENCE_GIVE_UP_DISTANCE``); further out the action is HOLD,
whatever ``FENCE_ACTION`` says.

The GCS failsafe (``Rover::gcs_failsafe_check`` and ``Rover::failsafe_trigger``):

- only with ``FS_GCS_ENABLE`` 1 or 2, and only once a heartbeat from a ground station has been
  heard since boot: a ``HEARTBEAT`` whose system id is ``MAV_GCS_SYSID`` (ArduPilot 4.7's name
  for ``SYSID_MYGCS``, default 255; ``GCS::sysid_is_gcs``). A vehicle that never heard one
  never fails safe for the lack of it;
- the condition starts when no such heartbeat came for ``FS_GCS_TIMEOUT`` (default 5 s), and
  the failsafe triggers once the condition has lasted more than ``FS_TIMEOUT`` (1.5 s):
  STATUSTEXT "GCS Failsafe" (WARNING). Not in RTL, nor in HOLD unless ``FS_OPTIONS`` bit 0
  ("failsafe active in HOLD"); ArduPilot does not ask whether the vehicle is armed;
- then, in AUTO with ``FS_GCS_ENABLE`` 2, "Failsafe - Continuing Auto Mode" (WARNING) and the
  mission goes on; otherwise ``FS_ACTION``;
- when heartbeats come again: "GCS Failsafe Cleared" (INFO), the mode stays as the failsafe
  left it.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from sitl.vocabulary import HOLD, LOITER, RTL, SMART_RTL

__all__ = [
    "FENCE_GIVE_UP_DISTANCE_M",
    "FailsafeAction",
    "GcsFailsafe",
    "GcsFailsafeSettings",
    "GcsFailsafeVerdict",
    "action_from",
    "modes_to_try",
]

#: Beyond this depth of breach Rover holds instead of ``FENCE_ACTION`` (AC_Fence).
FENCE_GIVE_UP_DISTANCE_M = 100.0

#: ``FS_OPTIONS`` bit 0: the failsafe triggers in HOLD too.
_ACTIVE_IN_HOLD = 1


class FailsafeAction(enum.IntEnum):
    """Rover's ``FailsafeAction`` (the values of ``FS_ACTION`` and ``FENCE_ACTION``)."""

    NONE = 0
    RTL = 1
    HOLD = 2
    SMART_RTL = 3
    SMART_RTL_HOLD = 4
    TERMINATE = 5
    LOITER_HOLD = 6


_MODE_CHAINS: dict[FailsafeAction, tuple[int, ...]] = {
    FailsafeAction.NONE: (),
    FailsafeAction.RTL: (RTL, HOLD),
    FailsafeAction.HOLD: (HOLD,),
    FailsafeAction.SMART_RTL: (SMART_RTL, RTL, HOLD),
    FailsafeAction.SMART_RTL_HOLD: (SMART_RTL, HOLD),
    FailsafeAction.TERMINATE: (),
    FailsafeAction.LOITER_HOLD: (LOITER, HOLD),
}


def action_from(value: float) -> FailsafeAction:
    """The action a parameter value names; an unknown number does nothing, as in Rover's
    ``switch`` without a default."""
    try:
        return FailsafeAction(int(value))
    except ValueError:
        return FailsafeAction.NONE


def modes_to_try(action: FailsafeAction) -> tuple[int, ...]:
    """The modes ``action`` tries, in order (none for NONE and TERMINATE)."""
    return _MODE_CHAINS[action]


@dataclass(frozen=True)
class GcsFailsafeSettings:
    """The parameters the GCS failsafe reads (names as ArduPilot's)."""

    enable: int  #: FS_GCS_ENABLE: 0 off, 1 on, 2 on but continue in AUTO
    gcs_timeout_s: float  #: FS_GCS_TIMEOUT
    fs_timeout_s: float  #: FS_TIMEOUT
    active_in_hold: bool  #: FS_OPTIONS bit 0


@dataclass(frozen=True)
class GcsFailsafeVerdict:
    """What the GCS failsafe decided at one check: texts to send, and whether to act."""

    texts: tuple[tuple[int, str], ...] = ()  #: (MAV_SEVERITY, text)
    act: bool = False  #: take ``FS_ACTION`` now
    continue_auto: bool = False


_WARNING, _INFO = 4, 6


class GcsFailsafe:
    """The GCS failsafe's state: when a ground station was last heard, and whether the
    failsafe has triggered."""

    def __init__(self) -> None:
        self.last_heard_s: float | None = None
        self._since_s: float | None = None  # when the condition began (failsafe.start_time)
        self.triggered = False

    def reset(self) -> None:
        """A reboot: nothing heard yet, nothing triggered."""
        self.last_heard_s = None
        self._since_s = None
        self.triggered = False

    def heard(self, now_s: float) -> None:
        """A heartbeat from the ground station arrived."""
        self.last_heard_s = now_s

    def check(self, now_s: float, settings: GcsFailsafeSettings, mode: int,
              in_auto: bool) -> GcsFailsafeVerdict:
        """Run the check at ``now_s`` (Rover runs it at 10 Hz)."""
        if settings.enable == 0 or self.last_heard_s is None:
            return GcsFailsafeVerdict()
        lost = now_s - self.last_heard_s >= settings.gcs_timeout_s
        if not lost:
            self._since_s = None
            if self.triggered:
                self.triggered = False
                return GcsFailsafeVerdict(texts=((_INFO, "GCS Failsafe Cleared"),))
            return GcsFailsafeVerdict()
        if self._since_s is None:
            # When the silence became a failsafe condition: Rover notices it at its next 10 Hz
            # check; taken exactly, so that a check late by a jump of time decides the same.
            self._since_s = self.last_heard_s + settings.gcs_timeout_s
        if self.triggered or now_s - self._since_s <= settings.fs_timeout_s:
            return GcsFailsafeVerdict()
        if mode == RTL or (mode == HOLD and not settings.active_in_hold):
            return GcsFailsafeVerdict()
        self.triggered = True
        texts: tuple[tuple[int, str], ...] = ((_WARNING, "GCS Failsafe"),)
        if in_auto and settings.enable == 2:
            texts += ((_WARNING, "Failsafe - Continuing Auto Mode"),)
            return GcsFailsafeVerdict(texts=texts, continue_auto=True)
        return GcsFailsafeVerdict(texts=texts, act=True)
