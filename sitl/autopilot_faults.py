"""Faults of the simulated autopilot: ways an ArduPilot-like vehicle misbehaves that a ground
station must survive, each a named switch, all off by default.

:class:`AutopilotFaults` is held by :class:`~sitl.vehicle.Vehicle` (``Vehicle.faults``, given
as ``VehicleConfig.faults`` and settable at run time). Each fault is applied where the
behaviour it bends lives: mode changes in :mod:`sitl.modes`, arming in :mod:`sitl.modes`
(``arming_refusal``), the current item in :mod:`sitl.vehicle` (``Vehicle._set_current``, the
one path of ``MAV_CMD_DO_SET_MISSION_CURRENT`` and ``MISSION_SET_CURRENT``), starting the
mission and the wheels' steering in :mod:`sitl.vehicle`'s physics step (with
:func:`sitl.kinematics.circling`). Faults of the *link* (lost message types, silence) are
:mod:`sitl.faults`'s, not these. Sans-I/O.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["PREARM_FAULT_TEXT", "AutopilotFaults"]

#: The pre-arm failure ``refuse_arming`` reports (after "PreArm: "): a check the simulated
#: rover does not otherwise model, so that it cannot be cured by anything the ground does.
PREARM_FAULT_TEXT = "Battery below minimum"


@dataclass
class AutopilotFaults:
    """Switches of autopilot misbehaviour; see the module docstring. Mutable: a test turns one
    on in the middle of a run."""

    ignore_mode_changes: bool = False
    """Mode changes asked by the ground are acknowledged ACCEPTED and not made (a firmware
    or companion overriding the mode): a ground station must believe the heartbeat, not the
    acknowledgement."""
    refuse_auto: bool = False
    """Every change to AUTO is refused ("Flight mode change failed", FAILED) although home is
    set, as while the EKF's position is not yet good enough to navigate: a ground station must
    retry within its bound rather than give up at the first refusal."""
    ignore_set_current: bool = False
    """Setting the current mission item is refused (``COMMAND_ACK`` FAILED, nothing for
    ``MISSION_SET_CURRENT``) and the item stays: a ground station must not start a mission it
    could not rewind, nor wait for ever."""
    refuse_arming: bool = False
    """Arming is refused with "PreArm: Battery below minimum" (the prefix older ArduPilot
    releases gave every refusal), a reason that never clears: a ground station must stop
    trying and say why."""
    mission_stays_stopped_in_auto: bool = False
    """Entering AUTO leaves the mission stopped (``MISSION_CURRENT`` never says active, the
    rover stands still): a ground station must not wait for ever in AUTO, nor count it as
    driving."""
    circling: bool = False
    """While driving, the rover turns as hard as it can at its set speed (a steering fault):
    it moves without getting anywhere, and a ground station must see the lack of progress
    although the speed looks healthy."""
