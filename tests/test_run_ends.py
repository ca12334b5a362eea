"""Every end of ``rover-nfs run`` leaves the rover stopped: SIGTERM, SIGHUP and a closed stdout
mid-drive put it in HOLD (confirmed by its heartbeat), write the record and exit with a code of
their own; a second SIGTERM does not cut the stop short; a link closed by the other end ends
the run with the link's code and a record; an exception out of a FieldRun's run holds the rover
on leaving the ``with`` block.

Each of these left the rover driving in AUTO before: SIGTERM and SIGHUP ended the process at
once, a closed stdout was taken as success (exit 0), a closed TCP link wrote no record.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from run_fixtures import CuttableRelay, rover_on_start

from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.errors import ErrorKind
from rover_nfs.examples import load_example
from rover_nfs.link import connect
from rover_nfs.run import FieldRun
from rover_nfs.run.params import set_param

HOLD = 4
AUTO = 10
#: The simulated rover's speed-up where the run is driven in this process and what is tested is
#: what it does, not when (its drive is the same at any speed-up, only sooner over).
FAST = 100.0


def _wait(predicate: Callable[[], bool], timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.02)


def _start_run(url: str, record: Path, *extra: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "rover_nfs.cli.main", "run", "example:field", "--connect", url,
         "--record", str(record), *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )


def _finish(process: subprocess.Popen[str]) -> tuple[str, str]:
    try:
        return process.communicate(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()


@pytest.mark.parametrize(("signum", "code", "words"), [
    (signal.SIGTERM, ExitCode.TERMINATED, "terminated (SIGTERM)"),
    (signal.SIGHUP, ExitCode.HUNG_UP, "hung up (SIGHUP"),
])
def test_a_signal_mid_drive_holds_the_rover_writes_the_record_and_exits_with_its_code(
        tmp_path: Path, signum: int, code: int, words: str) -> None:
    with rover_on_start(load_example("field"), speedup=10.0, ekf_delay_s=1.0) as rover:
        process = _start_run(rover.endpoints[0], tmp_path / "rec")
        try:
            _wait(lambda: rover.state.mode == AUTO and rover.state.speed_m_s > 0.5, 30,
                  "the rover to drive in AUTO")
            process.send_signal(signum)
            if signum == signal.SIGTERM:
                time.sleep(0.05)
                process.send_signal(signum)  # a supervisor's second word: the stop goes on
        finally:
            out, err = _finish(process)
        assert rover.state.mode == HOLD
    assert process.returncode == code, err
    assert f"stopped: {words}" in out and "the rover is in HOLD" in out
    assert "Traceback" not in err
    summary = json.loads((tmp_path / "rec" / "summary.json").read_text())
    assert summary["outcome"] == "stopped"


def test_a_closed_stdout_mid_drive_holds_the_rover_and_is_no_success(tmp_path: Path) -> None:
    with rover_on_start(load_example("field"), speedup=10.0, ekf_delay_s=1.0) as rover:
        process = _start_run(rover.endpoints[0], tmp_path / "rec")
        try:
            assert process.stdout is not None
            for line in process.stdout:  # as `| head` does: read a little, then go away
                if "driving the mission" in line:
                    break
            process.stdout.close()
            _wait(lambda: process.poll() is not None, 30, "the run to end")
            err = process.stderr.read() if process.stderr is not None else ""
        finally:
            if process.poll() is None:
                process.kill()
            process.wait()
        assert rover.state.mode == HOLD
    assert process.returncode == ExitCode.OUTPUT_CLOSED, err
    assert "Traceback" not in err and "BrokenPipe" not in err
    assert json.loads((tmp_path / "rec" / "summary.json").read_text())["outcome"] == "stopped"


def test_a_link_closed_by_the_other_end_ends_the_run_with_the_links_code_and_a_record(
        tmp_path: Path) -> None:
    with rover_on_start(load_example("field"), speedup=10.0, ekf_delay_s=1.0) as rover:
        relay = CuttableRelay(int(rover.endpoints[0].rsplit(":", 1)[1]))
        try:
            process = _start_run(relay.url, tmp_path / "rec")
            try:
                _wait(lambda: rover.state.mode == AUTO and rover.state.speed_m_s > 0.5, 30,
                      "the rover to drive in AUTO")
                relay.close()  # the TCP connection is closed under the run
            finally:
                out, err = _finish(process)
        finally:
            relay.close()
    assert process.returncode == ExitCode.LINK_ERROR, err
    assert "HOLD could not be sent" in out + err
    assert "Traceback" not in err
    summary = json.loads((tmp_path / "rec" / "summary.json").read_text())
    assert summary["outcome"] == "failed" and summary["kind"] == ErrorKind.LINK.value


def test_an_exception_out_of_a_run_holds_the_rover_when_the_field_run_is_left() -> None:
    """A script's own callback fails mid-drive (here: a print to a closed stdout)."""
    map_ = load_example("field")
    with rover_on_start(map_, speedup=FAST, ekf_delay_s=1.0) as rover:

        def failing_display(sequencer: object) -> None:
            if rover.state.mode == AUTO and rover.state.speed_m_s > 0.5:
                raise BrokenPipeError(32, "Broken pipe")

        with pytest.raises(BrokenPipeError), FieldRun(connect(rover.endpoints[0]), map_) as run:
            run.plan()
            run.upload()
            try:
                run.start(on_tick=failing_display)
            finally:
                assert run.may_be_driving
        assert run.hold_on_exit is not None and "HOLD" in run.hold_on_exit
        assert not run.may_be_driving
        assert rover.state.mode == HOLD


def test_a_fence_breach_that_only_reports_is_held_rather_than_driven_on() -> None:
    """FENCE_ACTION 0 reports a breach and lets the rover drive on in AUTO: the run holds it."""
    map_ = load_example("field")
    params = {"FENCE_TYPE": 2, "FENCE_RADIUS": 15.0, "FENCE_ACTION": 0, "FENCE_ENABLE": 1}
    # Forced: the check before arming refuses this route (it leaves the enabled fence).
    with rover_on_start(map_, speedup=10.0, ekf_delay_s=1.0) as rover, FieldRun(
            connect(rover.endpoints[0]), map_, force=True) as run:
        for name, value in params.items():  # a fence around home that the route leaves
            set_param(run.link, name, value)
        run.plan()
        run.upload()
        result = run.start()
        assert rover.state.mode == HOLD
    assert result.outcome == "failed" and result.kind is ErrorKind.FENCE_BREACH
    assert "drove on in AUTO" in (result.reason or "") and result.holding
