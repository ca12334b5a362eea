"""sitl: a simulated ArduPilot Rover that speaks MAVLink, for testing ground stations.

An independent program (``python -m sitl``, ``rover-nfs sitl``) that behaves on the wire like
ArduPilot Rover: heartbeats and telemetry, the mission protocol for missions, fences and rally
points with ArduPilot's quirks, MAVFTP with ArduPilot's ``@MISSION`` files (``mission.dat``,
``fence.dat``, ``rally.dat``: read, CRC32, and written whole, stored when the file is closed),
parameters, commands and modes, a rover that drives missions in AUTO cutting corners within
``WP_RADIUS``, a collision monitor and a fault-injecting link.
It shares no protocol code with the ground side.

Python API::

    from sitl import SimulatedRover, SitlConfig, FaultConfig

    config = SitlConfig(listen=["tcp:127.0.0.1:0"], speedup=20.0, ekf_delay_s=0.5,
                        faults=FaultConfig(loss=0.2, seed=1))
    with SimulatedRover(config) as rover:
        url = rover.endpoints[0]          # "tcp:127.0.0.1:<the real port>"
        ...                               # connect a ground station to url
        state = rover.wait_for(lambda s: s.ekf_ready, timeout_s=5)
        state.mode, state.armed, state.mission_items, state.track

- :class:`SitlConfig`: every option (the CLI's flags as fields); :class:`FaultConfig`: loss,
  duplication, reordering, latency and baud rate of the link, seeded, and ``drop_types``,
  message types always lost from vehicle to ground.
- :class:`SimulatedRover`: ``start()``/``stop()`` (idempotent; stop joins the thread and
  closes every socket) or a ``with`` block; ``endpoints``; ``state`` (a :class:`RoverState`
  snapshot); ``wait_for(predicate, timeout_s)``; ``set_param(name, value)``;
  ``set_wheels_blocked(blocked)`` (a stalled rover); ``reboot()``, ``schedule_reboot(n)``;
  ``summary()``.
- ``SitlConfig(listen=["pty:57600"])`` (``--listen pty:57600[:LINK]``): on a serial device, a
  pseudo-terminal paced like a 57600-baud radio, with the ground radio's ``RADIO_STATUS``;
  ``serial_devices`` names it (``endpoints`` gives ``/dev/pts/3,57600``), ``unplug()`` and
  ``replug(link=...)`` take it away and bring it back.
- ``SitlConfig(ftp=False)`` (``--no-ftp``): a vehicle without MAVFTP;
  ``SitlConfig(storage_ready_s=1.5)`` (``--storage-ready-delay``, the default): ArduPilot's
  first moments after each boot, when the mission storage has no room (0: ready at once);
  ``SitlConfig(arm_refused_s=24)`` (``--arm-refused-s``): arming refused after each boot with
  "Arm: Accels/Gyros inconsistent", as while ArduPilot's IMUs settle (0, the default: none).
- Safety behaviours set by parameters, as ArduPilot Rover's: ``FENCE_ACTION`` 0..6, RTL to
  the nearest rally point or home, SmartRTL, the GCS failsafe (``FS_GCS_ENABLE``,
  ``FS_ACTION``, ``FS_TIMEOUT``, ``FS_GCS_TIMEOUT``, ``MAV_GCS_SYSID``).
- Clocks: :class:`RealClock` (``speedup``) and :class:`ManualClock` (moves only when told)
  for the vehicle; the link, and the mission protocol's and MAVFTP's timers, stay on wall time
  (``SitlConfig.protocol_clock``).

Layout, one job per module: :mod:`sitl.clock` (simulated time), :mod:`sitl.codec` (the
MAVLink 2 dialect and unit conversions), :mod:`sitl.signing` (MAVLink 2 signing:
``SitlConfig(signing_key=...)``, ``SETUP_SIGNING``), :mod:`sitl.mission_items` (how items are
stored and read back), :mod:`sitl.mission_server` (the mission protocol state machine),
:mod:`sitl.ftp_server` (the MAVFTP state machine), :mod:`sitl.mission_files` (the
``@MISSION`` files it serves), :mod:`sitl.crc` (ArduPilot's CRC-32), :mod:`sitl.params`
(parameters), :mod:`sitl.kinematics` (rover motion),
:mod:`sitl.navigation` (running a mission in AUTO), :mod:`sitl.geofence`,
:mod:`sitl.failsafe` (failsafe and fence actions, the GCS failsafe), :mod:`sitl.return_path`
(RTL's destination, SmartRTL's path),
:mod:`sitl.vocabulary` (mode numbers and names, STATUSTEXT), :mod:`sitl.telemetry`,
:mod:`sitl.collision`, :mod:`sitl.modes` (modes and arming), :mod:`sitl.commands`,
:mod:`sitl.vehicle` (the autopilot, holding those parts), :mod:`sitl.autopilot_faults`
(ways the autopilot misbehaves, off by default), :mod:`sitl.faults` (the faulty link),
:mod:`sitl.transport` (sockets), :mod:`sitl.pty_link` (the serial device),
:mod:`sitl.server` (the runtime) and :mod:`sitl.cli` (the command line). Everything except
transport, pty_link, server and cli is sans-I/O and reads no clock.
"""

from sitl.clock import ManualClock, RealClock, SimClock
from sitl.faults import FaultConfig
from sitl.mission_items import StoredItem
from sitl.server import RoverState, SimulatedRover, SitlConfig

__all__ = [
    "FaultConfig",
    "ManualClock",
    "RealClock",
    "RoverState",
    "SimClock",
    "SimulatedRover",
    "SitlConfig",
    "StoredItem",
]
