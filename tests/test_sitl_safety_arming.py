"""Arming refusals of the simulated rover: the not-ready phase after boot ("Arm: Accels/Gyros
inconsistent", COMMAND_ACK FAILED, until ``arm_refused_s`` has passed), in memory and over a
socket; the never-clearing ``refuse_arming`` fault; and the command line's options."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav
from sitl_fixtures import connect, start_rover  # noqa: F401 (a fixture)
from sitl_safety_bench import bench

from sitl import ManualClock
from sitl.cli import build_parser, config_from_args
from sitl.server import SitlConfig

ARM = mav.MAV_CMD_COMPONENT_ARM_DISARM
FAILED, ACCEPTED = mav.MAV_RESULT_FAILED, mav.MAV_RESULT_ACCEPTED
NOT_READY = "Arm: Accels/Gyros inconsistent"


def test_arming_is_refused_until_the_not_ready_phase_has_passed() -> None:
    b = bench(arm_refused_s=20.0)
    for t_s in (3.0, 10.0, 19.9):
        b.run_until(t_s)
        assert b.arm() == FAILED and not b.vehicle.armed
        assert b.texts[-1] == (t_s, NOT_READY)
    b.run_until(20.05)
    assert b.arm() == ACCEPTED and b.vehicle.armed
    assert b.texts[-1][1] == "Throttle armed"


def test_the_refusal_is_critical() -> None:
    b = bench(arm_refused_s=5.0)
    b.run_until(3.0)
    out = b.send(mav.MAVLink_command_long_message(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0))
    [text] = [m for m in out if m.get_type() == "STATUSTEXT"]
    assert text.severity == mav.MAV_SEVERITY_CRITICAL and text.text == NOT_READY


def test_the_phase_starts_again_after_a_reboot() -> None:
    b = bench(arm_refused_s=10.0)
    b.run_until(12.0)
    b.vehicle.reboot(b.now_s)  # silent for reboot_s (2 s), then boots again
    b.run_until(20.0)
    assert b.arm() == FAILED and b.texts[-1][1] == NOT_READY
    b.run_until(24.5)
    assert b.arm() == ACCEPTED


def test_the_reason_is_configurable() -> None:
    b = bench(arm_refused_s=5.0, arm_refused_reason="Gyros not calibrated")
    b.run_until(3.0)
    assert b.arm() == FAILED and b.texts[-1][1] == "Arm: Gyros not calibrated"


def test_a_forced_arm_skips_the_checks() -> None:
    b = bench(arm_refused_s=20.0)
    b.run_until(3.0)
    assert b.command(ARM, 1.0, 21196.0) == ACCEPTED


def test_refuse_arming_never_clears() -> None:
    b = bench()
    b.vehicle.faults.refuse_arming = True
    for t_s in (3.0, 60.0, 600.0):
        b.run_until(t_s, step_s=1.0)
        assert b.arm() == FAILED and b.texts[-1][1] == "PreArm: Battery below minimum"


def test_the_vehicles_own_checks_say_arm_during_an_attempt() -> None:
    b = bench()
    b.run_until(0.2)  # still initialising
    assert b.arm() == FAILED and b.texts[-1][1] == "Arm: Mode not armable"


def test_over_a_socket_the_phase_runs_on_simulated_time(start_rover) -> None:  # noqa: F811
    clock = ManualClock()
    rover = start_rover(clock=clock, arm_refused_s=20.0)
    client = connect(rover)
    clock.advance(5.0)
    ack = client.command(ARM, 1.0)
    assert ack is not None and ack.result == FAILED
    assert client.wait_text(NOT_READY)
    clock.advance(16.0)
    ack = client.command(ARM, 1.0)
    assert ack is not None and ack.result == ACCEPTED
    assert rover.wait_for(lambda s: s.armed, timeout_s=2.0).armed


def test_command_line_options_reach_the_config() -> None:
    args = build_parser().parse_args(["--arm-refused-s", "24", "--arm-refused-reason",
                                      "EKF3 waiting for GPS config data"])
    config = config_from_args(args)
    assert config.arm_refused_s == 24.0
    assert config.arm_refused_reason == "EKF3 waiting for GPS config data"
    assert config_from_args(build_parser().parse_args([])).arm_refused_s == 0.0


@pytest.mark.parametrize("bad", [["--arm-refused-s", "-1"], ["--arm-refused-s", "soon"],
                                 ["--arm-refused-reason", ""],
                                 ["--arm-refused-reason", "x" * 46]])
def test_bad_options_are_usage_errors(bad: list[str],
                                      capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        build_parser().parse_args(bad)
    assert exit_info.value.code == 2
    assert "--arm-refused" in capsys.readouterr().err


@pytest.mark.parametrize(("field", "value"), [("arm_refused_s", -1.0),
                                              ("arm_refused_s", float("nan")),
                                              ("arm_refused_reason", "Ärger")])
def test_bad_config_is_refused_naming_the_field(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=field):
        SitlConfig(**{field: value})  # type: ignore[arg-type]
