"""MAVLink 2 signing end to end: the ground side (``rover_nfs.link``, ``--signing-key``) against
the simulated rover (``SitlConfig(signing_key=...)``) over real loopback sockets, and the keys
never shown anywhere."""

from __future__ import annotations

import hashlib
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from link_fixtures import flight_plan, scaled_config, scaled_ftp_config
from pymavlink.dialects.v20 import ardupilotmega as mav
from sitl_fixtures import connect as sitl_client
from sitl_fixtures import start_rover  # noqa: F401

import rover_nfs.link.vehicle
from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.main import build_parser as build_cli_parser
from rover_nfs.cli.main import main
from rover_nfs.errors import InputError, LinkError
from rover_nfs.link import connect
from rover_nfs.link.signing import SigningKey, load_signing_key
from rover_nfs.link.vehicle import UNSIGNED_REPLIES_WARNING
from rover_nfs.mission import save_waypoints
from rover_nfs.protocol import TransferTimeoutError
from sitl import FaultConfig, SitlConfig
from sitl.cli import build_parser, config_from_args
from sitl.signing import load_key

SPEEDUP = 20.0
KEY = bytes(range(100, 132))
OTHER_KEY = bytes(range(1, 33))
PASSPHRASE = "correct horse battery staple"


@pytest.fixture
def scaled_capabilities_wait(monkeypatch: pytest.MonkeyPatch) -> None:
    """The link's wait for the vehicle's capabilities (``AUTOPILOT_VERSION``, which picks
    MAVFTP) scaled to the rover's speed-up, as ``scaled_config`` scales the transfers': a rover
    that ignores us leaves it to run out before the mission protocol is tried."""
    monkeypatch.setattr(rover_nfs.link.vehicle, "CAPABILITIES_TIMEOUT_S",
                        rover_nfs.link.vehicle.CAPABILITIES_TIMEOUT_S / SPEEDUP)


def secrets_of(key: bytes) -> list[str]:
    """Ways a key could leak into text."""
    return [key.hex(), key.hex().upper(), repr(key), str(list(key))]


def assert_no_key(text: str, *keys: bytes) -> None:
    for key in keys:
        for secret in secrets_of(key):
            assert secret not in text


# -- key loading ---------------------------------------------------------------------------------


def test_key_from_raw_file_hex_file_and_passphrase(tmp_path: Path) -> None:
    raw = tmp_path / "raw.key"
    raw.write_bytes(KEY)
    hex_file = tmp_path / "hex.key"
    hex_file.write_text(KEY.hex().upper() + "\n")
    assert load_signing_key(str(raw)).secret == KEY
    assert load_signing_key(str(hex_file)).secret == KEY
    from_phrase = load_signing_key(PASSPHRASE)
    assert from_phrase.secret == hashlib.sha256(PASSPHRASE.encode()).digest()  # as MAVProxy
    assert from_phrase.source == "passphrase"
    # The simulator's own loader agrees, though it shares no code with the ground side.
    assert load_key(str(raw)) == load_key(str(hex_file)) == KEY
    assert load_key(PASSPHRASE) == from_phrase.secret


def test_bad_keys_are_refused_without_showing_them(tmp_path: Path) -> None:
    short = tmp_path / "short.key"
    short.write_bytes(KEY[:31])
    odd_hex = tmp_path / "odd.key"
    odd_hex.write_text(KEY.hex()[:-1] + "g")
    for path in (short, odd_hex):
        with pytest.raises(InputError, match="32 raw bytes or 64 hexadecimal") as caught:
            load_signing_key(str(path))
        assert str(path) in str(caught.value)
        assert_no_key(str(caught.value), KEY)
        with pytest.raises(ValueError, match="32 raw bytes or 64 hexadecimal") as sitl_caught:
            load_key(str(path))
        assert_no_key(str(sitl_caught.value), KEY)
    with pytest.raises(InputError, match="passphrase is empty"):
        load_signing_key("")
    with pytest.raises(ValueError, match="passphrase is empty"):
        load_key("")


