"""MAVLink 2 signing on the simulated rover, as ArduPilot's ``GCS_Signing`` does it.

Owns the rover's signing key and state: loading a key given on the command line
(:func:`load_key`: a key file of 32 raw bytes or 64 hex digits, else a passphrase hashed with
SHA-256 as MAVProxy's ``signing setup`` does), the codecs that sign and check
(:meth:`VehicleSigning.codec`) and ``SETUP_SIGNING`` (:meth:`VehicleSigning.handle_setup`).

As in ArduPilot, one key and one table of stream timestamps serve every connection, and with
a key set:

- everything the rover sends is signed;
- an incoming message is used only if its signature verifies and its timestamp is newer
  than the last one of its stream (link id, system, component); a new stream may start at
  most a minute behind the rover's own timestamp. Everything else is dropped silently, except
  ``RADIO_STATUS`` and ``RADIO``, which telemetry radios insert unsigned;
- ``SETUP_SIGNING`` must itself arrive signed with the current key (an unsigned one is
  dropped like any other message): ArduPilot exempts only its USB port, and every link of the
  simulator stands for a radio. Without a key, any ``SETUP_SIGNING`` installs one; an all-zero
  key with a zero timestamp turns signing off.

Sans-I/O: the caller passes the wall-clock time that timestamps are taken from.
"""

from __future__ import annotations

import hashlib
import hmac
import string
from pathlib import Path
from typing import Any

from sitl.codec import MavMessage, mavlink

__all__ = ["KEY_BYTES", "VehicleSigning", "load_key", "signing_timestamp"]

KEY_BYTES = 32
_EPOCH_2015_S = 1_420_070_400  # the origin of signing timestamps, as a Unix time
_NEW_STREAM_SLACK = 60 * 100_000  # one minute in 10 µs units
_MAX_KEY_FILE_BYTES = 256
#: Sent unsigned by telemetry radios themselves; ArduPilot's accept_unsigned_callback list.
_UNSIGNED_ALLOWED = frozenset({mavlink.MAVLINK_MSG_ID_RADIO_STATUS, mavlink.MAVLINK_MSG_ID_RADIO})


def load_key(value: str) -> bytes:
    """The 32-byte key that ``--signing-key VALUE`` names: the file ``VALUE`` if it exists,
    otherwise the SHA-256 of ``VALUE`` as a passphrase. ValueError never quotes the key."""
    if not value:
        raise ValueError("the signing passphrase is empty")
    path = Path(value)
    try:
        is_file = path.is_file()
    except (OSError, ValueError):
        is_file = False
    if not is_file:
        return hashlib.sha256(value.encode("utf-8")).digest()
    try:
        with path.open("rb") as file:
            data = file.read(_MAX_KEY_FILE_BYTES + 1)
    except OSError as error:
        raise ValueError(f"cannot read the signing key file {value}: "
                         f"{error.strerror or type(error).__name__}") from None
    if len(data) == KEY_BYTES:
        return data
    digits = data.strip()
    if len(digits) == 2 * KEY_BYTES and all(chr(b) in string.hexdigits for b in digits):
        return bytes.fromhex(digits.decode("ascii"))
    raise ValueError(f"the signing key file {value} must hold {KEY_BYTES} raw bytes or "
                     f"{2 * KEY_BYTES} hexadecimal digits (it has "
                     f"{len(data) if len(data) <= _MAX_KEY_FILE_BYTES else 'too many'} bytes)")


def signing_timestamp(unix_time_s: float) -> int:
    """10 µs units since 2015-01-01 (0 before then)."""
    return max(int((unix_time_s - _EPOCH_2015_S) * 100_000), 0)


class _Codec(mavlink.MAVLink):
    """The dialect's codec with signatures verified before a timestamp is believed (pymavlink
    records the timestamp first, so one forged packet dated far ahead would lock the real
    ground station out of its stream)."""

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:
        state = self.signing
        expected = hashlib.sha256(state.secret_key + bytes(msgbuf[:-6])).digest()[:6]
        if not hmac.compare_digest(expected, bytes(msgbuf[-6:])):
            return False
        stream = (msgbuf[-13], srcSystem, srcComponent)
        timestamp = int.from_bytes(msgbuf[-12:-6], "little")
        previous = state.stream_timestamps.get(stream)
        if previous is None:
            if timestamp + _NEW_STREAM_SLACK < state.timestamp:
                return False  # a stream "starting" over a minute ago: a replay
        elif timestamp <= previous:
            return False  # a replay, or a packet the link duplicated or reordered
        state.stream_timestamps[stream] = timestamp
        state.timestamp = max(state.timestamp, timestamp)
        return True


def _allow_unsigned(mav: Any, message_id: int) -> bool:
    return message_id in _UNSIGNED_ALLOWED


class VehicleSigning:
    """The rover's key and signing state, shared by its encoder and all its decoders."""

    def __init__(self, key: bytes | None = None, *, unix_time_s: float = 0.0) -> None:
        self.state = mavlink.MAVLinkSigning()
        self.keys_installed = 0  #: SETUP_SIGNING messages that took effect
        self.install(key, signing_timestamp(unix_time_s))

    def __repr__(self) -> str:
        return f"VehicleSigning(enabled={self.enabled}, rejected={self.rejected})"

    @property
    def enabled(self) -> bool:
        return self.state.secret_key is not None

    @property
    def rejected(self) -> int:
        """Incoming messages dropped: unsigned, signed with another key, or replayed."""
        return int(self.state.reject_count)

    def install(self, key: bytes | None, timestamp: int) -> None:
        """Sign with ``key`` from ``timestamp`` on (``None``, or all zeros with a zero
        timestamp as SETUP_SIGNING says it, turns signing off)."""
        if key is not None and len(key) != KEY_BYTES:
            raise ValueError(f"a signing key is {KEY_BYTES} bytes, got {len(key)}")
        if key is None or (timestamp == 0 and not any(key)):
            self.state.secret_key = None
            self.state.sign_outgoing = False
            self.state.allow_unsigned_callback = None
            return
        self.state.secret_key = bytes(key)
        self.state.sign_outgoing = True
        self.state.allow_unsigned_callback = _allow_unsigned
        self.state.link_id = 0
        self.state.timestamp = max(self.state.timestamp, timestamp)

    def codec(self, src_system: int = 0, src_component: int = 0) -> Any:
        """A codec sharing this state (for :class:`sitl.codec.Encoder` or ``Decoder``)."""
        mav = _Codec(None, srcSystem=src_system, srcComponent=src_component)
        mav.signing = self.state
        return mav

    def advance(self, unix_time_s: float) -> None:
        """Keep outgoing timestamps at least the wall clock's, as ArduPilot does from GPS time:
        a ground station opening a new stream rejects one more than a minute behind its own."""
        if self.enabled:
            self.state.timestamp = max(self.state.timestamp, signing_timestamp(unix_time_s))

    def handle_setup(self, message: MavMessage, sysid: int, unix_time_s: float) -> bool:
        """Install the key of a ``SETUP_SIGNING`` for us; True when ``message`` was one (it
        arrived here, so with a key set it was signed with that key)."""
        if message.get_type() != "SETUP_SIGNING":
            return False
        if message.target_system in (0, sysid):
            timestamp = int(message.initial_timestamp)
            key = bytes(message.secret_key)
            if timestamp or any(key):
                timestamp = max(timestamp, signing_timestamp(unix_time_s))
            self.install(key, timestamp)
            self.keys_installed += 1
        return True
