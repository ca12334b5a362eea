"""The record of a run, in one folder, opened before anything moves and finished whatever the
end (:class:`RunRecord`).

The files:

- ``summary.json``: how the run ended (outcome, kind, reason, exit code, ``partial``), the map
  (path, SHA-256, name), start and goals (local metres and WGS84), the UTC start time, distance
  and time driven, each goal (reached or not, when, where the rover was), the tour asked for
  (for ``run --resume``, :mod:`~rover_nfs.run.record.resume`), waypoints reached, the vehicle's
  parameters and safety state as read, the uploads, warnings, clearances, closest approach,
  versions, and ``record_errors`` (parts that could not be written);
- ``map-source.<ext>`` and ``map.json``: the map file as read, and the map as parsed;
- ``plan.json``: the route as planned; ``mission.waypoints``: the mission (QGC WPL 110);
  ``mission.plan`` and ``mission.geojson``: the mission with the fence uploaded, if any;
- ``telemetry.tlog``: every MAVLink message both ways, as pymavlink and MAVProxy write it;
- ``track.csv`` (streamed as positions arrive), ``track.json``, ``track.gpx``, ``track.kml``:
  the driven track (with the planned route, start and goal in GPX and KML);
- ``route.png``: the map with the planned route and the driven track.
"""

from rover_nfs.run.record.run_record import RECORD_FILES, RunRecord
from rover_nfs.run.record.track import TrackPoint, closest_approach_m, driven_length_m

__all__ = ["RECORD_FILES", "RunRecord", "TrackPoint", "closest_approach_m", "driven_length_m"]