def test_key_objects_and_configs_never_show_the_bytes() -> None:
    key = SigningKey(KEY)
    for text in (repr(key), str(key), f"{key}", repr([key])):
        assert_no_key(text, KEY)
        assert "hidden" in text
    assert SigningKey(KEY) == key and SigningKey(OTHER_KEY) != key
    with pytest.raises(ValueError, match="32 bytes, got 3"):
        SigningKey(b"abc")
    assert_no_key(repr(SitlConfig(listen=["tcp:127.0.0.1:0"], signing_key=KEY)), KEY)
    with pytest.raises(ValueError, match="32 bytes, got 3"):
        SitlConfig(listen=["tcp:127.0.0.1:0"], signing_key=b"abc")


def test_sitl_command_line_takes_a_key_file_or_passphrase(tmp_path: Path, capsys) -> None:
    key_file = tmp_path / "rover.key"
    key_file.write_text(KEY.hex())
    args = build_parser().parse_args(["--listen", "tcp:127.0.0.1:0", "--signing-key",
                                      str(key_file)])
    assert config_from_args(args).signing_key == KEY
    args = build_parser().parse_args(["--signing-key", PASSPHRASE])
    assert config_from_args(args).signing_key == hashlib.sha256(PASSPHRASE.encode()).digest()
    short = tmp_path / "short.key"
    short.write_bytes(KEY[:20])
    with pytest.raises(SystemExit):
        build_parser().parse_args(["--signing-key", str(short)])
    assert "32 raw bytes or 64 hexadecimal digits" in capsys.readouterr().err


# -- the link ------------------------------------------------------------------------------------


def test_signed_ground_and_signed_rover_upload_and_verify(start_rover) -> None:  # noqa: F811
    rover = start_rover(speedup=SPEEDUP, signing_key=KEY)
    mission = flight_plan(20)
    with connect(rover.endpoints[0], timeout_s=5, config=scaled_config(SPEEDUP),
                 signing_key=SigningKey(KEY)) as link:
        report = link.upload(mission)
        assert report.verified
        assert link.unsigned_replies == 0 and link.signing_warning() is None
        assert link.connection.signatures.signed > 0 and link.connection.signatures.bad == 0
    assert len(rover.state.mission_items) == 20
    assert rover.signing.rejected == 0


def test_unsigned_ground_is_ignored_by_a_signed_rover(
        start_rover, scaled_capabilities_wait: None) -> None:  # noqa: F811
    rover = start_rover(speedup=SPEEDUP, signing_key=KEY)
    # Its heartbeats are heard (signed messages decode without the key), but it ignores us.
    with connect(rover.endpoints[0], timeout_s=5, config=scaled_config(SPEEDUP, retries=1)) \
            as link, pytest.raises(TransferTimeoutError) as caught:
        link.upload(flight_plan(5))
    message = str(caught.value)
    assert "the vehicle signs its messages" in message and "signing key" in message
    assert rover.state.mission_items == () and not rover.state.uploading
    assert rover.signing.rejected > 0


def test_wrong_key_is_ignored_by_the_rover_and_said_so(start_rover) -> None:  # noqa: F811
    rover = start_rover(speedup=SPEEDUP, signing_key=KEY)
    # The rover's replies fail our check too, so not even its heartbeat counts.
    with pytest.raises(LinkError, match="signed with another key") as caught:
        connect(rover.endpoints[0], timeout_s=1.5, signing_key=SigningKey(OTHER_KEY))
    assert_no_key(str(caught.value), KEY, OTHER_KEY)
    assert rover.state.mission_items == ()
    assert rover.signing.rejected > 0


def test_a_signed_ground_station_warns_about_an_unsigned_rover(start_rover) -> None:  # noqa: F811
    rover = start_rover(speedup=SPEEDUP)
    with connect(rover.endpoints[0], timeout_s=5, config=scaled_config(SPEEDUP),
                 signing_key=SigningKey(KEY)) as link:
        assert link.upload(flight_plan(8)).verified  # an unsigned rover reads signed packets
        assert link.unsigned_replies > 0
        warning = link.signing_warning()
        assert warning is not None and warning.startswith(UNSIGNED_REPLIES_WARNING)
        assert link.signing_warning() is None  # once
    assert len(rover.state.mission_items) == 8


