"""The run sequencer's arming phase on explicit time, against a scripted vehicle: refusals that
clear by themselves are waited for (within ``ready_timeout_s`` of the start), lasting ones end
the run at once, unknown ones get ``arm_attempts``; every new reason is shown; the table of
ArduPilot's reasons itself; a whole run against the simulated rover refusing arming after boot
(in memory, on one clock); and ``rover-nfs run`` end to end against one that refuses for a
lasting reason, over a socket at a high speedup."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
from memory_vehicle import MemoryConnection, TestClock, ground_link
from pymavlink.dialects.v20 import ardupilotmega as mavlink2
from run_fixtures import memory_rover_on_start, rover_on_start

from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.main import main
from rover_nfs.errors import ErrorKind
from rover_nfs.examples import load_example
from rover_nfs.protocol.commands import RoverMode
from rover_nfs.run import FieldRun
from rover_nfs.run.arming_refusals import Clears, refusal_from_text
from rover_nfs.run.sequencer import (
    Armed,
    ArmingRefused,
    Phase,
    RunConfig,
    RunFailed,
    RunSequencer,
)

M = mavlink2
ARM = "arm"  # a response: the vehicle arms

Response = str | list[str] | None  # texts the vehicle says to an arming attempt, or ARM


def decoded(message: Any) -> Any:
    """``message`` as sent by the vehicle (system 1, component 1) and decoded."""
    data = message.pack(M.MAVLink(None, srcSystem=1, srcComponent=1))
    return M.MAVLink(None).decode(bytearray(data))


def heartbeat(armed: bool) -> Any:
    base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (M.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
    return decoded(M.MAVLink_heartbeat_message(M.MAV_TYPE_GROUND_ROVER,
                                               M.MAV_AUTOPILOT_ARDUPILOTMEGA, base,
                                               RoverMode.HOLD, 3, 3))


def text(words: str) -> Any:
    return decoded(M.MAVLink_statustext_message(M.MAV_SEVERITY_CRITICAL, words.encode()))


@dataclass
class Outcome:
    events: list[Any]
    arm_times: list[float]
    seq: RunSequencer
    texts_before: list[str] = field(default_factory=list)

    @property
    def refusals(self) -> list[ArmingRefused]:
        return [e for e in self.events if isinstance(e, ArmingRefused)]

    @property
    def failure(self) -> RunFailed | None:
        return self.seq.failure


def run_arming(respond: Callable[[float], Response], *, until_s: float = 200.0,
               before_arming: list[str] | None = None, **config: Any) -> Outcome:
    """Start a run at 0 s against a ready vehicle in HOLD; answer each arming attempt at time
    t with ``respond(t)``; stop once the run has armed or ended."""
    seq = RunSequencer(target_system=1, last_seq=3, config=RunConfig(**config))
    events: list[Any] = []
    arm_times: list[float] = []
    armed = False
    seq.start(0.0)
    for words in before_arming or []:
        seq.receive(text(words), 0.0)
    seq.receive(heartbeat(armed), 0.0)
    seq.receive(decoded(M.MAVLink_home_position_message(
        -353632620, 1491652370, 584000, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0, 0)), 0.0)
    t_s, next_heartbeat_s = 0.0, 1.0
    while t_s < until_s and not seq.finished and seq.phase is not Phase.SWITCHING_TO_AUTO:
        for message in seq.messages_to_send():
            if message.get_type() != "COMMAND_LONG":
                continue
            if message.command == M.MAV_CMD_DO_SET_MISSION_CURRENT:
                seq.receive(decoded(M.MAVLink_mission_current_message(1, 3, 2, 0)), t_s)
            elif message.command == M.MAV_CMD_COMPONENT_ARM_DISARM and message.param1 == 1:
                arm_times.append(t_s)
                answer = respond(t_s)
                if answer == ARM:
                    armed = True
                    seq.receive(heartbeat(armed), t_s)
                elif answer is not None:
                    for words in [answer] if isinstance(answer, str) else answer:
                        seq.receive(text(words), t_s)
        events += seq.events()
        t_s = round(t_s + 0.1, 9)
        if t_s >= next_heartbeat_s:
            next_heartbeat_s += 1.0
            seq.receive(heartbeat(armed), t_s)
        seq.handle_timer(t_s)
    events += seq.events()
    return Outcome(events, arm_times, seq)


def settling_for(seconds: float, words: str = "Arm: Accels/Gyros inconsistent"
                 ) -> Callable[[float], Response]:
    return lambda t_s: words if t_s < seconds else ARM


def test_a_vehicle_settling_after_boot_is_waited_for() -> None:
    out = run_arming(settling_for(20.0))
    assert out.failure is None and out.seq.phase is Phase.SWITCHING_TO_AUTO
    [armed] = [e for e in out.events if isinstance(e, Armed)]
    assert 20.0 <= armed.time_s <= 21.5
    # one attempt per retry interval all along, far more than arm_attempts (5)
    assert 20 <= len(out.arm_times) <= 22
    assert all(0.9 <= b - a <= 1.15 for a, b in zip(out.arm_times, out.arm_times[1:],
                                                     strict=False))
    # the reason shown once, as one that clears by itself, with a retry to come
    [shown] = out.refusals
    assert shown.reason == "Arm: Accels/Gyros inconsistent"
    assert shown.clears is Clears.BY_ITSELF and shown.will_retry
    assert str(shown) == ("arming refused: Arm: Accels/Gyros inconsistent (clears by itself); "
                          "trying again")


def test_the_wait_is_bounded_by_the_ready_timeout_from_the_start_of_the_run() -> None:
    out = run_arming(settling_for(1e9), ready_timeout_s=30.0)
    failure = out.failure
    assert failure is not None and failure.kind is ErrorKind.VEHICLE_REJECTED
    assert 30.0 <= failure.time_s <= 30.2
    assert "did not arm within 30 s of the start" in failure.reason
    assert "Arm: Accels/Gyros inconsistent" in failure.reason
    assert len(out.arm_times) >= 28


@pytest.mark.parametrize("words", [
    "PreArm: Battery below minimum",
    "Arm: Battery 1 voltage 10.2 below minimum 10.5",
    "Arm: Hardware safety switch",
    "Arm: Throttle (RC3) is not neutral",
    "PreArm: Radio failsafe on",
    "Arm: Check fence",
    "Arm: Vehicle breaching Polygon fence",
    "Arm: Mode not armable",
    "Arm: Logging failed",
    "Arm: Compass calibrated requires reboot",
])
def test_a_reason_that_does_not_clear_ends_the_run_at_once(words: str) -> None:
    out = run_arming(lambda t_s: words)
    failure = out.failure
    assert failure is not None and failure.kind is ErrorKind.VEHICLE_REJECTED
    assert len(out.arm_times) == 1 and failure.time_s == out.arm_times[0]
    assert words in failure.reason and "does not clear by itself" in failure.reason
    [shown] = out.refusals
    assert shown.clears is Clears.NEVER and not shown.will_retry
    assert str(shown).endswith("(does not clear by itself); giving up")


def test_an_unknown_reason_gets_the_arm_attempts_then_fails_with_it() -> None:
    out = run_arming(lambda t_s: "Arm: Frobnicator offline", arm_attempts=4)
    failure = out.failure
    assert failure is not None and failure.kind is ErrorKind.VEHICLE_REJECTED
    assert len(out.arm_times) == 4
    assert failure.reason == "the vehicle did not arm (Arm: Frobnicator offline)"
    [shown] = out.refusals
    assert shown.clears is Clears.UNKNOWN and shown.will_retry


def test_no_reason_at_all_gets_the_arm_attempts() -> None:
    out = run_arming(lambda t_s: None)
    failure = out.failure
    assert failure is not None and len(out.arm_times) == 5
    assert failure.reason == "the vehicle did not arm (no reason given)"
    assert not out.refusals


def test_without_a_reason_in_the_phase_the_last_periodic_report_is_named() -> None:
    out = run_arming(lambda t_s: None, before_arming=["PreArm: Frobnicator offline"])
    failure = out.failure
    assert failure is not None
    assert failure.reason == "the vehicle did not arm (PreArm: Frobnicator offline)"


def test_a_lasting_reason_after_a_passing_one_ends_the_wait() -> None:
    def respond(t_s: float) -> Response:
        return "Arm: Gyros not calibrated" if t_s < 6.0 else "Arm: Battery below minimum"

    out = run_arming(respond)
    failure = out.failure
    assert failure is not None and "Arm: Battery below minimum" in failure.reason
    assert 6.0 <= failure.time_s <= 7.2
    assert [r.reason for r in out.refusals] == ["Arm: Gyros not calibrated",
                                                "Arm: Battery below minimum"]


def test_attempts_with_an_unknown_reason_are_counted_from_when_it_appears() -> None:
    def respond(t_s: float) -> Response:
        return "Arm: EKF3 waiting for GPS config data" if t_s < 12.0 else "Arm: Odd thing"

    out = run_arming(respond, arm_attempts=3)
    failure = out.failure
    assert failure is not None and "Arm: Odd thing" in failure.reason
    assert 12.0 <= failure.time_s <= 15.5  # 12 s of waiting, then 3 attempts


def test_one_lasting_reason_among_several_ends_the_run() -> None:
    out = run_arming(lambda t_s: ["Arm: Accels inconsistent", "Arm: Hardware safety switch",
                                  "Arm: GPS 1: Bad fix"])
    failure = out.failure
    assert failure is not None and "Arm: Hardware safety switch" in failure.reason
    assert len(out.arm_times) == 1


def test_each_new_reason_is_shown_once() -> None:
    def respond(t_s: float) -> Response:
        if t_s < 5.0:
            return "Arm: Gyros not calibrated"
        if t_s < 10.0:
            return "Arm: AHRS: waiting for home"
        return ARM

    out = run_arming(respond)
    assert out.failure is None
    assert [r.reason for r in out.refusals] == ["Arm: Gyros not calibrated",
                                                "Arm: AHRS: waiting for home"]


def test_texts_that_are_not_refusals_are_not_shown() -> None:
    out = run_arming(lambda t_s: ["Throttle armed?", "EKF3 IMU0 is using GPS"] if t_s < 2.0
                     else ARM)
    assert out.failure is None and not out.refusals


@pytest.mark.parametrize(("words", "clears"), [
    ("Arm: Accels/Gyros inconsistent", Clears.BY_ITSELF),
    ("PreArm: Gyros inconsistent", Clears.BY_ITSELF),
    ("PreArm: Gyros not calibrated", Clears.BY_ITSELF),
    ("Arm: EKF3 waiting for GPS config data", Clears.BY_ITSELF),
    ("PreArm: AHRS: EKF3 not started", Clears.BY_ITSELF),
    ("Arm: Need Position Estimate", Clears.BY_ITSELF),
    ("PreArm: Need 3D Fix", Clears.BY_ITSELF),
    ("Arm: Bad GPS Position", Clears.BY_ITSELF),
    ("PreArm: GPS and AHRS differ by 12.3m", Clears.BY_ITSELF),
    ("Arm: Fence requires position", Clears.BY_ITSELF),
    ("Arm: Polygon fence(s) invalid", Clears.BY_ITSELF),  # until the EKF has an origin
    ("Arm: System not initialised", Clears.BY_ITSELF),
    ("PreArm: Battery below minimum", Clears.NEVER),
    ("Arm: Hardware safety switch", Clears.NEVER),
    ("Arm: Throttle (RC3) is not neutral", Clears.NEVER),
    ("Arm: Check fence", Clears.NEVER),
    ("Arm: Mode not armable", Clears.NEVER),
    ("Arm: 3D Accel calibration needed", Clears.NEVER),
    ("Arm: RC3 minimum is greater than trim", Clears.NEVER),
    ("Arm: WP_SPEED too low", Clears.NEVER),
    ("Arm: Barometer not healthy", Clears.UNKNOWN),
])
def test_reasons_are_sorted_as_ardupilot_states_them(words: str, clears: Clears) -> None:
    refusal = refusal_from_text(words)
    assert refusal is not None and refusal.clears is clears
    assert refusal.text == words and words.endswith(refusal.reason)


@pytest.mark.parametrize("words", ["Throttle armed", "EKF3 IMU0 is using GPS",
                                   "Flight mode change failed", "Arming: no"])
def test_other_texts_are_no_refusals(words: str) -> None:
    assert refusal_from_text(words) is None


# -- end to end: rover-nfs run against the simulated rover -------------------------------------


def test_run_waits_for_a_freshly_booted_rover_and_reaches_the_goal() -> None:
    # The rover refuses arming for its first 20 s, as ArduPilot Rover SITL does for about 24 s
    # while its IMUs settle (the run used to give up after 5 attempts). The run and the rover
    # share one clock, so its one attempt a second is a second of the rover's time: in memory,
    # on a test clock (over a socket at speed-up 30 on the rover's clock, a loaded machine's
    # pause of a fifth of a second was a lost link: five of the rover's seconds).
    map_ = load_example("paper")
    events: list[Any] = []
    vehicle = memory_rover_on_start(map_, arm_refused_s=20.0)
    with FieldRun(ground_link(MemoryConnection(vehicle, TestClock())), map_,
                  clearance_m=1.0) as run:
        run.plan()
        run.upload()
        result = run.start(on_event=events.append)
    assert result.outcome == "complete", result.reason
    assert vehicle.executor.complete and not vehicle.events.collisions
    refused = [t for t, text in vehicle.events.statustexts
               if text == "Arm: Accels/Gyros inconsistent"]
    # more attempts refused than arm_attempts allows (a loaded machine makes them sparser)
    assert len(refused) > RunConfig().arm_attempts and max(refused) < 20.0
    [shown] = [e for e in events if isinstance(e, ArmingRefused)]
    assert str(shown) == ("arming refused: Arm: Accels/Gyros inconsistent (clears by itself); "
                          "trying again")
    [armed] = [e for e in events if isinstance(e, Armed)]
    assert armed.time_s >= 20.0


def test_run_fails_at_once_when_the_rover_refuses_for_a_lasting_reason(tmp_path: Path,
                                                                       capsys) -> None:
    map_ = load_example("paper")
    with rover_on_start(map_, speedup=40.0, arm_refused_s=1e6,
                        arm_refused_reason="Hardware safety switch") as rover:
        code = main(["run", "example:paper", "--connect", rover.endpoints[0],
                     "--record", str(tmp_path / "rec")])
        state = rover.state
    captured = capsys.readouterr()
    assert code == ExitCode.VEHICLE_REJECTED == 6, captured
    assert "Arm: Hardware safety switch" in captured.out + captured.err
    assert "does not clear by itself" in captured.out + captured.err
    attempts = [t for t, text in state.statustexts if text == "Arm: Hardware safety switch"]
    assert len(attempts) == 1 and not state.armed
