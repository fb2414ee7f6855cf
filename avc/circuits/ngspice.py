"""Run the ngspice command in batch mode and read its results.

``ngspice -b -n -r out.raw deck.cir`` is run in a fresh temporary folder
(``-n``: no ``.spiceinit``), on a deck without ``.control`` block.  The raw
file is binary unless ``ascii=True`` (environment variable
``SPICE_ASCIIRAWFILE=1``, which the Debian build honours).  Because
ngspice's exit status is 0 even for broken decks (a resistor without value
is set to 1 mOhm with a warning; a floating node only gives "singular
matrix" warnings), its log is scanned and any error or warning makes the
run fail with ngspice's own lines.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from avc.circuits.netlist import check_value
from avc.circuits.raw import read_raw, select_plot
from avc.circuits.spice import fmt, write_spice
from avc.errors import DataFileError, InvalidRequestError, NumericalError

#: log lines that make a run fail
_BAD = re.compile(r"\b(?:error|warning)\b\s*[:,!]|singular matrix|timestep too small|aborted"
                  r"|simulation interrupted|gmin stepping failed|can't find", re.IGNORECASE)


class SpiceError(NumericalError):
    """ngspice failed; ``log`` holds its output, ``messages`` the offending lines."""

    def __init__(self, messages, log=""):
        self.messages = list(messages)
        self.log = log
        super().__init__("ngspice failed: " + " | ".join(self.messages[:6]))


@dataclass(frozen=True)
class Tran:
    """Transient analysis ``.tran step stop 0 tmax`` (``tmax`` defaults to ``step``)."""
    step: float
    stop: float
    tmax: float | None = None

    def __post_init__(self):
        check_value(self.step, "tran step", positive=True)
        check_value(self.stop, "tran stop", positive=True)
        if self.tmax is not None:
            check_value(self.tmax, "tran tmax", positive=True)
        if self.step >= self.stop:
            raise InvalidRequestError("tran step must be smaller than stop", key="--tran")

    def spice(self):
        return f".tran {fmt(self.step)} {fmt(self.stop)} 0 {fmt(self.tmax or self.step)}"


@dataclass(frozen=True)
class AC:
    """AC analysis ``.ac dec points fstart fstop``."""
    fstart: float
    fstop: float
    points_per_decade: int = 100

    def __post_init__(self):
        check_value(self.fstart, "ac fstart", positive=True)
        check_value(self.fstop, "ac fstop", positive=True)
        if not (isinstance(self.points_per_decade, int) and self.points_per_decade > 0):
            raise InvalidRequestError("points per decade must be a positive integer")

    def spice(self):
        return f".ac dec {self.points_per_decade} {fmt(self.fstart)} {fmt(self.fstop)}"


@dataclass
class SpiceResult:
    """Plots of one ngspice run, with the deck and the log."""
    plots: list
    deck: str
    log: str

    def plot(self, name):
        """Plot by (start of) name: ``"Transient"``, ``"AC"``."""
        return select_plot(self.plots, name)

    def tran(self, node, step=None):
        """``(t, v)`` of ``v(node)``; on a uniform grid of ``step`` if given."""
        plot = self.plot("Transient")
        t, v = plot.scale, plot[f"v({node})"]
        if step is None:
            return t, v
        grid = np.arange(0.0, t[-1] + 0.5 * step, step)
        grid = grid[grid <= t[-1]]
        return grid, np.interp(grid, t, v)

    def ac(self, node):
        """``(f_hz, complex v(node))``."""
        plot = self.plot("AC")
        return plot.scale, plot[f"v({node})"]


def ngspice_command():
    """Path of the ``ngspice`` executable, or a clear error."""
    exe = shutil.which("ngspice")
    if exe is None:
        raise InvalidRequestError("ngspice not found on PATH (Debian package 'ngspice')")
    return exe


def log_problems(log):
    """The lines of an ngspice log that report errors or warnings."""
    seen, out = set(), []
    for line in log.splitlines():
        line = line.strip()
        if line and _BAD.search(line) and line not in seen:
            seen.add(line)
            out.append(line)
    return out


def run_text(deck, ascii=False, timeout=600.0):
    """Run an already checked deck text; return a :class:`SpiceResult`.

    Parameters
    ----------
    deck : str
        SPICE text, without ``.control`` block (see :mod:`avc.circuits.decks`).
    ascii : bool
        Ask for an ASCII raw file instead of a binary one.
    timeout : float
        Seconds before ngspice is stopped.

    Raises
    ------
    SpiceError
        ngspice reported an error or a warning, wrote no results, or timed out.
    """
    env = dict(os.environ)
    env.pop("SPICE_ASCIIRAWFILE", None)
    if ascii:
        env["SPICE_ASCIIRAWFILE"] = "1"
    with tempfile.TemporaryDirectory(prefix="avc_spice_") as tmp:
        Path(tmp, "deck.cir").write_text(deck, encoding="utf-8")
        try:
            proc = subprocess.run([ngspice_command(), "-b", "-n", "-r", "out.raw", "deck.cir"],
                                  cwd=tmp, env=env, capture_output=True, text=True,
                                  timeout=timeout, stdin=subprocess.DEVNULL)
        except subprocess.TimeoutExpired:
            raise SpiceError([f"no result after {timeout:g} s"]) from None
        log = proc.stdout + proc.stderr
        problems = log_problems(log)
        raw = Path(tmp, "out.raw")
        if problems or proc.returncode != 0 or not raw.exists():
            raise SpiceError(problems or [f"exit status {proc.returncode}, no raw file"], log)
        try:
            plots = read_raw(raw)
        except DataFileError as exc:
            raise SpiceError([str(exc)], log) from None
    return SpiceResult(plots, deck, log)


def simulate(netlist, analyses, ascii=False, timeout=600.0):
    """Write ``netlist`` with ``analyses`` (pure writer) and run it in ngspice."""
    return run_text(write_spice(netlist, analyses), ascii=ascii, timeout=timeout)