def test_a_forged_packet_dated_ahead_does_not_lock_out_the_real_station(
        start_rover) -> None:  # noqa: F811
    rover = start_rover(speedup=SPEEDUP, signing_key=KEY)
    with connect(rover.endpoints[0], timeout_s=5, config=scaled_config(SPEEDUP),
                 signing_key=SigningKey(KEY)) as link:
        # Same ids and link id as the real station, another key, dated an hour ahead: were its
        # timestamp believed before its signature, the station's packets would look replayed.
        forger = sitl_client(rover)
        forger.mav.signing.secret_key = OTHER_KEY
        forger.mav.signing.sign_outgoing = True
        forger.mav.signing.link_id = link.connection._mav.signing.link_id
        forger.mav.signing.timestamp = int((time.time() - 1_420_070_400 + 3600) * 100_000)
        forger.send(mav.MAVLink_mission_clear_all_message(1, 1, 0))
        rover.wait_for(lambda s: rover.signing.rejected >= 1, timeout_s=2)
        assert link.upload(flight_plan(3)).verified
    assert len(rover.state.mission_items) == 3


def test_a_replayed_signed_packet_is_dropped(start_rover) -> None:  # noqa: F811
    rover = start_rover(speedup=SPEEDUP, signing_key=KEY)
    station = sitl_client(rover)
    station.mav.signing.secret_key = KEY
    station.mav.signing.sign_outgoing = True
    station.mav.signing.timestamp = int((time.time() - 1_420_070_400) * 100_000)
    clear = mav.MAVLink_mission_clear_all_message(1, 1, 0).pack(station.mav)
    station.sock.sendall(clear)
    assert station.recv("MISSION_ACK", 2.0) is not None  # genuine: the rover answers
    with connect(rover.endpoints[0], timeout_s=5, config=scaled_config(SPEEDUP),
                 signing_key=SigningKey(KEY)) as link:
        assert link.upload(flight_plan(3)).verified
    rejected = rover.signing.rejected
    station.sock.sendall(clear)  # the same bytes again
    rover.wait_for(lambda s: rover.signing.rejected > rejected, timeout_s=2)
    assert len(rover.state.mission_items) == 3


def test_setup_signing_installs_a_key_and_must_then_be_signed(start_rover) -> None:  # noqa: F811
    rover = start_rover(speedup=SPEEDUP)
    client = sitl_client(rover)
    client.send(mav.MAVLink_setup_signing_message(1, 1, list(KEY), 0))
    rover.wait_for(lambda s: rover.signing.enabled, timeout_s=2)
    # From now on an unsigned SETUP_SIGNING (here: to switch signing off) is ignored...
    client.send(mav.MAVLink_setup_signing_message(1, 1, [0] * 32, 0))
    client.send(mav.MAVLink_mission_clear_all_message(1, 1, 0))
    rover.wait_for(lambda s: rover.signing.rejected >= 2, timeout_s=2)
    assert rover.signing.enabled and rover.signing.keys_installed == 1
    # ...and a ground station with the key is served.
    with connect(rover.endpoints[0], timeout_s=5, config=scaled_config(SPEEDUP),
                 signing_key=SigningKey(KEY)) as link:
        assert link.upload(flight_plan(4)).verified
        assert link.unsigned_replies == 0


# -- the command line ----------------------------------------------------------------------------


def test_cli_upload_with_signing_key_file(start_rover, tmp_path: Path, capsys) -> None:  # noqa: F811
    rover = start_rover(speedup=SPEEDUP, signing_key=KEY)
    key_file = tmp_path / "rover.key"
    key_file.write_text(KEY.hex() + "\n")
    mission_file = tmp_path / "m.waypoints"
    save_waypoints(flight_plan(6), mission_file)
    code = main(["upload", str(mission_file), "--connect", rover.endpoints[0],
                 "--signing-key", str(key_file), "-q"])
    captured = capsys.readouterr()
    assert code == ExitCode.OK, captured.err
    assert "upload verified" in captured.out and "warning" not in captured.err
    assert len(rover.state.mission_items) == 6
    assert_no_key(captured.out + captured.err, KEY)


