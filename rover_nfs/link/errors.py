"""Errors the link adds to those of the protocol and mission layers."""

from __future__ import annotations

from rover_nfs.mission.errors import VerifyError

__all__ = ["UploadUnconfirmedError"]


class UploadUnconfirmedError(VerifyError):
    """The vehicle's final acknowledgement was lost and the read-back differs from what was
    sent: the upload did not complete (exit code 7, as for any read-back that differs)."""

    def __str__(self) -> str:
        return f"final ACK lost; read-back differs from what was sent: {self.difference}; " \
               "the upload did not complete"
