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
        return f"{prefix}: {self.message}" if prefix else self.message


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
