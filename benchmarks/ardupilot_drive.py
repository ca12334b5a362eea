"""Drive missions on ArduPilot Rover SITL and record the track (for the benchmarks that compare
with it: ``corner_model.py``, ``oa_compare.py``).

A small MAVLink ground station on pymavlink: parameters read and set, mission and fence
uploaded by the mission protocol, armed, AUTO, and the track recorded from
``GLOBAL_POSITION_INT`` at 20 Hz of vehicle time (``MAV_CMD_SET_MESSAGE_INTERVAL``). Times are
the vehicle's (``time_boot_ms``), so SPEEDUP does not enter the figures.

ArduPilot SITL binds fixed ports besides its console: run one at a time, under
``flock /tmp/ardupilot-sitl.lock``, with ``LD_PRELOAD=bindlo.so`` (see
tests/test_ardupilot_sitl.py).
"""

from __future__ import annotations

import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pymavlink import mavutil

from sitl.ardupilot import ARDUPILOT_BIN_ENV, ArduPilotConfig

MAV = mavutil.mavlink


def log(text: str) -> None:
    """Progress, on stderr (the figures go to stdout)."""
    print(f"[{time.strftime('%H:%M:%S')}] {text}", file=sys.stderr, flush=True)
ROVER_AUTO, ROVER_HOLD = 10, 4


@dataclass(frozen=True)
class Fix:
    """One GLOBAL_POSITION_INT."""

    time_s: float  # vehicle time since boot
    lat_deg: float
    lon_deg: float
    speed_m_s: float


def sitl_config(home: tuple[float, float, float, float], speedup: float,
                workdir: Path | None = None) -> ArduPilotConfig:
    """The SITL to start, from ``$ARDUPILOT_SITL_BIN`` and ``$ARDUPILOT_SITL_DEFAULTS``."""
    binary = os.environ.get(ARDUPILOT_BIN_ENV)
    if not binary:
        raise SystemExit(f"set {ARDUPILOT_BIN_ENV} to an ArduPilot Rover SITL binary")
    defaults = tuple(Path(p) for p in os.environ.get("ARDUPILOT_SITL_DEFAULTS", "").split(",")
                     if p)
    return ArduPilotConfig(binary=Path(binary), home=home, port=0, speedup=speedup,
                           defaults=defaults, workdir=workdir, start_timeout_s=60.0)


