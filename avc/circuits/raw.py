"""Reader of ngspice raw files, binary and ASCII, with several plots.

A raw file is a sequence of plots, each a header (``Title:``, ``Date:``,
``Plotname:``, ``Flags: real|complex``, ``No. Variables:``,
``No. Points:``, ``Variables:`` and one line per variable) followed by
``Binary:`` (little-endian doubles, point by point; two per value in a
complex plot) or ``Values:`` (text, ``re,im`` pairs in a complex plot).
The imaginary part ngspice stores with the frequency vector of an AC plot is
garbage: the real part is kept.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from avc.errors import DataFileError


@dataclass
class Plot:
    """One plot of a raw file: ``name`` (e.g. ``Transient Analysis``) and vectors."""
    name: str
    title: str
    complex: bool
    variables: list
    kinds: list
    data: dict = field(repr=False)

    def __getitem__(self, var):
        key = var.lower()
        if key not in self.data:
            raise KeyError(f"{var!r} not in plot {self.name!r}: {self.variables}")
        return self.data[key]

    @property
    def scale(self):
        """The first vector (time or frequency)."""
        return self.data[self.variables[0]]


def read_raw(path):
    """All plots of the raw file at ``path``.

    Returns
    -------
    list of Plot

    Raises
    ------
    DataFileError
        Missing, truncated or malformed file.
    """
    try:
        blob = Path(path).read_bytes()
    except OSError as exc:
        raise DataFileError(f"cannot read raw file ({exc})", file=path) from None
    plots, pos = [], 0
    while pos < len(blob):
        if not blob[pos:].strip():
            break
        plot, pos = _read_plot(blob, pos, path)
        plots.append(plot)
    if not plots:
        raise DataFileError("raw file holds no plot", file=path)
    return plots


def select_plot(plots, name):
    """The plot whose name starts with ``name`` (case-insensitive), e.g. ``"AC"``."""
    for plot in plots:
        if plot.name.lower().startswith(name.lower()):
            return plot
    raise DataFileError(f"no plot named {name!r}; plots: {[p.name for p in plots]}")


def _readline(blob, pos, path):
    end = blob.find(b"\n", pos)
    if end < 0:
        raise DataFileError("truncated raw-file header", file=path)
    return blob[pos:end].decode("latin-1"), end + 1


def _read_header(blob, pos, path):
    head, variables, kinds = {}, [], []
    while True:
        line, pos = _readline(blob, pos, path)
        key, _, value = line.partition(":")
        key = key.strip().lower()
        if key in ("binary", "values"):
            return head, variables, kinds, key, pos
        if key == "variables":
            for _ in range(int(head.get("no. variables", "0"))):
                line, pos = _readline(blob, pos, path)
                parts = line.split()
                variables.append(parts[1].lower())
                kinds.append(parts[2].lower() if len(parts) > 2 else "")
        elif key:
            head[key] = value.strip()


def _read_plot(blob, pos, path):
    head, variables, kinds, mode, pos = _read_header(blob, pos, path)
    try:
        nvar, npts = int(head["no. variables"]), int(head["no. points"])
    except (KeyError, ValueError):
        raise DataFileError("raw-file header lacks No. Variables / No. Points", file=path) from None
    cplx = "complex" in head.get("flags", "").lower()
    width = 2 if cplx else 1
    if mode == "binary":
        nbytes = 8 * width * nvar * npts
        if len(blob) - pos < nbytes:
            raise DataFileError("truncated binary raw data", file=path)
        values = np.frombuffer(blob, "<f8", count=width * nvar * npts, offset=pos)
        pos += nbytes
    else:
        values, pos = _read_ascii(blob, pos, nvar, npts, cplx, path)
    values = values.reshape(npts, nvar, width)
    data = {}
    for k, var in enumerate(variables):
        if not cplx or kinds[k] in ("frequency", "time"):
            # the scale's imaginary part is garbage (even inf): never combine it, 1j * inf = nan + inf j
            data[var] = values[:, k, 0].copy()
        else:
            col = np.empty(npts, complex)
            col.real, col.imag = values[:, k, 0], values[:, k, 1]
            data[var] = col
    plot = Plot(head.get("plotname", ""), head.get("title", ""), cplx, variables, kinds, data)
    return plot, pos


def _read_ascii(blob, pos, nvar, npts, cplx, path):
    """``npts`` points of ``nvar`` values (each point starts with its index)."""
    end = blob.find(b"\nTitle:", pos)
    end = len(blob) if end < 0 else end + 1
    width = 2 if cplx else 1
    per_point = 1 + width * nvar
    text = blob[pos:end].replace(b",", b" ").decode("latin-1")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        numbers = np.fromstring(text, dtype=float, sep=" ")
    if numbers.size != npts * per_point:
        raise DataFileError(f"ASCII raw data: expected {npts * per_point} numbers, read "
                            f"{numbers.size} (truncated or non-numeric)", file=path)
    return numbers.reshape(npts, per_point)[:, 1:].ravel(), end
