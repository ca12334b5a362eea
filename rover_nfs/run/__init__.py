"""Running a mission on a rover: readiness, arming, AUTO, following it, stopping it.

- :mod:`~rover_nfs.run.telemetry`: what the vehicle last said about itself, from its messages.
- :mod:`~rover_nfs.run.sequencer`: the run as a sans-I/O state machine (wait until ready,
  leave an old AUTO, set the first item, arm, AUTO, confirm the mission runs, follow to an end
  seen in any of the vehicle's signals, a no-progress watchdog, HOLD on a stop), fed messages
  and ``now``.
- :mod:`~rover_nfs.run.arming_refusals`: ArduPilot's reasons for refusing to arm ("PreArm: ...",
  "Arm: ..."), sorted into those that clear by themselves and those that need someone.
- :mod:`~rover_nfs.run.position`: where the vehicle stands, checked (the vehicle commands and
  the small exchanges it and the run use, parameters, a mode change, waiting for a position,
  are the protocol layer's: :mod:`~rover_nfs.protocol.commands`,
  :mod:`~rover_nfs.protocol.exchanges`).
- :mod:`~rover_nfs.run.corners`: the flat allowance (``corners="wide"``: the clearance +
  ``WP_RADIUS`` everywhere) so that the corners Rover cuts still keep the clearance asked for;
  by default the corners are placed instead (:mod:`rover_nfs.planning.driving`).
- :mod:`~rover_nfs.run.goals`: the goals of a run through several, each reached at the first
  of the vehicle's signals for it, and the hold at each (no stall).
- :mod:`~rover_nfs.run.progress` and :mod:`~rover_nfs.run.record`: the mission's waypoints and
  distance left, and the run record, opened before anything moves and finished whatever the
  end (map, plan, mission and fence, telemetry log, driven track, picture, summary).
- :mod:`~rover_nfs.run.params`, :mod:`~rover_nfs.run.driver`: parameters (and putting back
  those a run set), and the run, each through the link's one loop.
- :mod:`~rover_nfs.run.vehicle_safety` reads the vehicle's own safety state (fence, failsafes,
  home, rally points); :mod:`~rover_nfs.run.safety` holds it as a value and checks a route
  against it before arming, with :mod:`~rover_nfs.run.fence_zones` (where a route first
  breaks a fence zone) and :mod:`~rover_nfs.run.return_paths` (RTL's straight lines).
- :mod:`~rover_nfs.run.vehicle_map`: the fence the vehicle holds as a map (MAP ``vehicle:``),
  downloaded with its rally points, home and ``FENCE_OPTIONS``.
- :mod:`~rover_nfs.run.field`: :class:`FieldRun`, the Python API for field run scripts.
"""

from rover_nfs.run.driver import RunResult
from rover_nfs.run.field import FieldRun, hold
from rover_nfs.run.sequencer import RunConfig

__all__ = ["FieldRun", "RunConfig", "RunResult", "hold"]
