"""FRF files: CSV (``freq_hz,re,im``) and universal file dataset 58.

Both formats read into a SISO :class:`control.FrequencyResponseData` whose
frequencies are in rad/s (as python-control stores them) and are written
back from one.

CSV layout::

    # any comment line starts with '#'
    freq_hz,re,im
    45.0,1.2e-3,-3.4e-5
    ...

Frequencies must be finite, positive or zero, strictly increasing and at most
``MAX_FREQUENCY_HZ``; response values finite with magnitudes within ``RESPONSE_RANGE``
(a response of 1e300 is a unit mistake that would overflow every later step).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from avc.errors import DataFileError, InvalidRequestError, excerpt
from avc.io.files import atomic_path, atomic_write

CSV_HEADER = ("freq_hz", "re", "im")
_UFF_SUFFIXES = (".uff", ".unv")
#: largest frequency (Hz) and the range of non-zero response magnitudes an FRF file may hold
MAX_FREQUENCY_HZ = 1e12
RESPONSE_RANGE = (1e-60, 1e60)


def read_frf(path):
    """Read an FRF file (CSV or UFF dataset 58) into a FrequencyResponseData.

    Parameters
    ----------
    path : str or Path
        ``*.csv`` (header ``freq_hz,re,im``) or ``*.uff`` / ``*.unv``.

    Returns
    -------
    control.FrequencyResponseData
        SISO response; ``omega`` in rad/s.

    Raises
    ------
    DataFileError
        Missing or unreadable file, non-numeric entry, wrong column count,
        NaN or infinite value, duplicate or decreasing frequency.  The
        message names the file and, for CSV, the line.
    """
    from avc.io.files import check_regular
    uff = Path(str(path)).suffix.lower() in _UFF_SUFFIXES
    path = check_regular(path, "FRF file", limit="file_bytes" if uff else "text_bytes")
    if uff:
        freq_hz, resp = _read_uff58(path)
    else:
        freq_hz, resp = _read_csv(path)
    _check_magnitudes(resp, path)
    return _to_frd(freq_hz, resp)


def _check_magnitudes(resp, path):
    mag = np.abs(np.asarray(resp))
    low, high = RESPONSE_RANGE
    bad = np.flatnonzero((mag > high) | ((mag < low) & (mag > 0)))
    if bad.size:
        raise DataFileError(f"response magnitude {mag[bad[0]]:.3g} at point {bad[0] + 1} is outside "
                            f"{low:g} to {high:g}: check the units", file=path)


def write_frf(path, frd):
    """Write a SISO FrequencyResponseData to ``path``; format by extension.

    ``.uff`` / ``.unv`` write dataset 58 (complex double, uneven abscissa),
    anything else writes the CSV layout of :func:`read_frf`.  The file is
    written atomically.
    """
    path = Path(path)
    freq_hz, resp = frd_arrays(frd)
    if path.suffix.lower() in _UFF_SUFFIXES:
        _write_uff58(path, freq_hz, resp)
    else:
        lines = [",".join(CSV_HEADER)]
        lines += [f"{f:.17g},{h.real:.17g},{h.imag:.17g}" for f, h in zip(freq_hz, resp)]
        atomic_write(path, "\n".join(lines) + "\n")
    return path


def frd_arrays(frd):
    """Return ``(freq_hz, response)`` of a SISO FrequencyResponseData."""
    data = np.asarray(frd.frdata if hasattr(frd, "frdata") else frd.fresp)
    if data.shape[0] != 1 or data.shape[1] != 1:
        raise InvalidRequestError(
            f"FRF files hold one response; got {data.shape[0]} outputs x {data.shape[1]} inputs")
    return np.asarray(frd.omega, float) / (2 * math.pi), data[0, 0].astype(complex)


def _to_frd(freq_hz, resp):
    import control
    return control.FrequencyResponseData(resp, 2 * math.pi * np.asarray(freq_hz, float))


def _read_csv(path):
    from avc.io import limits
    from avc.io.files import read_text
    text = read_text(path, "FRF file")
    limits.check("frf_points", text.count("\n"), "the FRF file's lines", file=path)
    rows, header_seen = [], False
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        cells = [c.strip() for c in line.split(",")]
        if not header_seen:
            if tuple(c.lower() for c in cells) != CSV_HEADER:
                raise DataFileError(f"expected header 'freq_hz,re,im', got {excerpt(line)}",
                                    file=path, line=lineno)
            header_seen = True
            continue
        rows.append((lineno, _parse_row(cells, path, lineno)))
    if not header_seen:
        raise DataFileError("empty FRF file: expected header 'freq_hz,re,im'", file=path)
    if not rows:
        raise DataFileError("FRF file has a header but no data rows", file=path)
    _check_frequencies([f for _, (f, _h) in rows], path, [n for n, _ in rows])
    freq = np.array([f for _, (f, _h) in rows])
    resp = np.array([h for _, (_f, h) in rows])
    return freq, resp


def _parse_row(cells, path, lineno):
    if len(cells) != 3:
        raise DataFileError(f"expected 3 columns (freq_hz, re, im), got {len(cells)}",
                            file=path, line=lineno)
    values = []
    for name, cell in zip(CSV_HEADER, cells):
        try:
            value = float(cell)
        except ValueError:
            raise DataFileError(f"non-numeric {name} entry {excerpt(cell)}",
                                file=path, line=lineno) from None
        if not math.isfinite(value):
            raise DataFileError(f"{name} is {excerpt(cell)}; expected a finite number",
                                file=path, line=lineno)
        values.append(value)
    return values[0], complex(values[1], values[2])


def _check_frequencies(freq, path, lines=None):
    """Finite, non-negative, strictly increasing; errors name the line (or index)."""
    for i, f in enumerate(freq):
        where = {"line": lines[i]} if lines else {"key": f"point {i + 1}"}
        if not math.isfinite(f) or f < 0 or f > MAX_FREQUENCY_HZ:
            raise DataFileError(f"frequency {f!r} Hz is not a finite non-negative number up to "
                                f"{MAX_FREQUENCY_HZ:g} Hz", file=path, **where)
        if i and f == freq[i - 1]:
            raise DataFileError(f"duplicate frequency {f!r} Hz", file=path, **where)
        if i and f < freq[i - 1]:
            raise DataFileError(f"frequency {f!r} Hz is below the previous {freq[i - 1]!r} Hz; "
                                "frequencies must increase", file=path, **where)


def read_frequencies(path) -> np.ndarray:
    """Frequencies (Hz) to evaluate a model at, from a file (``avc frf --freqs FILE``).

    A text file of one frequency per line, or a CSV whose first column is the frequency in Hz and
    whose other columns are ignored - a measured FRF file of :func:`read_frf` (``freq_hz,re,im``)
    is one.  Blank lines and lines starting with ``#`` are skipped; a first row whose first cell is
    not a number is a header.  UFF files (``.uff``, ``.unv``) give the frequencies of their
    dataset 58.  The frequencies obey the rules of FRF files: finite, 0 to ``MAX_FREQUENCY_HZ``,
    strictly increasing in the file's order (they are not sorted: the response's rows are the
    file's), at most the ``frf_points`` limit (``docs/limits.md``).

    Raises
    ------
    DataFileError
        Naming the file and the line: a first cell that is not a number (after the header), a
        frequency that breaks the rules above, or no frequency at all.
    """
    from avc.io import limits
    from avc.io.files import check_regular, read_text
    if Path(str(path)).suffix.lower() in _UFF_SUFFIXES:
        path = check_regular(path, "frequency file", limit="file_bytes")
        return _read_uff58(path)[0]
    text = read_text(path, "frequency file")
    limits.check("frf_points", text.count("\n"), "the frequency file's lines", file=path)
    freq, lines = [], []
    header_allowed = True
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        cell = line.split(",")[0].strip()
        try:
            value = float(cell)
        except ValueError:
            if header_allowed:
                header_allowed = False
                continue
            raise DataFileError(f"expected a frequency in Hz (a number) in the first column, got "
                                f"{excerpt(cell)}", file=path, line=lineno) from None
        header_allowed = False
        freq.append(value)
        lines.append(lineno)
    if not freq:
        raise DataFileError("no frequencies: expected one frequency (Hz) per line, or a CSV whose "
                            "first column is the frequency", file=path)
    _check_frequencies(freq, path, lines)
    return np.array(freq)


def check_frequency_list(values, key: str) -> np.ndarray:
    """Frequencies (Hz) given as numbers (``avc frf --freqs 45,100``, ``api.frf(freqs_hz=...)``),
    checked by the rules of :func:`read_frequencies`; errors name ``key`` and the position."""
    from avc.io import limits
    try:
        freq = np.asarray(values, float)
    except (TypeError, ValueError):
        raise InvalidRequestError(f"expected frequencies in Hz (numbers), got "
                                  f"{excerpt(repr(values))}", key=key) from None
    if freq.ndim != 1 or freq.size == 0:
        raise InvalidRequestError(f"expected a non-empty list of frequencies (Hz), got shape "
                                  f"{freq.shape}", key=key)
    limits.check("frf_points", freq.size, "the frequency list", key=key)
    try:
        _check_frequencies(freq.tolist(), None)
    except DataFileError as exc:
        raise InvalidRequestError(exc.message, key=f"{key} ({exc.key})") from None
    return freq


def _read_uff58(path):
    import pyuff
    try:
        sets = pyuff.UFF(str(path)).read_sets()
    except Exception as exc:  # pyuff raises bare Exceptions on malformed files
        raise DataFileError(f"cannot read universal file ({excerpt(exc, 80)})", file=path) from None
    sets = [sets] if isinstance(sets, dict) else list(sets)
    frfs = [s for s in sets if s.get("type") == 58]
    if not frfs:
        raise DataFileError("no dataset 58 (function at nodal DOF) in universal file", file=path)
    dset = frfs[0]
    try:
        freq = np.asarray(dset["x"], float).ravel()
        resp = np.asarray(dset["data"]).astype(complex).ravel()
    except (KeyError, TypeError, ValueError):
        raise DataFileError("dataset 58 without numeric abscissa and data", file=path) from None
    if freq.size == 0 or freq.size != resp.size:
        raise DataFileError(f"dataset 58 has {freq.size} frequencies for {resp.size} values",
                            file=path)
    bad = np.flatnonzero(~np.isfinite(resp))
    if bad.size:
        raise DataFileError("NaN or infinite response value", file=path,
                            key=f"dataset 58 point {bad[0] + 1}")
    _check_frequencies(list(freq), path)
    return freq, resp


def _write_uff58(path, freq_hz, resp):
    import pyuff
    dset = pyuff.prepare_58(
        func_type=4, rsp_node=1, rsp_dir=1, ref_node=1, ref_dir=1, ord_data_type=6,
        abscissa_spacing=0, abscissa_spec_data_type=18, ordinate_spec_data_type=0,
        orddenom_spec_data_type=0, z_axis_spec_data_type=0, data=np.asarray(resp, complex),
        x=np.asarray(freq_hz, float), binary=1, id1="avc FRF", rsp_ent_name="avc",
        ref_ent_name="avc")
    with atomic_path(path) as tmp:
        tmp.unlink()
        pyuff.UFF(str(tmp)).write_sets([dset], mode="add")