class Station:
    """A pymavlink connection to one vehicle."""

    def __init__(self, url: str, timeout_s: float = 60.0) -> None:
        self.conn: Any = mavutil.mavlink_connection(url, source_system=250, autoreconnect=True)
        beat = self.conn.wait_heartbeat(timeout=timeout_s)
        if beat is None:
            raise RuntimeError(f"{url}: no heartbeat in {timeout_s:g} s")
        self.texts: list[str] = []
        self.last_fix: Fix | None = None
        self.armed = False
        self.mode = -1
        #: When a list: every new fix is appended, with whether the vehicle is armed in AUTO.
        self.recording: list[tuple[Fix, bool]] | None = None

    def close(self) -> None:
        self.conn.close()

    def _note(self, msg: Any) -> None:
        kind = msg.get_type()
        if kind == "STATUSTEXT":
            self.texts.append(msg.text)
        elif kind == "HEARTBEAT" and msg.get_srcSystem() == 1 and msg.get_srcComponent() == 1:
            self.armed = bool(msg.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED)
            self.mode = msg.custom_mode
        elif kind == "GLOBAL_POSITION_INT":
            fix = Fix(msg.time_boot_ms / 1000.0, msg.lat * 1e-7, msg.lon * 1e-7,
                      math.hypot(msg.vx, msg.vy) / 100.0)
            if self.recording is not None and (self.last_fix is None
                                               or fix.time_s > self.last_fix.time_s):
                self.recording.append((fix, self.armed and self.mode == ROVER_AUTO))
            self.last_fix = fix

    def recv(self, types: list[str] | None, timeout_s: float) -> Any | None:
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            msg = self.conn.recv_match(blocking=True, timeout=min(left, 0.5))
            if msg is None:
                continue
            self._note(msg)
            if types is None or msg.get_type() in types:
                return msg
        return None

    def pump(self, duration_s: float) -> None:
        deadline = time.monotonic() + duration_s
        while time.monotonic() < deadline:
            self.recv(None, deadline - time.monotonic())

    def command(self, command: int, *params: float, timeout_s: float = 5.0) -> int | None:
        args = list(params) + [0.0] * (7 - len(params))
        self.conn.mav.command_long_send(1, 1, command, 0, *args)
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            ack = self.recv(["COMMAND_ACK"], left)
            if ack is not None and ack.command == command:
                return int(ack.result)
        return None

    def get_param(self, name: str, timeout_s: float = 5.0) -> float | None:
        for _ in range(3):
            self.conn.mav.param_request_read_send(1, 1, name.encode(), -1)
            deadline = time.monotonic() + timeout_s / 3
            while (left := deadline - time.monotonic()) > 0:
                msg = self.recv(["PARAM_VALUE"], left)
                if msg is not None and msg.param_id == name:
                    return float(msg.param_value)
        return None

    def set_param(self, name: str, value: float, timeout_s: float = 5.0) -> None:
        for _ in range(3):
            self.conn.mav.param_set_send(1, 1, name.encode(), float(value),
                                         MAV.MAV_PARAM_TYPE_REAL32)
            deadline = time.monotonic() + timeout_s / 3
            while (left := deadline - time.monotonic()) > 0:
                msg = self.recv(["PARAM_VALUE"], left)
                if msg is not None and msg.param_id == name and \
                        math.isclose(msg.param_value, value, rel_tol=1e-5, abs_tol=1e-6):
                    return
        raise RuntimeError(f"{name} was not set to {value:g}")

    def stream_positions(self, rate_hz: float = 20.0, heartbeat_hz: float = 10.0) -> None:
        """Positions at ``rate_hz`` and heartbeats (armed, mode) at ``heartbeat_hz`` on this
        connection, of vehicle time."""
        self.command(MAV.MAV_CMD_SET_MESSAGE_INTERVAL, MAV.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
                     1e6 / rate_hz)
        self.command(MAV.MAV_CMD_SET_MESSAGE_INTERVAL, MAV.MAVLINK_MSG_ID_HEARTBEAT,
                     1e6 / heartbeat_hz)

    def wait_fix(self, timeout_s: float = 120.0) -> Fix:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.recv(["GLOBAL_POSITION_INT"], 1.0)
            if self.last_fix is not None and self.last_fix.lat_deg != 0.0:
                return self.last_fix
        raise RuntimeError("no position from the vehicle")

    def upload(self, items: list[tuple[int, float, float, tuple[float, float, float, float]]],
               mission_type: int = 0, timeout_s: float = 20.0) -> None:
        """Items as ``(command, lat_deg, lon_deg, (param1..param4))``; for the mission, item 0
        is home (ArduPilot keeps its own)."""
        self.conn.mav.mission_count_send(1, 1, len(items), mission_type)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            msg = self.recv(["MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"], 2.0)
            if msg is None:
                continue
            if msg.get_type() == "MISSION_ACK":
                if msg.type != MAV.MAV_MISSION_ACCEPTED:
                    raise RuntimeError(f"upload refused: MISSION_ACK type {msg.type}")
                return
            command, lat, lon, params = items[msg.seq]
            frame = MAV.MAV_FRAME_GLOBAL if mission_type == 0 and msg.seq == 0 \
                else MAV.MAV_FRAME_GLOBAL_RELATIVE_ALT
            self.conn.mav.mission_item_int_send(
                1, 1, msg.seq, frame, command, 0, 1, *params,
                round(lat * 1e7), round(lon * 1e7), 0.0, mission_type)
        raise RuntimeError("upload timed out")

    def set_mode(self, mode: int) -> None:
        for _ in range(5):
            self.command(MAV.MAV_CMD_DO_SET_MODE, MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode)
            self.pump(0.3)
            if self.mode == mode:
                return
        raise RuntimeError(f"mode {mode} not entered")

    def arm(self, timeout_s: float = 180.0) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.command(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1.0) == MAV.MAV_RESULT_ACCEPTED:
                self.pump(0.5)
                if self.armed:
                    log("armed")
                    return
            self.pump(2.0)
        raise RuntimeError(f"not armed in {timeout_s:g} s: {self.texts[-3:]}")

    def drive(self, until: Any, timeout_s: float = 600.0) -> list[Fix]:
        """From now in AUTO (mission item 1 first) until ``until(fix, reached_seq)`` holds: the
        fixes, the first of them the last before AUTO was asked for (the start, at rest).
        The time AUTO takes to answer is in the fixes at rest: compare times from a point
        along the track (see :func:`moved_s`)."""
        self.conn.mav.mission_set_current_send(1, 1, 1)
        self.pump(0.2)
        start = self.wait_fix()
        fixes: list[Fix] = [start]
        log(f"AUTO from {start}")
        reached = -1
        deadline = time.monotonic() + timeout_s
        asked_s = 0.0
        while time.monotonic() < deadline:
            if self.mode != ROVER_AUTO and time.monotonic() - asked_s > 1.0:
                # Asked again until the heartbeat says AUTO (the first may go unanswered).
                asked_s = time.monotonic()
                self.conn.mav.command_long_send(1, 1, MAV.MAV_CMD_DO_SET_MODE, 0,
                                                MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                                ROVER_AUTO, 0, 0, 0, 0, 0)
            msg = self.recv(["GLOBAL_POSITION_INT", "MISSION_ITEM_REACHED"], 1.0)
            if msg is None:
                continue
            if msg.get_type() == "MISSION_ITEM_REACHED":
                reached = max(reached, int(msg.seq))
            elif self.last_fix is not None and self.last_fix.time_s > fixes[-1].time_s:
                fixes.append(self.last_fix)
                if len(fixes) % 200 == 0:
                    log(f"{self.last_fix} reached {reached} mode {self.mode}")
                if until(self.last_fix, reached):
                    return fixes
        raise RuntimeError(f"the drive did not end in {timeout_s:g} s")


def moved_s(times_s: list[float], points: list[tuple[float, float]], distance_m: float = 0.5,
            ) -> float:
    """The first time at which the track is ``distance_m`` from its start: the clock's zero
    for comparing driven times (the vehicle answers a mode change after a while)."""
    for t, p in zip(times_s, points, strict=True):
        if math.dist(p, points[0]) >= distance_m:
            return t
    return times_s[-1]
