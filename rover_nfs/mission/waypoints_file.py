"""The QGC WPL 110 ``.waypoints`` text format (Mission Planner, MAVProxy, QGroundControl).

The same text is what MAVProxy's ``wp save`` and ArduPilot's autotest missions keep in ``.txt``
files: :data:`SUFFIXES` are both, and a file is told by its first line (:func:`is_waypoints`).

A first line ``QGC WPL 110``, then one item per line, tab separated::

    INDEX CURRENT FRAME COMMAND PARAM1 PARAM2 PARAM3 PARAM4 X/LAT Y/LON Z/ALT AUTOCONTINUE

Line 0 is home, as every ArduPilot ground station writes it: :func:`loads_waypoints` returns a
mission with ``home_seq0`` set (pass ``home_seq0=False`` for a file meant for a vehicle that
does not reserve seq 0). Numbers are written with Python's shortest exact representation, so
a file read back gives the very same floats (and far more than the 1e-7° the wire keeps; the
``%f`` of many tools keeps only six decimals, 11 cm of latitude).

Frames are written as ``MISSION_ITEM`` has them: an item in an ``_INT`` frame (6
``GLOBAL_RELATIVE_ALT_INT``, 5, 11) is written with its float twin (3, 0, 10). The file holds
degrees as decimal text, never 1e-7° integers, so the twin is what it means. It is what
Mission Planner writes (0 or 3), and what MAVProxy writes for a mission it downloaded from
ArduPilot, which reads 6 back as 3: a mission planned here and its read-back from the vehicle
have the same frames in their files. Files are read with the frames they hold, and an upload
sends every item as ``MISSION_ITEM_INT`` in that frame, as MAVProxy does with its files (so
ArduPilot gets frame 3 in ``MISSION_ITEM_INT`` from every MAVProxy user, and stores 3 and 6
alike). A file written here therefore loads back to the same mission up to that twin (which
:mod:`rover_nfs.mission.verify` treats as equal), and writing it again gives the same text.

:func:`loads_waypoints` / :func:`dumps_waypoints` work on text; :func:`load_waypoints` /
:func:`save_waypoints` are the thin file wrappers.
"""

from __future__ import annotations

import os

from rover_nfs.errors import InputError
from rover_nfs.maps.io import check_save_order, read_text_file, write_text_file
from rover_nfs.maps.wpl import HEADER, format_wpl_number, is_wpl, wpl_rows
from rover_nfs.mission.errors import MissionError
from rover_nfs.mission.model import Frame, Mission, MissionItem, MissionType

__all__ = ["HEADER", "SUFFIXES", "dumps_waypoints", "is_waypoints", "load_waypoints",
           "loads_waypoints", "save_waypoints"]

#: The file extensions of this format: Mission Planner's and QGroundControl's ``.waypoints``,
#: and the ``.txt`` of MAVProxy's ``wp save`` and ArduPilot's autotest missions.
SUFFIXES = (".waypoints", ".txt")
#: What the file wrappers' errors call the file.
_WHAT = "mission file (QGC WPL 110)"
#: The frame each ``_INT`` frame is written as (see the module docstring).
_FILE_FRAME: dict[int, int] = {
    Frame.GLOBAL_INT: Frame.GLOBAL,
    Frame.GLOBAL_RELATIVE_ALT_INT: Frame.GLOBAL_RELATIVE_ALT,
    Frame.GLOBAL_TERRAIN_ALT_INT: Frame.GLOBAL_TERRAIN_ALT,
}


def is_waypoints(text: str) -> bool:
    """Whether ``text`` is QGC WPL text: its first line says so (a ``.txt`` file can be
    anything; this is what tells). A fence in the same text is a map:
    :mod:`rover_nfs.maps.polyfence` reads it.

    >>> is_waypoints("QGC WPL 110\\n"), is_waypoints('{"fileType": "Plan"}')
    (True, False)
    """
    return is_wpl(text)


def dumps_waypoints(mission: Mission) -> str:
    """The mission as QGC WPL 110 text (tab separated, ``\\n`` line ends), ``_INT`` frames
    written as their float twins (6 as 3; see the module docstring).

    The format keeps home at line 0, so the mission must have ``home_seq0`` set (build it with
    ``home_seq0=True`` or add one with :meth:`Mission.with_home`); an empty mission is the
    header alone (what a vehicle with no mission downloads to).
    """
    if mission.mission_type != MissionType.MISSION:
        raise MissionError("the .waypoints format holds flight-plan missions only",
                           value=mission.mission_type.name)
    if not mission.items:
        return HEADER + "\n"
    if not mission.home_seq0:
        raise MissionError(
            "a .waypoints file keeps home at line 0; give the mission a home item first "
            "(Mission.with_home)")
    lines = [HEADER]
    for seq, item in enumerate(mission.items):
        current = 1 if seq == 0 else 0  # as Mission Planner marks home
        fields = [
            str(seq), str(current), str(_FILE_FRAME.get(item.frame, item.frame)),
            str(item.command),
            *(format_wpl_number(v) for v in (item.param1, item.param2, item.param3, item.param4,
                                          item.lat_deg, item.lon_deg, item.alt_m)),
            str(int(item.autocontinue)),
        ]
        lines.append("\t".join(fields))
    return "\n".join(lines) + "\n"


def loads_waypoints(text: str, *, source: str | None = None, home_seq0: bool = True) -> Mission:
    """A mission from QGC WPL 110 text; errors name the line (1-based) and the field."""
    try:
        return _parse(text, home_seq0)
    except InputError as error:
        raise (error.with_source(source) if source else error) from None


def _parse(text: str, home_seq0: bool) -> Mission:
    items: list[MissionItem] = []
    for row in wpl_rows(text, error=MissionError):
        # ``current`` is checked by the row parser, not kept: uploads send current=0.
        try:
            items.append(MissionItem(
                command=row.command, frame=row.frame,
                param1=row.params[0], param2=row.params[1], param3=row.params[2],
                param4=row.params[3], lat_deg=row.x, lon_deg=row.y, alt_m=row.z,
                autocontinue=row.autocontinue,
            ))
        except MissionError as error:
            raise MissionError(error.reason, line=row.line, field=error.field,
                               **({"value": error.value} if error.has_value else {})) from None
    return Mission(tuple(items), MissionType.MISSION, home_seq0=home_seq0 and bool(items))


def load_waypoints(path: str | os.PathLike[str], *, home_seq0: bool = True) -> Mission:
    """Read a ``.waypoints`` or ``.txt`` QGC WPL file (see :func:`loads_waypoints`); a missing
    file, a folder or an unreadable one is a :class:`MissionError` naming it."""
    text = read_text_file(path, what=_WHAT, error=MissionError)
    return loads_waypoints(text, source=str(path), home_seq0=home_seq0)


def save_waypoints(mission: Mission, path: str | os.PathLike[str]) -> None:
    """Write ``mission`` to a ``.waypoints`` or ``.txt`` file (see :func:`dumps_waypoints`):
    the mission first, then the path, as every ``save_*``."""
    check_save_order("save_waypoints", mission, Mission, path)
    write_text_file(path, dumps_waypoints(mission), what=_WHAT, error=MissionError)
