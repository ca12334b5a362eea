"""``rover-nfs demo``'s options: --listen (a ground station can watch the simulated rover),
--out (created if missing, its parent must exist), --speedup, and the exit codes in its help."""

from __future__ import annotations

import contextlib
import io
import socket
import threading
import time
from pathlib import Path

import pytest

from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.main import main


def run_main(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def free_tcp_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def test_help_lists_the_exit_codes_and_the_listen_option() -> None:
    code, out, _ = run_main(["demo", "--help"])
    assert code == ExitCode.OK
    assert "exit codes:\n  0 every map driven" in out and "130 stopped by Ctrl-C" in out
    assert "--listen tcp:HOST:PORT" in out and "examples:" in out


@pytest.mark.parametrize("option, value, message", [
    ("--listen", "udp:127.0.0.1:14550", "expected tcp:HOST:PORT"),
    ("--listen", "tcp:127.0.0.1:65536", "expected tcp:HOST:PORT"),
    ("--listen", "tcp:127.0.0.1", "expected tcp:HOST:PORT"),
    ("--listen", "127.0.0.1:5760", "expected tcp:HOST:PORT"),
    ("--speedup", "0", "must be a finite number above 0"),
    ("--speedup", "nan", "must be a finite number above 0"),
    ("--out", "{tmp}/missing/records", "folder '{tmp}/missing' does not exist"),
    ("--out", "{tmp}/a-file", "is a file, not a folder"),
])
def test_bad_values_are_usage_errors_before_any_rover_starts(
        option: str, value: str, message: str, tmp_path: Path) -> None:
    (tmp_path / "a-file").write_text("")
    value, message = value.format(tmp=tmp_path), message.format(tmp=tmp_path)
    code, out, err = run_main(["demo", option, value])
    assert code == ExitCode.USAGE
    assert out == ""  # nothing started
    assert err.splitlines()[-1].startswith(f"rover-nfs demo: error: argument {option}: ")
    assert message in err.splitlines()[-1]
    assert not (tmp_path / "missing").exists()


def test_a_port_already_taken_is_a_link_error(tmp_path: Path) -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen(1)
        port = taken.getsockname()[1]
        code, _, err = run_main(["demo", "--map", "paper", "--quiet", "--out", str(tmp_path),
                                 "--listen", f"tcp:127.0.0.1:{port}"])
    assert code == ExitCode.LINK_ERROR
    assert err == (f"rover-nfs demo: error: the simulated rover cannot listen on "
                   f"tcp:127.0.0.1:{port}: Address already in use\n")


def test_a_ground_station_on_the_listen_port_watches_the_demo(tmp_path: Path) -> None:
    from pymavlink import mavutil

    port = free_tcp_port()
    seen: dict[str, object] = {"heartbeats": 0, "modes": set(), "positions": 0}
    stop = threading.Event()

    def ground_station() -> None:
        # Connect as soon as the rover listens, then watch what any ground station would.
        deadline = time.monotonic() + 30.0
        while not stop.is_set() and time.monotonic() < deadline:
            try:
                link = mavutil.mavlink_connection(f"tcp:127.0.0.1:{port}", source_system=250,
                                                  autoreconnect=False)
            except OSError:
                time.sleep(0.05)
                continue
            try:
                while not stop.is_set():
                    msg = link.recv_match(type=["HEARTBEAT", "GLOBAL_POSITION_INT"],
                                          blocking=True, timeout=0.5)
                    if msg is None:
                        continue
                    if msg.get_type() == "HEARTBEAT" and msg.get_srcSystem() == 1:
                        seen["heartbeats"] = int(seen["heartbeats"]) + 1
                        seen["modes"].add(msg.custom_mode)  # type: ignore[union-attr]
                    elif msg.get_type() == "GLOBAL_POSITION_INT":
                        seen["positions"] = int(seen["positions"]) + 1
            except (OSError, ConnectionError):
                pass  # the demo ended and the rover closed the connection
            finally:
                link.close()
            return

    watcher = threading.Thread(target=ground_station, daemon=True)
    watcher.start()
    try:
        # At 30x the demo lasts a few seconds: a watcher starved by a busy machine still
        # connects while it drives (at 100x it could end before the watcher had its turn).
        code, out, err = run_main(["demo", "--map", "paper", "--speedup", "30", "--quiet",
                                   "--out", str(tmp_path / "records"),
                                   "--listen", f"tcp:127.0.0.1:{port}"])
    finally:
        stop.set()
        watcher.join(timeout=10.0)
    assert code == ExitCode.OK, err
    assert f"simulated rover on tcp:127.0.0.1:{port} " in out
    assert (tmp_path / "records" / "paper" / "route.png").exists()  # --out created
    assert int(seen["heartbeats"]) > 0 and int(seen["positions"]) > 0, seen
    assert 10 in seen["modes"]  # the ground station saw the rover in AUTO
