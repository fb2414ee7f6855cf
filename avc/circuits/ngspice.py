"""Run the ngspice command in batch mode and read its results.

Every deck goes through :func:`avc.circuits.decks.checked_deck` first (an allow-list of cards,
its includes written inline), then ``ngspice -b -n -r out.raw deck.cir`` runs in a fresh
temporary folder that is also its home, with a minimal environment: ``-n`` skips the local and
the user's ``.spiceinit``, and ``SPICE_SCRIPTS`` names an empty folder, so no ``spinit`` is read
either (ngspice 39 has no switch for that; it then prints one note, which is expected).  The run
has a timeout (``spice_seconds``) and a cap on the bytes it may write (``spice_output_bytes``,
as the process's file-size limit), both from :mod:`avc.io.limits`.  The raw file is binary
unless ``ascii=True`` (``SPICE_ASCIIRAWFILE=1``, which the Debian build honours).  Because
ngspice's exit status is 0 even for broken decks (a resistor without value is set to 1 mOhm with
a warning; a floating node only gives "singular matrix" warnings), its log is scanned and any
error or warning makes the run fail with ngspice's own lines.
"""

from __future__ import annotations

import os
import re
import resource
import shutil
import signal
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from avc.circuits.netlist import check_value
from avc.circuits.raw import read_raw, select_plot
from avc.circuits.spice import fmt, write_spice
from avc.errors import DataFileError, InvalidRequestError, NumericalError
from avc.io import limits

#: log lines that make a run fail
_BAD = re.compile(r"\b(?:error|warning)\b\s*[:,!]|singular matrix|timestep too small|aborted"
                  r"|simulation interrupted|gmin stepping failed|can't find", re.IGNORECASE)
#: the note ngspice prints because no spinit is read (on purpose)
_NO_SPINIT = "Note: can't find the initialization file spinit."


class SpiceError(NumericalError):
    """ngspice failed; ``log`` holds its output, ``messages`` the offending lines."""

    def __init__(self, messages, log=""):
        self.messages = list(messages)
        self.log = log
        super().__init__("ngspice failed: " + " | ".join(m if len(m) <= 120 else m[:117] + "..."
                                                       for m in self.messages[:6]))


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
        if line and line != _NO_SPINIT and _BAD.search(line) and line not in seen:
            seen.add(line)
            out.append(line)
    return out


def run_text(deck, ascii=False, timeout=None):
    """Check a deck (:func:`~avc.circuits.decks.checked_deck`) and run it; a :class:`SpiceResult`.

    Parameters
    ----------
    deck : str
        SPICE text; includes must be absolute paths (they are checked and written inline).
    ascii : bool
        Ask for an ASCII raw file instead of a binary one.
    timeout : float, optional
        Seconds before ngspice is stopped (default: the ``spice_seconds`` limit).

    Raises
    ------
    InvalidRequestError
        The deck holds a card that is not allowed, or asks for too many points.
    SpiceError
        ngspice reported an error or a warning, wrote no results, or timed out.
    """
    from avc.circuits.decks import checked_deck
    text = checked_deck(deck)
    timeout = limits.limit("spice_seconds") if timeout is None else timeout
    cap = int(limits.limit("spice_output_bytes"))
    exe = ngspice_command()
    with tempfile.TemporaryDirectory(prefix="avc_spice_") as tmp:
        scripts = Path(tmp, "no_scripts")
        scripts.mkdir()
        env = {"PATH": "/usr/bin:/bin", "HOME": tmp, "TMPDIR": tmp, "LC_ALL": "C", "LANG": "C",
               "SPICE_SCRIPTS": str(scripts)}
        if ascii:
            env["SPICE_ASCIIRAWFILE"] = "1"
        Path(tmp, "deck.cir").write_bytes(text.encode("latin-1"))
        log_path = Path(tmp, "log.txt")
        with open(log_path, "wb") as log_file:
            proc = subprocess.Popen([exe, "-b", "-n", "-r", "out.raw", "deck.cir"], cwd=tmp, env=env,
                                    stdin=subprocess.DEVNULL, stdout=log_file, stderr=subprocess.STDOUT,
                                    start_new_session=True, preexec_fn=_child_limits(cap, timeout))
            try:
                code = proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                _kill(proc)
                raise SpiceError([f"no result after {timeout:g} s (limit AVC_SPICE_TIMEOUT_S)"]) from None
        raw = Path(tmp, "out.raw")
        sizes = [p.stat().st_size for p in (raw, log_path) if p.exists()]
        if code == -signal.SIGXFSZ or max(sizes) >= cap:
            raise limits.ResourceLimitError(f"ngspice wrote {cap:,} bytes, the limit "
                                            "(AVC_MAX_SPICE_OUTPUT_BYTES), and was stopped")
        with open(log_path, "rb") as fh:
            log = fh.read(1 << 20).decode("latin-1")
        problems = log_problems(log)
        if problems or code != 0 or not raw.exists():
            raise SpiceError(problems or [f"exit status {code}, no raw file"], log)
        try:
            plots = read_raw(raw)
        except DataFileError as exc:
            raise SpiceError([str(exc)], log) from None
    return SpiceResult(plots, deck, log)


def _child_limits(file_bytes, seconds):
    """Limits of the ngspice process: bytes it may write, CPU seconds (a second net for the timeout)."""
    cpu = int(seconds) + 10

    def apply():
        resource.setrlimit(resource.RLIMIT_FSIZE, (file_bytes, file_bytes))
        resource.setrlimit(resource.RLIMIT_CPU, (cpu, cpu))
    return apply


def _kill(proc):
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait()


def simulate(netlist, analyses, ascii=False, timeout=None):
    """Write ``netlist`` with ``analyses`` (pure writer) and run it in ngspice."""
    return run_text(write_spice(netlist, analyses), ascii=ascii, timeout=timeout)
