"""Subcommands of the ``avc`` command, one module per area (see :mod:`avc.cli`).

The option types below check a value when it is parsed (``--kp nan`` and ``--set kp=nan`` are
refused with the option named), so no command starts work on a value it cannot use.
"""

from __future__ import annotations

import argparse
import math


def _float(text) -> float:
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise argparse.ArgumentTypeError(f"expected a number, got {str(text)!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {str(text)!r}")
    return value


def number(text) -> float:
    """A finite real number."""
    return _float(text)


def positive(text) -> float:
    """A finite number > 0."""
    value = _float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {str(text)!r}")
    return value


def nonnegative(text) -> float:
    """A finite number >= 0."""
    value = _float(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {str(text)!r}")
    return value


def _int(text, low) -> int:
    try:
        value = int(str(text).strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {str(text)!r}") from None
    if value < low:
        raise argparse.ArgumentTypeError(f"expected an integer >= {low}, got {str(text)!r}")
    return value


def count(text) -> int:
    """An integer >= 1."""
    return _int(text, 1)


def natural(text) -> int:
    """An integer >= 0."""
    return _int(text, 0)


def within(low: float, high: float, what: str = "a number"):
    """A type: a finite number with ``low <= |value| <= high`` checked as ``low <= value <= high``
    (give ``low = -high`` for a signed quantity)."""
    def check(text) -> float:
        value = _float(text)
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"expected {what} from {low:g} to {high:g}, got {str(text)!r}")
        return value
    return check


def integer(low: int, high: int):
    """A type: an integer from ``low`` to ``high``."""
    def check(text) -> int:
        value = _int(text, low)
        if value > high:
            raise argparse.ArgumentTypeError(f"expected an integer from {low} to {high}, got {str(text)!r}")
        return value
    return check


def workers(text) -> int:
    """Local worker processes: 0 (in this process) to four per core."""
    import os
    return integer(0, 4 * (os.cpu_count() or 1))(text)


class _Deprecated(argparse.Action):
    """An old spelling of an option: stores like the new one (through ``convert`` when the old
    spelling took another unit) and warns on stderr."""

    def __init__(self, option_strings, dest, new: str = "", convert=None, **kwargs):
        self.new, self.convert = new, convert
        super().__init__(option_strings, dest, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        import sys
        print(f"avc: warning: {option_string} is deprecated and will be removed in the next release; "
              f"use {self.new}", file=sys.stderr)
        setattr(namespace, self.dest, values if self.convert is None else self.convert(values))


def deprecated(parser, old: str, new: str, dest: str, convert=None, **kwargs):
    """Accept ``old`` as a deprecated alias of the option ``new`` (same ``dest``), hidden from
    ``--help``; using it prints a warning naming the new spelling. ``convert`` maps the old
    spelling's value to the new one's (e.g. rad/s to Hz)."""
    parser.add_argument(old, dest=dest, action=_Deprecated, new=new, convert=convert, help=argparse.SUPPRESS,
                        default=argparse.SUPPRESS, **kwargs)


def rad_s_to_hz(w: float) -> float:
    """An angular frequency (rad/s) in Hz."""
    return w / (2 * math.pi)


def frequency_band(low: float = 1e-6, high: float = 1e12):
    """A type: ``FMIN,FMAX``, two finite frequencies (Hz) with ``low <= FMIN < FMAX <= high``."""
    def check(text) -> tuple:
        parts = str(text).split(",")
        if len(parts) != 2:
            raise argparse.ArgumentTypeError(f"expected FMIN,FMAX (two frequencies in Hz), got {str(text)!r}")
        lo, hi = (_float(v) for v in parts)
        if not low <= lo < hi <= high:
            raise argparse.ArgumentTypeError(f"expected {low:g} <= FMIN < FMAX <= {high:g} (Hz), got {str(text)!r}")
        return lo, hi
    return check
