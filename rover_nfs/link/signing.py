"""MAVLink 2 message signing on the ground side: the key, and what a signed link does.

Owns the signing key (:class:`SigningKey`, :func:`load_signing_key`) and the codec of a signed
connection (:func:`new_codec`, :class:`ReceivedSignatures`); :mod:`rover_nfs.link.connection`
uses them. The scheme is MAVLink 2's: each packet carries a link id, a 48-bit timestamp in
10 µs units since 2015-01-01 that must increase on every stream (link id, system, component),
and the first 6 bytes of SHA-256(key + packet). A key is 32 bytes; ArduPilot installs it with
``SETUP_SIGNING`` and MAVProxy's ``signing setup PASSPHRASE`` derives it as SHA-256 of the
passphrase, so :func:`load_signing_key` takes either a key file or such a passphrase.

With a key, everything sent is signed. Replies are sorted: a valid signature passes, a
signature that does not verify (another key, a replay, a forgery) is dropped, and an unsigned
message passes but is counted, so that the caller can warn that the vehicle does not sign.
The key never appears in a ``repr``, a ``str`` or an error message.
"""

from __future__ import annotations

import hashlib
import hmac
import itertools
import string
import time
from collections import Counter
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from rover_nfs.errors import InputError

__all__ = [
    "KEY_BYTES",
    "ReceivedSignatures",
    "SigningKey",
    "load_signing_key",
    "new_codec",
    "refresh_timestamp",
    "signing_timestamp",
]

#: A MAVLink 2 signing key is 32 bytes.
KEY_BYTES = 32
#: 2015-01-01T00:00:00Z, the origin of signing timestamps, as a Unix time.
_EPOCH_2015_S = 1_420_070_400
#: A new stream may start at most this far (10 µs units) behind our own timestamp: one minute,
#: as in the MAVLink specification.
_NEW_STREAM_SLACK = 60 * 100_000
#: Longest key file read: 64 hex digits plus line endings and spaces; anything longer is wrong.
_KEY_FILE_LIMIT = 256
#: Messages that telemetry radios insert themselves, never signed (ArduPilot accepts them
#: unsigned too): not counted as the vehicle's unsigned replies.
_RADIO_MESSAGES = frozenset({mavlink2.MAVLINK_MSG_ID_RADIO_STATUS, mavlink2.MAVLINK_MSG_ID_RADIO})
_SIGNATURE_BYTES = 13  # link id (1), timestamp (6), signature (6)
#: Each signed connection of this process gets its own link id, so that two connections to one
#: vehicle are two streams and their timestamps never collide.
_link_ids = itertools.count(1)


class SigningKey:
    """A 32-byte MAVLink 2 signing key; its ``repr`` and ``str`` never show the bytes."""

    __slots__ = ("_secret", "source")

    def __init__(self, secret: bytes, *, source: str = "bytes") -> None:
        if len(secret) != KEY_BYTES:
            raise ValueError(f"a MAVLink signing key is {KEY_BYTES} bytes, got {len(secret)}")
        self._secret = bytes(secret)
        self.source = source  #: where it came from: "file", "passphrase" or "bytes"

    @classmethod
    def from_passphrase(cls, passphrase: str) -> SigningKey:
        """SHA-256 of the passphrase (UTF-8), as MAVProxy's ``signing setup`` derives it."""
        if not passphrase:
            raise InputError("the signing passphrase is empty")
        return cls(hashlib.sha256(passphrase.encode("utf-8")).digest(), source="passphrase")

    @classmethod
    def from_file(cls, path: str | Path) -> SigningKey:
        """A key file: 32 raw bytes, or 64 hexadecimal digits (surrounding blanks ignored)."""
        name = str(path)
        try:
            with open(path, "rb") as file:
                data = file.read(_KEY_FILE_LIMIT + 1)
        except OSError as error:
            reason = error.strerror or type(error).__name__
            raise InputError(f"cannot read the signing key file: {reason}", source=name) from None
        if len(data) == KEY_BYTES:
            return cls(data, source="file")
        text = data.strip()
        if len(text) == 2 * KEY_BYTES and all(chr(b) in string.hexdigits for b in text):
            return cls(bytes.fromhex(text.decode("ascii")), source="file")
        size = f"{len(data)} bytes" if len(data) <= _KEY_FILE_LIMIT else \
            f"more than {_KEY_FILE_LIMIT} bytes"
        raise InputError(f"a signing key file holds {KEY_BYTES} raw bytes or {2 * KEY_BYTES} "
                         f"hexadecimal digits; this one has {size} that are neither",
                         source=name)

    @property
    def secret(self) -> bytes:
        """The 32 bytes (for the codec only: never log or print them)."""
        return self._secret

    def __eq__(self, other: object) -> bool:
        return isinstance(other, SigningKey) and hmac.compare_digest(self._secret, other._secret)

    def __hash__(self) -> int:
        return hash(hashlib.sha256(b"rover-nfs signing key " + self._secret).digest())

    def __repr__(self) -> str:
        return f"SigningKey(<{KEY_BYTES} bytes from {self.source}, hidden>)"

    __str__ = __repr__


