"""Who we are on a MAVLink network: the system and component ids our messages carry, defined
once, and the test of whether a message from the vehicle is addressed to us.

A MAVLink node is a (system, component) pair, and a vehicle answers the pair that asked: its
``MISSION_REQUEST``, ``MISSION_ACK``, ``COMMAND_ACK`` and MAVFTP replies carry the asker's
ids in ``target_system``/``target_component``. Two ground stations with the same pair on one
vehicle take each other's answers, so our default pair must differ from the common ground
stations', which all use system 255: QGroundControl and Mission Planner with component 190
(``MAV_COMP_ID_MISSIONPLANNER``), MAVProxy with 230.

The system stays 255 because ArduPilot treats that one system as its ground station
(``SYSID_MYGCS``, named ``MAV_GCS_SYSID`` in newer firmware; default 255): its GCS failsafe
(``FS_GCS_ENABLE``) counts heartbeats from that system only, it takes ``RC_CHANNELS_OVERRIDE``
and ``MANUAL_CONTROL`` from it only, and with ``SYSID_ENFORCE`` set it ignores other systems.
A vehicle whose parameter says another system wants ours set to match (``--source-system``).
The component is ours alone: 195, ``MAV_COMP_ID_PATHPLANNER`` ("finds an optimal path between
points"), which no common ground station uses. Answers to another station with system 255 are
then told apart by the component.
"""

from __future__ import annotations

from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

__all__ = ["DEFAULT_SOURCE_COMPONENT", "DEFAULT_SOURCE_SYSTEM", "addressed_to",
           "check_source_ids"]

#: Our MAVLink system id unless told otherwise: ArduPilot's default ground-station system.
DEFAULT_SOURCE_SYSTEM = 255
#: Our MAVLink component id unless told otherwise (QGroundControl, Mission Planner: 190;
#: MAVProxy: 230).
DEFAULT_SOURCE_COMPONENT = mavlink2.MAV_COMP_ID_PATHPLANNER


def check_source_ids(system: object, component: object) -> str | None:
    """Why ``system``/``component`` cannot be our ids (``None``: they can). Neither may be 0:
    0 addresses every system or component, so answers to us would be everyone's."""
    for name, value in (("source system", system), ("source component", component)):
        if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= 255:
            return f"the {name} id must be a whole number within 1..255 (got {value!r})"
    return None


def addressed_to(message: Any, system: int, component: int) -> bool:
    """True unless ``message`` names a target other than ``system``/``component`` (messages
    without target fields, and those addressed to 0, "everyone", are everyone's). MAVLink 1
    senders leave out extension fields, which then read 0."""
    if getattr(message, "target_system", 0) not in (0, system):
        return False
    return getattr(message, "target_component", 0) in (0, component)
