"""What a SiK telemetry radio says about itself (``RADIO_STATUS``), and pacing our sends by it.

SiK radios insert a ``RADIO_STATUS`` into the stream about once a second, from system 51
component 68: signal strength (``rssi``, and ``remrssi`` as the radio at the other end
hears us), background noise at both ends, receive errors and corrected packets, and ``txbuf``,
the share of the radio's transmit buffer still free. The ground station's own radio reports
the buffer that our sends fill.

:class:`RadioPacing` is ArduPilot's adaptive software flow control
(``GCS_MAVLINK::handle_radio_status`` in ``libraries/GCS_MAVLink/GCS_Common.cpp``), applied to
what we send: below 20 % free each report adds 60 ms between our messages, below 50 % 20 ms
(up to 2 s); above 95 % it takes off 40 ms (down to 0.2 s, then by the next rule), above 90 %
20 ms. MAVProxy itself does not pace by ``txbuf`` (it shows the radio's figures only). Pure:
it is told the reports and asked for the gap; the connection waits.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

__all__ = ["RADIO_COMPONENT_ID", "RADIO_SYSTEM_ID", "RadioPacing", "RadioStatus"]

#: The ids SiK firmware sends its own ``RADIO_STATUS`` with ('3' and 'D').
RADIO_SYSTEM_ID = 51
RADIO_COMPONENT_ID = 68

_MAX_SLOWDOWN_S = 2.0
_FAST_RECOVERY_ABOVE_S = 0.2


@dataclass(frozen=True, slots=True)
class RadioStatus:
    """One ``RADIO_STATUS`` (SiK units: rssi and noise are the radio's raw 0..255 readings,
    about 1.9 per dB)."""

    rssi: int
    remrssi: int
    noise: int
    remnoise: int
    txbuf: int
    """Free transmit buffer, percent."""
    rxerrors: int
    fixed: int

    @classmethod
    def from_message(cls, message: Any) -> RadioStatus:
        return cls(int(message.rssi), int(message.remrssi), int(message.noise),
                   int(message.remnoise), int(message.txbuf), int(message.rxerrors),
                   int(message.fixed))

    @property
    def fade_margin(self) -> int:
        """The weaker end's signal above its noise (raw units; MAVProxy shows red below 10)."""
        return min(self.rssi - self.noise, self.remrssi - self.remnoise)

    def describe(self) -> str:
        """``RSSI 180 (remote 175), noise 40 (remote 42), transmit buffer 97% free``."""
        weak = ", weak signal" if self.fade_margin < 10 else ""
        return (f"RSSI {self.rssi} (remote {self.remrssi}), noise {self.noise} (remote "
                f"{self.remnoise}), transmit buffer {self.txbuf}% free, {self.rxerrors} receive "
                f"errors{weak}")


class RadioPacing:
    """The gap to keep between our messages, from the radio's reports (see the module)."""

    def __init__(self) -> None:
        self.slowdown_s = 0.0

    def report(self, status: RadioStatus) -> None:
        """One ``RADIO_STATUS`` of our own radio."""
        txbuf = status.txbuf
        if txbuf < 20 and self.slowdown_s < _MAX_SLOWDOWN_S:
            self.slowdown_s += 0.060  # very low on space: slow down a lot
        elif txbuf < 50 and self.slowdown_s < _MAX_SLOWDOWN_S:
            self.slowdown_s += 0.020
        elif txbuf > 95 and self.slowdown_s > _FAST_RECOVERY_ABOVE_S:
            self.slowdown_s -= 0.040  # plenty of space: speed up a lot
        elif txbuf > 90 and self.slowdown_s > 0:
            self.slowdown_s = max(self.slowdown_s - 0.020, 0.0)
        self.slowdown_s = round(self.slowdown_s, 6)  # no drift from adding 0.02s up

    @property
    def slowed(self) -> bool:
        return self.slowdown_s > 0
