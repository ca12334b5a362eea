"""The folder a run record goes into: a new one, never another run's.

:func:`claim_folder` takes a folder it is given (created if missing) and refuses one that holds
anything, unless told to replace a record there (``overwrite``, for the demo's own folders);
:func:`claim_new_folder` makes a fresh ``<stamp>`` folder, or ``<stamp>-2``, ``<stamp>-3``, …
when that one exists (two runs started within the same second). Both run before the vehicle is
contacted, so a refusal costs nothing.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterable
from pathlib import Path

from rover_nfs.errors import InputError

__all__ = ["claim_folder", "claim_new_folder"]

#: Highest suffix tried for a default folder before giving up (a clock stuck on one second).
_MAX_SUFFIX = 999


def claim_folder(directory: str | Path, *, overwrite: bool = False,
                 own_files: Iterable[str] = ()) -> Path:
    """``directory``, created (with its parents) if missing; :class:`InputError` if it exists
    and is not empty, unless ``overwrite``: then the files matching the patterns in
    ``own_files`` (a previous record's) are removed first, so that none of an old run is left
    among the new one's."""
    path = Path(directory)
    if path.exists() and not path.is_dir():
        raise InputError("is a file, not a folder: give a folder for the run record",
                         source=str(path))
    if path.is_dir():
        if not overwrite:
            if any(path.iterdir()):
                raise InputError(
                    "the run record folder exists and is not empty, and a record never "
                    "replaces another: give a new folder (--record DIR), or move this one away",
                    source=str(path))
        else:
            for pattern in own_files:
                for old in path.glob(pattern):
                    with contextlib.suppress(FileNotFoundError, IsADirectoryError):
                        old.unlink()
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise InputError(f"cannot create the run record folder: {error.strerror or error}",
                         source=str(path)) from None
    return path


def claim_new_folder(parent: str | Path, stamp: str) -> Path:
    """A new folder ``parent/stamp`` (``parent`` created if missing), or the first of
    ``stamp-2``, ``stamp-3``, … that does not exist yet; created here, so no other run takes
    it."""
    base = Path(parent)
    try:
        base.mkdir(parents=True, exist_ok=True)
        for n in range(1, _MAX_SUFFIX + 1):
            candidate = base / (stamp if n == 1 else f"{stamp}-{n}")
            try:
                candidate.mkdir()
            except FileExistsError:
                continue
            return candidate
    except OSError as error:
        raise InputError(f"cannot create a run record folder: {error.strerror or error}",
                         source=str(base)) from None
    raise InputError(f"{_MAX_SUFFIX} run record folders named {stamp!r} exist already",
                     source=str(base))
