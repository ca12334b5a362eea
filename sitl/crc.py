"""ArduPilot's CRC-32 (``crc_crc32`` in ``libraries/AP_Math/crc.cpp``), as MAVFTP's
``CalcFileCRC32`` reports it.

The reflected polynomial 0xEDB88320 of zlib, but started from the value it is given (0 for a
file: ``AP_Filesystem::crc32``) and never inverted, at the start or at the end. So it is *not*
``zlib.crc32``: for the same bytes, ``crc32(data) == zlib.crc32(data, 0xFFFFFFFF) ^
0xFFFFFFFF``. Confirmed on ArduPilot Rover SITL: the CRC it reported for a 124-byte
``@MISSION/mission.dat`` (0x66f69e38) was this function of the bytes it served.
"""

from __future__ import annotations

__all__ = ["crc32"]


def _table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        value = byte
        for _ in range(8):
            value = (value >> 1) ^ 0xEDB88320 if value & 1 else value >> 1
        table.append(value)
    return tuple(table)


_TABLE = _table()


def crc32(data: bytes, crc: int = 0) -> int:
    """The CRC of ``data`` continued from ``crc`` (0 to start), as ArduPilot computes it."""
    for byte in data:
        crc = _TABLE[(crc ^ byte) & 0xFF] ^ (crc >> 8)
    return crc
