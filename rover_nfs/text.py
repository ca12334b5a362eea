"""Numbers as a person reads them in output: fixed decimals, never ``-0.00``, never an
exponent (``:g`` writes ``1e-05`` and ``1e+07``, which no one reads as metres)."""

from __future__ import annotations

__all__ = ["format_number", "short_number"]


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


def short_number(value: float, decimals: int = 2) -> str:
    """``value`` with at most ``decimals`` decimals and no trailing zeros, in fixed notation
    whatever its size: what messages use where ``:g`` would switch to an exponent.

    >>> short_number(1.0), short_number(2.50), short_number(-1.83612e-05), short_number(1e7)
    ('1', '2.5', '0', '10000000')
    >>> short_number(0.123456, 4), short_number(float("inf")), short_number(float("nan"))
    ('0.1235', 'inf', 'nan')
    """
    text = format_number(value, f".{decimals}f")
    if "." in text:
        text = text.rstrip("0").rstrip(".")
    return "0" if text == "-0" else text
