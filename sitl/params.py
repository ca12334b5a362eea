"""The simulated rover's parameters and the MAVLink parameter protocol that serves them.

A small subset of ArduPilot Rover's parameters, with Rover's defaults, held as the autopilot
holds them (single floats; integer kinds rounded on set, as ``AP_Param::set_float`` does).
:class:`ParamStore` is sans-I/O: :meth:`ParamStore.handle` takes a decoded ``PARAM_*`` message
and returns the ``PARAM_VALUE`` replies. An unknown name gets no reply, as on ArduPilot.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass

from sitl.codec import MavMessage, float32, mavlink, text_field

__all__ = ["DEFAULT_PARAMS", "ParamDef", "ParamStore", "check_param_name", "unknown_param_reason"]

_REAL32 = mavlink.MAV_PARAM_TYPE_REAL32
_INT8 = mavlink.MAV_PARAM_TYPE_INT8
_INT16 = mavlink.MAV_PARAM_TYPE_INT16
_INT32 = mavlink.MAV_PARAM_TYPE_INT32

_INT_RANGES = {_INT8: (-128, 127), _INT16: (-32768, 32767), _INT32: (-(2**31), 2**31 - 1)}


@dataclass(frozen=True, slots=True)
class ParamDef:
    """One parameter: its name, default and MAVLink type."""

    name: str
    default: float
    param_type: int = _REAL32


#: The parameters served, in index order, with ArduPilot Rover's defaults.
DEFAULT_PARAMS: tuple[ParamDef, ...] = (
    ParamDef("SYSID_THISMAV", 1, _INT16),
    ParamDef("WP_RADIUS", 2.0),  # m: a waypoint counts as reached within this distance
    ParamDef("WP_SPEED", 2.0),  # m/s: AUTO speed (0: use CRUISE_SPEED)
    ParamDef("WP_OVERSHOOT", 2.0),  # m
    ParamDef("CRUISE_SPEED", 2.0),  # m/s
    ParamDef("CRUISE_THROTTLE", 50, _INT8),  # %: the throttle that drives CRUISE_SPEED
    ParamDef("SPEED_MAX", 0.0),  # m/s at full throttle; 0: estimated from the cruise pair
    ParamDef("ATC_ACCEL_MAX", 1.0),  # m/s²: speed change limit
    ParamDef("ATC_STR_RAT_MAX", 120.0),  # deg/s: turn-rate limit
    ParamDef("FENCE_ENABLE", 0, _INT8),
    ParamDef("FENCE_TYPE", 6, _INT8),  # bitmask: 2 circle, 4 polygon
    ParamDef("FENCE_ACTION", 1, _INT8),  # 0 report, 1 RTL, 2 HOLD, 3/4 SmartRTL, 5 disarm, 6 LOITER
    ParamDef("FENCE_MARGIN", 2.0),  # m
    ParamDef("FENCE_RADIUS", 300.0),  # m: circular fence around home
    ParamDef("BRD_SD_FENCE", 0, _INT16),  # kB of SD card for the fence (0: 672 B); at boot
    ParamDef("OA_TYPE", 0, _INT8),  # 0 none, 1 BendyRuler, 2 Dijkstra
    ParamDef("OA_MARGIN_MAX", 5.0),  # m
    ParamDef("MIS_RESTART", 0, _INT8),  # 0 resume, 1 restart when entering AUTO
    ParamDef("MIS_DONE_BEHAVE", 0, _INT8),  # at the end: 0 HOLD, 1 LOITER, 2 ACRO, 3 MANUAL
    ParamDef("ARMING_CHECK", 1, _INT32),
    ParamDef("INITIAL_MODE", 0, _INT8),
    # Failsafe action: 0 none, 1 RTL, 2 HOLD, 3 SmartRTL or RTL, 4 SmartRTL or HOLD, 5 disarm,
    # 6 LOITER or HOLD.
    ParamDef("FS_ACTION", 2, _INT8),
    ParamDef("FS_TIMEOUT", 1.5),  # s: how long a failsafe condition must last
    ParamDef("FS_GCS_ENABLE", 0, _INT8),  # GCS failsafe: 0 off, 1 on, 2 on but continue in AUTO
    # Throttle (RC) failsafe: 0 off, 1 on, 2 on but continue in AUTO. Rover's default; the
    # simulated rover has no RC input, so it never acts.
    ParamDef("FS_THR_ENABLE", 1, _INT8),
    ParamDef("RALLY_INCL_HOME", 1, _INT8),  # RTL may go to home when it is the nearest
    ParamDef("RALLY_LIMIT_KM", 0.5),  # km: rally points further than this are ignored (Rover)
    ParamDef("FS_GCS_TIMEOUT", 5.0),  # s: no ground-station heartbeat for this long starts it
    ParamDef("FS_OPTIONS", 0, _INT32),  # bit 0: the failsafe acts in HOLD too
    ParamDef("MAV_GCS_SYSID", 255, _INT16),  # the ground station's system id (SYSID_MYGCS)
    ParamDef("SRTL_ACCURACY", 2.0),  # m: SmartRTL's breadcrumbs are at least this far apart
    ParamDef("SRTL_POINTS", 300, _INT16),  # SmartRTL's path holds this many points at most
    # How Rover drives a route (AR_WPNav, AR_PivotTurn, AR_AttitudeControl), with its defaults:
    # served as Rover serves them, so a ground station (and rover-nfs's corner model) reads the
    # values a real Rover holds instead of waiting out names the vehicle lacks. The simulated
    # rover's corner blend uses WP_SPEED, WP_RADIUS and ATC_ACCEL_MAX of these.
    ParamDef("WP_ACCEL", 0.0),  # m/s² (0: ATC_ACCEL_MAX)
    ParamDef("WP_JERK", 0.0),  # m/s³ (0: numerically the acceleration)
    ParamDef("ATC_DECEL_MAX", 0.0),  # m/s² (0: ATC_ACCEL_MAX)
    ParamDef("ATC_TURN_MAX_G", 0.6),  # g: lateral acceleration limit
    ParamDef("TURN_RADIUS", 0.9),  # m
    ParamDef("WP_PIVOT_ANGLE", 60, _INT16),  # deg: a skid-steering rover pivots beyond this
    ParamDef("WP_PIVOT_RATE", 60, _INT16),  # deg/s
    ParamDef("WP_PIVOT_DELAY", 0.0),  # s
)


def unknown_param_reason(
    name: str, definitions: tuple[ParamDef, ...] = DEFAULT_PARAMS
) -> str | None:
    """Why ``name`` is not a parameter of the simulated rover, with the closest names
    (``None`` when it is one)."""
    names = [d.name for d in definitions]
    if name in names:
        return None
    close = difflib.get_close_matches(name, names, n=3, cutoff=0.5)
    if close:
        return f"unknown parameter {name!r}; did you mean {' or '.join(close)}?"
    return f"unknown parameter {name!r}; the simulated rover has {', '.join(names)}"


def check_param_name(name: str, definitions: tuple[ParamDef, ...] = DEFAULT_PARAMS) -> None:
    """ValueError (naming the closest parameters) unless ``name`` is a parameter."""
    reason = unknown_param_reason(name, definitions)
    if reason is not None:
        raise ValueError(reason)


class ParamStore:
    """Parameter values by name, and the ``PARAM_REQUEST_LIST``/``_READ``/``PARAM_SET`` protocol."""

    def __init__(
        self,
        definitions: tuple[ParamDef, ...] = DEFAULT_PARAMS,
        overrides: Mapping[str, float] | None = None,
    ) -> None:
        self._defs = {d.name: d for d in definitions}
        self._order = [d.name for d in definitions]
        self._values = {d.name: self._coerce(d, d.default) for d in definitions}
        for name, value in (overrides or {}).items():
            reason = unknown_param_reason(name, definitions)
            if reason is not None:
                raise KeyError(reason)
            self.set(name, value)

    @staticmethod
    def _coerce(definition: ParamDef, value: float) -> float:
        if definition.param_type == _REAL32:
            return float32(float(value))
        # AP_Param::set_float nudges by 0.01 before truncating, so 2.999999 becomes 3.
        nudged = value + (0.01 if value >= 0 else -0.01)
        low, high = _INT_RANGES.get(definition.param_type, (-(2**31), 2**31 - 1))
        return float(min(max(math.trunc(nudged), low), high))

    def __getitem__(self, name: str) -> float:
        return self._values[name]

    def get(self, name: str, default: float = 0.0) -> float:
        """The value of ``name``, or ``default`` for an unknown name."""
        return self._values.get(name, default)

    def set(self, name: str, value: float) -> float:
        """Set ``name`` (KeyError if unknown); returns the value as stored."""
        stored = self._coerce(self._defs[name], value)
        self._values[name] = stored
        return stored

    def as_dict(self) -> dict[str, float]:
        """A copy of every value, by name."""
        return dict(self._values)

    def _value_message(self, name: str) -> MavMessage:
        definition = self._defs[name]
        return mavlink.MAVLink_param_value_message(
            name.encode("ascii"), self._values[name], definition.param_type,
            len(self._order), self._order.index(name),
        )

    def handle(self, message: MavMessage) -> list[MavMessage]:
        """The ``PARAM_VALUE`` replies to one ``PARAM_*`` request (other messages: none)."""
        kind = message.get_type()
        if kind == "PARAM_REQUEST_LIST":
            return [self._value_message(name) for name in self._order]
        if kind == "PARAM_REQUEST_READ":
            index = int(message.param_index)
            if index >= 0:
                if index >= len(self._order):
                    return []
                return [self._value_message(self._order[index])]
            name = text_field(message.param_id)
            return [self._value_message(name)] if name in self._defs else []
        if kind == "PARAM_SET":
            name = text_field(message.param_id)
            value = float(message.param_value)
            if name not in self._defs or not math.isfinite(value):
                return []
            self.set(name, value)
            return [self._value_message(name)]
        return []
