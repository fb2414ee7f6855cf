"""The single error hierarchy of avc.

Two families:

* :class:`UserError` -- the user asked for something that cannot be done as
  asked: a bad model file, a bad data file, an impossible request.  The
  message names the file, the key or line, and what was expected.  The CLI
  prints it on one line and exits with status 2.
* :class:`NumericalError` -- the numbers went wrong: a singular matrix, an
  unstable fit, a solver that did not converge.  Never silently returned as
  numbers.  The CLI prints it on one line and exits with status 3.
"""

from __future__ import annotations

import re

#: characters that would break a one-line message or drive a terminal (control, line separators)
_UNPRINTABLE = re.compile(r"[\x00-\x1f\x7f-\x9f\u2028\u2029\u202a-\u202e\u2066-\u2069]")


def one_line(text) -> str:
    """``text`` with every control character escaped (``\\n``, ``\\x1b``): one printable line.

    >>> one_line("a\\nb\\x1b[31m")
    'a\\\\nb\\\\x1b[31m'
    """
    def esc(m):
        c = m.group(0)
        named = {"\n": "\\n", "\r": "\\r", "\t": "\\t"}.get(c)
        return named or (f"\\x{ord(c):02x}" if ord(c) < 0x100 else f"\\u{ord(c):04x}")
    return _UNPRINTABLE.sub(esc, str(text))


def excerpt(text, limit: int = 40) -> str:
    """A short quotation of untrusted text (file content, a value) for an error message.

    At most ``limit`` characters, quoted, control characters escaped, ``...`` when cut, so that
    a message never echoes more than a few words of a file that may not be the user's.

    >>> excerpt("root:x:0:0:root:/root:/bin/bash", 12)
    "'root:x:0:0:r...'"
    """
    text = str(text)
    cut = text[:limit]
    return "'" + one_line(cut).replace("'", "\\'") + ("...'" if len(text) > limit else "'")


class AvcError(Exception):
    """Base class of every error raised on purpose by avc."""


class UserError(AvcError, ValueError):
    """Bad input from the user.

    Parameters
    ----------
    message : str
        What is wrong and what was expected.
    file : str, optional
        The file the problem is in.
    key : str, optional
        The dotted key (``section.expansion``) or field the problem is at.
    line : int, optional
        The line number (1-based) in ``file``.
    """

    def __init__(self, message: str, *, file=None, key=None, line=None):
        self.message = message
        self.file = None if file is None else str(file)
        self.key = key
        self.line = line
        super().__init__(self.__str__())

    def __str__(self) -> str:
        where = []
        if self.file:
            where.append(self.file + (f":{self.line}" if self.line is not None else ""))
        elif self.line is not None:
            where.append(f"line {self.line}")
        if self.key:
            where.append(str(self.key))
        prefix = ": ".join(where)
        return one_line(f"{prefix}: {self.message}" if prefix else self.message)


class ModelFileError(UserError):
    """A model file (TOML) is missing, unreadable or invalid."""


class DataFileError(UserError):
    """A data file (FRF, matrices, records, manifest) is invalid."""


class InvalidRequestError(UserError):
    """A request that cannot be satisfied as stated (bad option, bad argument)."""


class NumericalError(AvcError, ArithmeticError):
    """A numerical failure: reported as such, never returned as numbers."""


class SingularMatrixError(NumericalError):
    """A matrix that had to be factorised is singular (or numerically so)."""


class ConvergenceError(NumericalError):
    """An iterative solver or optimiser did not converge."""


class UnstableError(NumericalError):
    """A result that must be stable (fit, closed loop, integrator) is not."""