def test_cli_warns_once_about_an_unsigned_rover_and_never_shows_the_key(
        start_rover, tmp_path: Path, capsys) -> None:  # noqa: F811
    rover = start_rover(speedup=SPEEDUP)
    mission_file = tmp_path / "m.waypoints"
    save_waypoints(flight_plan(4), mission_file)
    code = main(["upload", str(mission_file), "--connect", rover.endpoints[0],
                 "--signing-key", PASSPHRASE, "-q"])
    captured = capsys.readouterr()
    assert code == ExitCode.OK
    assert captured.err.count(f"warning: {UNSIGNED_REPLIES_WARNING}") == 1
    assert PASSPHRASE not in captured.out + captured.err
    assert_no_key(captured.out + captured.err, hashlib.sha256(PASSPHRASE.encode()).digest())


def test_cli_without_the_key_fails_clearly_and_bad_key_files_are_usage_errors(
        start_rover, tmp_path: Path, capsys, scaled_capabilities_wait: None) -> None:  # noqa: F811
    rover = start_rover(speedup=SPEEDUP, signing_key=KEY)
    mission_file = tmp_path / "m.waypoints"
    save_waypoints(flight_plan(4), mission_file)
    code = main(["upload", str(mission_file), "--connect", rover.endpoints[0], "--retries", "0",
                 "-q"])
    err = capsys.readouterr().err
    assert code == ExitCode.LINK_ERROR, err
    assert "the vehicle signs its messages" in err
    assert rover.state.mission_items == ()

    bad = tmp_path / "bad.key"
    bad.write_bytes(KEY + b"x" * 7)
    code = main(["upload", str(mission_file), "--connect", rover.endpoints[0],
                 "--signing-key", str(bad)])
    err = capsys.readouterr().err
    assert code == ExitCode.USAGE
    assert "--signing-key" in err and "32 raw bytes or 64 hexadecimal digits" in err
    assert_no_key(err, KEY)


def test_signed_upload_survives_a_lossy_duplicating_link(start_rover) -> None:  # noqa: F811
    # The radio's duplicates fail the timestamp check (they look like replays) and count as
    # lost; the transfer's retries cover them.
    rover = start_rover(speedup=SPEEDUP, signing_key=KEY,
                        faults=FaultConfig(loss=0.1, dup=0.2, seed=3))
    with connect(rover.endpoints[0], timeout_s=5, config=scaled_config(SPEEDUP),
                 ftp_config=scaled_ftp_config(SPEEDUP), signing_key=SigningKey(KEY)) as link:
        assert link.upload(flight_plan(30)).verified
        assert link.connection.signatures.bad > 0  # some duplicates were refused
        assert link.connection.signatures.failure_hint() is None  # none had another key
    assert len(rover.state.mission_items) == 30


def test_every_link_command_takes_signing_key(tmp_path: Path) -> None:
    parser = build_cli_parser()
    for command in (["upload", "m.waypoints"], ["download", "-o", "m.plan"], ["clear"],
                    ["run", "example:field"]):
        args = parser.parse_args([*command, "--connect", "tcp:127.0.0.1:5760",
                                  "--signing-key", PASSPHRASE])
        assert args.signing_key == SigningKey.from_passphrase(PASSPHRASE), command


def test_sitl_process_signs_and_never_prints_the_key() -> None:
    process = subprocess.Popen(
        [sys.executable, "-m", "sitl", "--listen", "tcp:127.0.0.1:0", "--signing-key",
         PASSPHRASE], stderr=subprocess.PIPE, text=True)
    try:
        assert process.stderr is not None
        line = process.stderr.readline()
        match = re.search(r"(tcp:127\.0\.0\.1:\d+), signed", line)
        assert match, line
        with connect(match.group(1), timeout_s=5,
                     signing_key=load_signing_key(PASSPHRASE)) as link:
            assert link.connection.signatures.signed > 0 and link.signing_warning() is None
        process.send_signal(signal.SIGTERM)
        assert process.wait(timeout=10) == 0
        rest = process.stderr.read()
    finally:
        if process.poll() is None:
            process.kill()
            process.wait(timeout=5)
        if process.stderr is not None:
            process.stderr.close()
    assert PASSPHRASE not in line + rest
    assert_no_key(line + rest, hashlib.sha256(PASSPHRASE.encode()).digest())
