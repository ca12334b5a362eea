"""Round-trip estimation for the MAVFTP client: how long to wait for a reply.

RFC 6298 (TCP's retransmission timer): the first sample ``R`` sets ``srtt = R`` and
``rttvar = R / 2``; each later one ``rttvar = 3/4 rttvar + 1/4 |srtt - R|`` and
``srtt = 7/8 srtt + 1/8 R``; the timeout is ``srtt + 4 rttvar``, bounded by the config, and
after the config's ``resends_before_backoff`` resends of one request grows by ``backoff``
(doubles) with each. Only replies to requests sent once are samples
(Karn's rule): a reply to a resent request may answer either copy.
"""

from __future__ import annotations

from rover_nfs.protocol.ftp_config import FtpConfig

__all__ = ["RoundTrip"]


class RoundTrip:
    """The smoothed round trip and its variation, in seconds."""

    def __init__(self, config: FtpConfig) -> None:
        self.config = config
        self.srtt_s: float | None = None
        self.rttvar_s = 0.0
        self.samples = 0

    def sample(self, rtt_s: float) -> None:
        """One measured round trip (negative values, a clock mistake of the caller, count 0)."""
        rtt_s = max(0.0, rtt_s)
        if self.srtt_s is None:
            self.srtt_s, self.rttvar_s = rtt_s, rtt_s / 2
        else:
            self.rttvar_s = 0.75 * self.rttvar_s + 0.25 * abs(self.srtt_s - rtt_s)
            self.srtt_s = 0.875 * self.srtt_s + 0.125 * rtt_s
        self.samples += 1

    def timeout_s(self, resends: int = 0) -> float:
        """The wait for a reply to a request sent ``resends`` times before."""
        c = self.config
        base = c.initial_timeout_s if self.srtt_s is None else self.srtt_s + 4 * self.rttvar_s
        base = min(max(base, c.min_timeout_s), c.max_timeout_s)
        growth = min(max(resends - c.resends_before_backoff, 0), 16)
        return min(base * c.backoff ** growth, c.max_timeout_s)