def load_signing_key(value: str) -> SigningKey:
    """The key ``--signing-key VALUE`` names: the file at ``VALUE`` if there is one (32 raw
    bytes or 64 hex digits), otherwise ``VALUE`` as a passphrase (SHA-256, as MAVProxy).

    Raises :class:`~rover_nfs.errors.InputError` that never quotes ``VALUE`` or the key.
    """
    if not value:
        raise InputError("the signing passphrase is empty")
    path = Path(value)
    try:
        is_file = path.is_file()
    except (OSError, ValueError):  # a passphrase too long or odd to be a path
        is_file = False
    return SigningKey.from_file(path) if is_file else SigningKey.from_passphrase(value)


def signing_timestamp(unix_time_s: float) -> int:
    """A signing timestamp: 10 µs units since 2015-01-01 (0 for a clock set before then)."""
    return max(int((unix_time_s - _EPOCH_2015_S) * 100_000), 0)


class _SigningCodec(mavlink2.MAVLink):
    """The dialect's codec, checking a signature before it believes the timestamp.

    pymavlink records a stream's timestamp before it compares the signature, so one forged
    packet with a far-future timestamp would make every later genuine packet of that stream
    look like a replay; here only a packet that verifies moves the stream on. Counts the
    packets signed with another key apart from replays (which a duplicating radio makes too).
    """

    wrong_key = 0
    replayed = 0

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:
        state = self.signing
        digest = hashlib.sha256(state.secret_key + bytes(msgbuf[:-6])).digest()[:6]
        if not hmac.compare_digest(digest, bytes(msgbuf[-6:])):
            self.wrong_key += 1
            return False
        stream = (msgbuf[-_SIGNATURE_BYTES], srcSystem, srcComponent)
        timestamp = int.from_bytes(msgbuf[-12:-6], "little")
        last = state.stream_timestamps.get(stream)
        if (last is None and timestamp + _NEW_STREAM_SLACK < state.timestamp) or (
                last is not None and timestamp <= last):
            # A stream "starting" over a minute ago, or not moving on: a replay, or a packet
            # that the radio duplicated or reordered.
            self.replayed += 1
            return False
        state.stream_timestamps[stream] = timestamp
        state.timestamp = max(state.timestamp, timestamp)
        return True


def _accept_for_sorting(mav: Any, message_id: int) -> bool:
    # Let every packet through pymavlink's own check: ReceivedSignatures.keep decides, as it
    # can tell an unsigned packet (counted) from a bad signature (dropped).
    return True


def new_codec(file: Any, src_system: int, src_component: int,
              key: SigningKey | None) -> _SigningCodec:
    """A MAVLink 2 codec (ArduPilot dialect) for one connection; signing when ``key`` is set."""
    mav = _SigningCodec(file, srcSystem=src_system, srcComponent=src_component)
    if key is not None:
        mav.signing.secret_key = key.secret
        mav.signing.sign_outgoing = True
        mav.signing.link_id = next(_link_ids) % 256
        mav.signing.timestamp = signing_timestamp(time.time())
        mav.signing.allow_unsigned_callback = _accept_for_sorting
    return mav


def refresh_timestamp(mav: Any, unix_time_s: float) -> None:
    """Keep the next outgoing timestamp at least the wall clock's, so that a peer meeting this
    stream later does not take it for a replay from minutes ago."""
    if mav.signing.secret_key is not None:
        mav.signing.timestamp = max(mav.signing.timestamp, signing_timestamp(unix_time_s))


def _carries_signature(message: Any) -> bool:
    return bool(message.get_header().incompat_flags & mavlink2.MAVLINK_IFLAG_SIGNED)


class ReceivedSignatures:
    """What one connection heard, by signature, and which messages it keeps."""

    def __init__(self, codec: _SigningCodec, *, key_set: bool) -> None:
        self._codec = codec
        self.key_set = key_set
        self.signed = 0  #: messages with a valid signature (any signature, without a key)
        self.bad = 0  #: messages dropped because their signature did not verify
        self.unsigned_by_system: Counter[int] = Counter()  #: unsigned, radios' own excluded

    def keep(self, message: Any) -> bool:
        """Count ``message``; False when it must be dropped (its signature did not verify)."""
        if message.get_signed() or (not self.key_set and _carries_signature(message)):
            self.signed += 1
            return True
        if _carries_signature(message):
            self.bad += 1
            return False
        if message.get_msgId() not in _RADIO_MESSAGES:
            self.unsigned_by_system[message.get_srcSystem()] += 1
        return True

    def failure_hint(self) -> str | None:
        """Why a vehicle may not be answering, as far as signatures tell; None if they don't."""
        wrong_key = self._codec.wrong_key
        if self.key_set and wrong_key:
            return (f"{wrong_key} messages on the link were signed with another key and were "
                    "ignored: check that the vehicle has this signing key")
        if not self.key_set and self.signed:
            return ("the vehicle signs its messages (MAVLink 2 signing) and ignores unsigned "
                    "ones: connect with its signing key")
        return None
