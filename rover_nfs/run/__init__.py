"""Running a mission on a rover: readiness, arming, AUTO, following it, stopping it.

- :mod:`~rover_nfs.run.commands`: the vehicle commands (arm, mode, message requests) as
  pymavlink messages; Rover's mode numbers.
- :mod:`~rover_nfs.run.telemetry`: what the vehicle last said about itself, from its messages.
- :mod:`~rover_nfs.run.sequencer`: the run as a sans-I/O state machine (wait until ready, arm,
  AUTO confirmed by the heartbeat, follow, HOLD on a stop), fed messages and ``now``.
- :mod:`~rover_nfs.run.corners`: the clearance to plan with so that the corners Rover cuts
  (it turns once within ``WP_RADIUS``) still keep the clearance asked for.
- :mod:`~rover_nfs.run.progress` and :mod:`~rover_nfs.run.record`: distance left, and the run
  record written at the end (plan, mission, driven track, picture).
- :mod:`~rover_nfs.run.params`, :mod:`~rover_nfs.run.driver`: the I/O: parameters, and the loop
  that runs the sequencer over a vehicle link.
- :mod:`~rover_nfs.run.field`: :class:`FieldRun`, the Python API for field run scripts.
"""

from rover_nfs.run.driver import RunResult
from rover_nfs.run.field import FieldRun, hold
from rover_nfs.run.sequencer import RunConfig

__all__ = ["FieldRun", "RunConfig", "RunResult", "hold"]
