"""The command line: options, and a real ``python -m sitl`` process stopped with SIGTERM."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from sitl_fixtures import MavClient

from sitl.cli import build_parser, config_from_args


def test_parser_reads_every_option() -> None:
    args = build_parser().parse_args([
        "--listen", "tcp:127.0.0.1:0", "--listen", "udp:127.0.0.1:0",
        "--home", "52.0,5.0,10,90", "--speedup", "4", "--seed", "9", "--ekf-delay-s", "1.5",
        "--loss", "0.2", "--dup", "0.05", "--reorder", "0.05", "--latency-ms", "80",
        "--baud", "57600", "--request-int", "--param", "WP_RADIUS=1.5",
    ])
    config = config_from_args(args)
    assert config.listen == ("tcp:127.0.0.1:0", "udp:127.0.0.1:0")
    assert config.home == (52.0, 5.0, 10.0, 90.0) and config.speedup == 4.0
    assert config.faults.loss == 0.2 and config.faults.baud == 57600 and config.faults.seed == 9
    assert config.request_int and config.params == {"WP_RADIUS": 1.5}


@pytest.mark.parametrize("bad", [["--listen", "serial:/dev/x"], ["--loss", "2"],
                                 ["--home", "95,0"], ["--speedup", "0"]])
def test_bad_options_are_usage_errors(bad: list[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        build_parser().parse_args(bad)
    assert exit_info.value.code == 2


def test_process_serves_and_stops_cleanly_on_sigterm(tmp_path: Path) -> None:
    summary = tmp_path / "summary.json"
    process = subprocess.Popen(
        [sys.executable, "-m", "sitl", "--listen", "tcp:127.0.0.1:0", "--speedup", "10",
         "--summary", str(summary)],
        stderr=subprocess.PIPE, text=True)
    try:
        assert process.stderr is not None
        line = process.stderr.readline()  # "sitl: serving MAVLink on tcp:127.0.0.1:PORT"
        match = re.search(r"(tcp:127\.0\.0\.1:\d+)", line)
        assert match, line
        client = MavClient(match.group(1))
        try:
            assert client.recv("HEARTBEAT", 5.0) is not None
        finally:
            client.close()
        process.send_signal(signal.SIGTERM)
        assert process.wait(timeout=10) == 0
    finally:
        if process.poll() is None:
            process.kill()
            process.wait(timeout=5)
        if process.stderr is not None:
            process.stderr.close()
    assert "track" in json.loads(summary.read_text())
    time.sleep(0)  # nothing left running
