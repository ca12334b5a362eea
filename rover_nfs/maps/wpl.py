"""The rows of QGC WPL 110 text, the one line parser of the format for every file that uses it.

A first line ``QGC WPL 110``, then one item per line, tab separated (any whitespace is
accepted, as MAVProxy and Mission Planner accept it)::

    INDEX CURRENT FRAME COMMAND PARAM1 PARAM2 PARAM3 PARAM4 X/LAT Y/LON Z/ALT AUTOCONTINUE

Blank lines are skipped; a line starting with ``#`` is the comment of the item after it (as
pymavlink's ``MissionItemProtocol`` reads and writes it: ``# text`` above the row).
The same text holds a mission (:mod:`rover_nfs.mission.waypoints_file`, which builds mission
items from the rows) or a fence (:mod:`rover_nfs.maps.polyfence`, which builds a map from
them): this module reads the rows for both, and checks what every row must be (twelve
fields, numbered 0, 1, 2, ..., numbers where numbers belong, autocontinue 0 or 1). What the
commands mean is left to the callers.

Errors are the caller's kind (a mission file's ``MissionError``, a map's ``MapError``) and
name the line (1-based), the field and the value. Pure: text in, rows out.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from decimal import Decimal

from rover_nfs.errors import InputError, MapError

__all__ = ["FIELDS", "HEADER", "WplRow", "format_wpl_number", "is_wpl", "wpl_rows"]

HEADER = "QGC WPL 110"
#: The names of a row's twelve fields, as errors call them.
FIELDS = ("index", "current", "frame", "command", "param1", "param2", "param3", "param4",
          "x/latitude", "y/longitude", "z/altitude", "autocontinue")

#: Makes the error a bad row raises (``MissionError``, ``MapError``, ...).
ErrorType = Callable[..., InputError]


@dataclass(frozen=True, slots=True)
class WplRow:
    """One item line: its 1-based ``line`` in the text, its fields as numbers, and the
    comment above it (``None``: none)."""

    line: int
    index: int
    current: int
    frame: int
    command: int
    params: tuple[float, float, float, float]
    x: float
    y: float
    z: float
    autocontinue: bool
    comment: str | None = None


def format_wpl_number(value: float) -> str:
    """Shortest text that reads back as exactly ``value``, never in exponent notation (the
    ``%f`` of many tools keeps six decimals, 11 cm of latitude).

    >>> format_wpl_number(-35.36326), format_wpl_number(2.5e-08), format_wpl_number(4)
    ('-35.36326', '0.000000025', '4.0')
    """
    if math.isnan(value):
        return "nan"
    text = repr(float(value))
    if "e" in text or "E" in text:
        # Decimal spells the same shortest digits out in full (2.2e-16 → 0.00…022), which
        # every reader parses back to the same float; a fixed "%.17f" would round them away.
        text = format(Decimal(text), "f")
    return text


def is_wpl(text: str) -> bool:
    """Whether ``text`` is QGC WPL text: its first line says so (a ``.txt`` file can be
    anything; this is what tells).

    >>> is_wpl("QGC WPL 110\\n"), is_wpl('{"fileType": "Plan"}')
    (True, False)
    """
    return text.lstrip("\ufeff").lstrip().startswith("QGC WPL")


def _parse_int(text: str, name: str, line: int, error: ErrorType) -> int:
    try:
        return int(text)
    except ValueError:
        raise error("expected an integer", line=line, field=name, value=text) from None


def _parse_float(text: str, name: str, line: int, error: ErrorType) -> float:
    try:
        return float(text)
    except ValueError:
        raise error("expected a number", line=line, field=name, value=text) from None


def wpl_rows(text: str, *, error: ErrorType = MapError) -> list[WplRow]:
    """The item rows of QGC WPL 110 ``text``, in order; ``error`` for a bad header or row.

    >>> rows = wpl_rows("QGC WPL 110\\n0\\t0\\t0\\t5001\\t4\\t0\\t0\\t0\\t-35.1\\t149.2\\t0\\t1\\n")
    >>> rows[0].line, rows[0].command, rows[0].params[0], rows[0].x
    (2, 5001, 4.0, -35.1)
    """
    lines = text.lstrip("\ufeff").splitlines()
    if not lines or lines[0].strip() != HEADER:
        raise error(f"not a waypoints file: the first line must be {HEADER!r}", line=1,
                    value=lines[0] if lines else "")
    rows: list[WplRow] = []
    comment: str | None = None
    for line_no, raw in enumerate(lines[1:], start=2):
        stripped = raw.strip()
        if stripped.startswith("#"):
            comment = stripped[1:].strip() or None
            continue
        if not stripped:
            continue
        p = stripped.split()
        try:
            # The plain row in one go (a fence of 10,000 trees is over 100,000 rows: a
            # checked call per field cost a quarter more); the checks below say what is wrong.
            autocontinue = int(p[11])
            row = WplRow(line_no, int(p[0]), int(p[1]), int(p[2]), int(p[3]),
                         (float(p[4]), float(p[5]), float(p[6]), float(p[7])),
                         float(p[8]), float(p[9]), float(p[10]), autocontinue == 1, comment)
            plain = (len(p) == len(FIELDS) and row.index == len(rows)
                     and autocontinue in (0, 1))
        except (ValueError, IndexError):
            plain = False
        if not plain:
            _check_row(line_no, p, len(rows), error)
            raise AssertionError(f"line {line_no}: a row the checks pass reads in one go")
        rows.append(row)
        comment = None
    return rows


def _check_row(line_no: int, parts: list[str], expected_index: int, error: ErrorType) -> None:
    """Raise ``error`` for the first thing wrong with the row, field by field."""
    if len(parts) != len(FIELDS):
        raise error(f"expected {len(FIELDS)} tab-separated fields", line=line_no,
                    value=len(parts))
    seq = _parse_int(parts[0], "index", line_no, error)
    if seq != expected_index:
        raise error(f"items must be numbered 0, 1, 2, ...: expected {expected_index}",
                    line=line_no, field="index", value=seq)
    _parse_int(parts[1], "current", line_no, error)
    autocontinue = _parse_int(parts[11], "autocontinue", line_no, error)
    if autocontinue not in (0, 1):
        raise error("autocontinue must be 0 or 1", line=line_no, field="autocontinue",
                    value=autocontinue)
    for i in range(4, 11):
        _parse_float(parts[i], FIELDS[i], line_no, error)
    _parse_int(parts[3], "command", line_no, error)
    _parse_int(parts[2], "frame", line_no, error)
