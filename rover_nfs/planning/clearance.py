"""The clearance every entry point plans with unless told otherwise, and its one check.

``rover_nfs.plan()``, ``prepare()``, ``FieldRun`` and every ``rover-nfs`` command take their
default from :data:`DEFAULT_CLEARANCE_M`, so a route planned from Python is the route the
command line plans for the same map.
"""

from __future__ import annotations

import math

from rover_nfs.errors import InputError
from rover_nfs.maps.model import MAX_EXTENT_M
from rover_nfs.text import short_number

__all__ = ["DEFAULT_CLEARANCE_M", "check_clearance_m"]

#: Metres every leg keeps from every obstacle and from the boundary unless told otherwise: a
#: route that grazes obstacle corners is never what a rover should drive.
DEFAULT_CLEARANCE_M = 1.0


def check_clearance_m(value: object, *, field: str = "clearance_m") -> float:
    """``value`` as a clearance in metres: a real number, finite, >= 0 and at most the
    largest map's extent; :class:`InputError` (naming ``field`` and the value) otherwise.

    >>> check_clearance_m(2)
    2.0
    >>> check_clearance_m(-1)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    rover_nfs.errors.InputError: clearance_m: must be a finite number of metres >= 0 ... (got -1)
    """
    # bool is an int to Python, and True metres is a mistake, not 1 m.
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"must be a number of metres, not {type(value).__name__}",
                         field=field, value=value)
    if not (math.isfinite(value) and 0.0 <= value <= MAX_EXTENT_M):
        raise InputError(f"must be a finite number of metres >= 0 and at most "
                         f"{short_number(MAX_EXTENT_M)}", field=field, value=value)
    return float(value)
