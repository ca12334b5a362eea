"""What ``summary.json`` says about a run: how it ended, where it went, what it drove.

Pure functions of what the run and the record hold; :class:`~rover_nfs.run.record.RunRecord`
writes their result.
"""

from __future__ import annotations

from collections.abc import Sequence
from datetime import UTC, datetime
from importlib import metadata
from typing import TYPE_CHECKING, Any

from rover_nfs.errors import ErrorKind
from rover_nfs.geodesy import LocalFrame
from rover_nfs.link.report import UploadReport

if TYPE_CHECKING:  # the driver imports the record's TrackPoint
    from rover_nfs.run.driver import RunResult

__all__ = ["ending", "place", "upload_entry", "utc_iso", "versions"]


def utc_iso(unix_time_s: float) -> str:
    """ISO 8601 in UTC with a ``Z``, to the millisecond: ``2026-12-22T07:45:03.125Z``."""
    stamp = datetime.fromtimestamp(unix_time_s, UTC)
    return stamp.strftime("%Y-%m-%dT%H:%M:%S.") + f"{stamp.microsecond // 1000:03d}Z"


def place(frame: LocalFrame | None, xy: Sequence[float] | None) -> dict[str, float] | None:
    """A point of the map in both forms: local metres and, with a frame, WGS84 degrees."""
    if xy is None:
        return None
    entry = {"x_m": float(xy[0]) + 0.0, "y_m": float(xy[1]) + 0.0}  # no "-0.0"
    if frame is not None:
        lat, lon = frame.to_latlon(float(xy[0]), float(xy[1]))
        entry |= {"lat_deg": round(float(lat), 8), "lon_deg": round(float(lon), 8)}
    return entry


def versions() -> dict[str, str | None]:
    """The versions of rover-nfs and pymavlink that made the record."""
    from rover_nfs import __version__

    try:
        pymavlink = metadata.version("pymavlink")
    except metadata.PackageNotFoundError:
        pymavlink = None
    return {"rover_nfs": __version__, "pymavlink": pymavlink}


def upload_entry(report: UploadReport) -> dict[str, Any]:
    return {"type": report.mission_type.name.lower(), "items": report.item_count,
            "transfer": report.transfer, "verified": report.verified,
            "acknowledged": report.acknowledged, "content_hash": report.content_hash,
            "elapsed_s": report.elapsed_s, "summary": report.summary}


def _error_kind(error: BaseException) -> ErrorKind | None:
    if isinstance(error, KeyboardInterrupt):
        return ErrorKind.INTERRUPTED
    kind = getattr(error, "kind", None)
    return kind if isinstance(kind, ErrorKind) else None


def ending(result: RunResult | None, error: BaseException | None,
           exit_code: int | None) -> dict[str, Any]:
    """How the run ended: ``outcome`` (``complete``, ``stopped``, ``failed``), ``kind``,
    ``reason``, ``exit_code`` (when known), and ``partial``: the run did not complete, or the
    record was finished from an exception (``error`` holds its text)."""
    if error is not None:
        kind = _error_kind(error)
        name = type(error).__name__
        text = str(error) or ("interrupted (Ctrl-C)" if kind is ErrorKind.INTERRUPTED else name)
        return {
            "outcome": "stopped" if kind is ErrorKind.INTERRUPTED else "failed",
            "kind": None if kind is None else kind.value,
            "reason": text if result is None else result.reason or text,
            "exit_code": exit_code,
            "partial": True,
            "error": f"{name}: {error}" if str(error) else name,
        }
    if result is None:
        return {"outcome": None, "kind": None,
                "reason": "the record was finished without the run's result",
                "exit_code": exit_code, "partial": True, "error": None}
    return {
        "outcome": result.outcome,
        "kind": None if result.kind is None else result.kind.value,
        "reason": result.reason,
        "exit_code": exit_code,
        "partial": result.outcome != "complete",
        "error": None,
    }
