"""Resource limits: every request is sized before anything is allocated or run.

Each limit has a documented default (``docs/limits.md``) and an environment variable that
raises (or lowers) it, e.g. ``AVC_MAX_DOFS=2000000 avc modal big.toml``.  A request above a
limit is refused with a :class:`ResourceLimitError` (a user error, exit status 2) that names
the estimate, the limit and the variable, before any work starts.

References
----------
``docs/limits.md`` (the table of limits and what each one bounds).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

from avc.errors import InvalidRequestError


class ResourceLimitError(InvalidRequestError):
    """A request whose estimated size (DOFs, entries, points, steps, bytes) is above a limit."""


@dataclass(frozen=True)
class Limit:
    """One limit: its environment variable, default and what it bounds."""

    variable: str
    default: float
    noun: str
    what: str


#: Every limit, by name.  The defaults keep a request within a few GB of memory and an hour
#: or so of work on a small machine; the models in ``models/`` are far below all of them.
LIMITS = {
    "dofs": Limit("AVC_MAX_DOFS", 500_000, "DOFs",
                  "degrees of freedom of a model (estimated from the model file before meshing)"),
    "entries": Limit("AVC_MAX_MATRIX_ENTRIES", 50_000_000, "matrix entries",
                     "values held while assembling K and M: element blocks and section integrals "
                     "(12 to 35 bytes each at the peak, measured)"),
    "cells": Limit("AVC_MAX_SECTION_CELLS", 100_000, "section elements",
                   "section elements of a model"),
    "modes": Limit("AVC_MAX_MODES", 2_000, "modes", "modes of one modal analysis or reduction"),
    "frf_points": Limit("AVC_MAX_FRF_POINTS", 100_000, "frequencies",
                        "frequencies of one frequency response"),
    "steps": Limit("AVC_MAX_STEPS", 1_000_000, "time steps", "time steps of one simulation"),
    "spice_points": Limit("AVC_MAX_SPICE_POINTS", 1_000_000, "points",
                          "points of one ngspice analysis (estimated from its .tran, .ac or .dc card)"),
    "spice_seconds": Limit("AVC_SPICE_TIMEOUT_S", 600, "seconds", "seconds one ngspice run may take"),
    "spice_output_bytes": Limit("AVC_MAX_SPICE_OUTPUT_BYTES", 512 * 2**20, "bytes",
                                "bytes one ngspice run may write (raw file and log)"),
    "file_bytes": Limit("AVC_MAX_FILE_BYTES", 256 * 2**20, "bytes",
                        "bytes of one numeric data file read (matrices, .npz, UFF)"),
    "text_bytes": Limit("AVC_MAX_TEXT_BYTES", 16 * 2**20, "bytes",
                        "bytes of one text file parsed whole (model, manifest, fit JSON, FRF CSV, deck "
                        "with its includes)"),
    "regions": Limit("AVC_MAX_REGIONS", 2_000, "regions", "section regions and layers of a model"),
    "items": Limit("AVC_MAX_ITEMS", 10_000, "entries",
                   "boundary conditions, loads, masses, electrodes and probes of a model"),
    "samples": Limit("AVC_MAX_SAMPLES", 100_000, "samples", "Monte Carlo samples of one run"),
}


def limit(name: str) -> float:
    """The value of limit ``name``: its environment variable if set, else the default.

    Raises
    ------
    InvalidRequestError
        The environment variable is set but is not a positive number.
    """
    spec = LIMITS[name]
    text = os.environ.get(spec.variable)
    if text is None or not text.strip():
        return spec.default
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise InvalidRequestError(f"expected a positive number, got {text!r}", key=spec.variable)
    return value


def check(name: str, needed, what: str, **where) -> None:
    """Refuse a request of size ``needed`` above limit ``name``.

    Parameters
    ----------
    name : str
        A key of :data:`LIMITS`.
    needed : float
        The estimated size (DOFs, entries, points, steps, bytes, seconds).
    what : str
        What was estimated, for the message (e.g. ``"the model"``).
    **where
        ``file``, ``key`` or ``line`` for the error (the value that asked for it).

    Raises
    ------
    ResourceLimitError
        ``needed`` is above the limit (or is not a finite number).
    """
    cap = limit(name)
    spec = LIMITS[name]
    if math.isfinite(needed) and needed <= cap:
        return
    amount = "an unbounded number" if not math.isfinite(needed) else _fmt(needed)
    raise ResourceLimitError(
        f"{what} needs {amount} {spec.noun}, above the limit of {_fmt(cap)} "
        f"({spec.variable}; raise it if the machine has the memory and time)", **where)


def _fmt(x: float) -> str:
    return f"{x:,.0f}" if abs(x) < 1e15 else f"{x:.3g}"


def markdown_table() -> str:
    """The limits as a Markdown table (``docs/limits.md``; a test keeps the page current)."""
    rows = ["| limit | environment variable | default |", "|---|---|---|"]
    for spec in LIMITS.values():
        rows.append(f"| {spec.what} | `{spec.variable}` | {_fmt(spec.default)} |")
    return "\n".join(rows)
