"""Numbers as a person reads them in output: a fixed format that never shows ``-0.00``."""

from __future__ import annotations

__all__ = ["format_number"]


def format_number(value: float, spec: str = ".2f") -> str:
    """``value`` formatted by ``spec``, never as ``-0.00``: a rounding of a tiny negative (or
    -0.0 itself) is shown as 0, with the width of ``spec`` kept.

    >>> format_number(-0.001), format_number(-0.0, "g"), format_number(-1e-9, "8.2f")
    ('0.00', '0', '    0.00')
    >>> format_number(-0.006)
    '-0.01'
    """
    text = format(value, spec)
    body = text.lstrip()
    if body.startswith("-") and float(body) == 0.0:
        text = text[1:] if text.startswith("-") else text.replace("-", " ", 1)
    return text
