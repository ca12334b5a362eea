"""Mission files of every format, read by what they hold and written by their extension.

What ``upload`` reads and ``mission`` and ``download`` write: QGC WPL 110 text
(``.waypoints``, or the ``.txt`` of MAVProxy's ``wp save`` and ArduPilot's autotest missions),
QGroundControl's ``.plan`` and, to write only, GeoJSON for a map viewer. A file is read by its
content (its first line, or its JSON), so a ``.txt`` is taken for what it is.
"""

from __future__ import annotations

import os
from pathlib import Path

from rover_nfs.maps.io import read_text_file
from rover_nfs.mission import waypoints_file
from rover_nfs.mission.errors import MissionError
from rover_nfs.mission.geojson_export import save_geojson
from rover_nfs.mission.plan_file import Plan, loads_plan, save_plan
from rover_nfs.mission.waypoints_file import is_waypoints, loads_waypoints, save_waypoints

__all__ = ["FENCE_SUFFIXES", "READ_SUFFIXES", "WRITE_SUFFIXES", "load_mission_file",
           "save_mission_file"]

#: The extensions a mission is read from.
READ_SUFFIXES = (*waypoints_file.SUFFIXES, ".plan")
#: The extensions a mission is written to.
WRITE_SUFFIXES = (*READ_SUFFIXES, ".geojson")
#: The formats that hold a fence as well.
FENCE_SUFFIXES = (".plan", ".geojson")


def load_mission_file(path: str | os.PathLike[str], *, home_seq0: bool = True) -> Plan:
    """The mission (and a ``.plan``'s fence and rally points) in file ``path``, told by its
    content: QGC WPL text, or ``.plan`` JSON, whatever the extension says.

    Raises
    ------
    MissionError
        No such file, a folder, an unreadable file, neither format, or a bad mission; the
        message names the file (and line or key).
    """
    source = str(path)
    text = read_text_file(path, what="mission file", error=MissionError)
    if is_waypoints(text):
        return Plan(loads_waypoints(text, source=source, home_seq0=home_seq0))
    if text.lstrip("\ufeff").lstrip().startswith("{"):
        return loads_plan(text, source=source, home_seq0=home_seq0)
    first = text.lstrip().splitlines()[0][:40]
    raise MissionError("not a mission file: expected QGC WPL 110 text (.waypoints or .txt, "
                       "first line 'QGC WPL 110') or a QGroundControl .plan (JSON)",
                       source=source, line=1, value=first)


def save_mission_file(plan: Plan, path: str | os.PathLike[str]) -> None:
    """Write ``plan`` to ``path`` in the format its extension names (one of
    :data:`WRITE_SUFFIXES`); a fence goes only into the formats of :data:`FENCE_SUFFIXES`."""
    suffix = Path(path).suffix.lower()
    if suffix in waypoints_file.SUFFIXES:
        save_waypoints(plan.mission, path)
    elif suffix == ".plan":
        save_plan(plan, path)
    elif suffix == ".geojson":
        save_geojson(plan.mission, path, fence=plan.fence, rally=plan.rally,
                     home=plan.planned_home)
    else:
        raise MissionError(f"the extension picks the format: use one of "
                           f"{', '.join(WRITE_SUFFIXES)}", source=str(path), value=suffix)
