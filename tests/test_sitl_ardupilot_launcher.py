"""The launcher for a user's own ArduPilot SITL binary, exercised with a stand-in binary.

The stand-in is a small script that accepts ArduPilot SITL's options, records them, and opens
the TCP port of ``--serial0`` as ArduPilot does; the real binary is exercised by the opt-in
tests of ``test_ardupilot_sitl.py``.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from sitl.ardupilot import ArduPilotConfig, ArduPilotSitl, ArduPilotSitlError, binary_from_env

HOME = (-35.363261, 149.16523, 584.0, 353.0)


def fake_binary(tmp_path: Path, *, exit_code: int | None = None) -> Path:
    record = tmp_path / "argv.json"
    script = tmp_path / "ardurover"
    body = f"""\
        #!{sys.executable}
        import json, socket, sys, time
        json.dump(sys.argv[1:], open({str(record)!r}, "w"))
        exit_code = {exit_code!r}
        if exit_code is not None:
            print("bad option", file=sys.stderr)
            sys.exit(exit_code)
        port = int(sys.argv[sys.argv.index("--serial0") + 1].split(":")[1])
        server = socket.socket()
        server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        server.bind(("127.0.0.1", port))
        server.listen(4)
        server.settimeout(0.2)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                server.accept()[0].close()
            except OSError:
                pass
        """
    script.write_text(textwrap.dedent(body))
    script.chmod(0o755)
    return script


def test_starts_the_binary_with_ardupilot_options_and_stops_it(tmp_path: Path) -> None:
    binary = fake_binary(tmp_path)
    defaults = tmp_path / "rover.parm"
    defaults.write_text("WP_RADIUS 1.5\n")
    config = ArduPilotConfig(binary=binary, home=HOME, port=0, speedup=5, defaults=(defaults,))
    with ArduPilotSitl(config) as sitl:
        assert sitl.running
        assert sitl.endpoint == f"tcp:127.0.0.1:{sitl.port}"
        with socket.create_connection(("127.0.0.1", sitl.port), timeout=2):
            pass
        argv = json.loads((tmp_path / "argv.json").read_text())
    assert not sitl.running
    assert argv[:2] == ["-S", "--model"] and "rover" in argv
    assert argv[argv.index("--home") + 1] == "-35.363261,149.16523,584,353"
    assert argv[argv.index("--speedup") + 1] == "5"
    assert argv[argv.index("--serial0") + 1] == f"tcp:{sitl.port}"
    assert argv[argv.index("--defaults") + 1] == str(defaults)


def test_a_binary_that_exits_is_reported_with_its_message(tmp_path: Path) -> None:
    config = ArduPilotConfig(binary=fake_binary(tmp_path, exit_code=3), home=HOME, port=0)
    with pytest.raises(ArduPilotSitlError, match="exited with code 3: bad option"):
        ArduPilotSitl(config).start()


def test_missing_binary_and_missing_parameter_file(tmp_path: Path) -> None:
    with pytest.raises(ArduPilotSitlError, match="not an executable"):
        ArduPilotSitl(ArduPilotConfig(binary=tmp_path / "nope", home=HOME)).start()
    config = ArduPilotConfig(binary=fake_binary(tmp_path), home=HOME,
                             defaults=(tmp_path / "missing.parm",))
    with pytest.raises(ArduPilotSitlError, match="parameter file not found"):
        ArduPilotSitl(config).start()


def test_binary_from_flag_or_environment(tmp_path: Path) -> None:
    assert binary_from_env("/x/ardurover", {}) == Path("/x/ardurover")
    assert binary_from_env(None, {"ARDUPILOT_SITL_BIN": "/y/ardurover"}) == Path("/y/ardurover")
    assert binary_from_env(None, {}) is None


def test_rover_nfs_sitl_with_ardupilot_runs_until_sigterm(tmp_path: Path) -> None:
    binary = fake_binary(tmp_path)
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    env = {k: v for k, v in os.environ.items() if k != "ARDUPILOT_SITL_BIN"}
    process = subprocess.Popen(
        [sys.executable, "-m", "rover_nfs.cli.main", "sitl", "--ardupilot", str(binary),
         "--listen", f"tcp:127.0.0.1:{port}"],
        stderr=subprocess.PIPE, text=True, env=env,
    )
    try:
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
                break
            except OSError:
                time.sleep(0.1)
        else:
            pytest.fail("the port never opened")
        process.send_signal(signal.SIGTERM)
        _, err = process.communicate(timeout=20)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == 0, err
    assert f"serving MAVLink on tcp:127.0.0.1:{port}" in err
    assert "Traceback" not in err
