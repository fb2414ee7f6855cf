"""SISO transfer functions as JSON: ``{"num": [...], "den": [...], "inputs": [...], "outputs": [...], ...}``.

Coefficients are listed highest power of ``s`` first (as
:func:`control.tf` takes them).  ``inputs`` and ``outputs`` are the signal names
(python-control's ``input_labels`` and ``output_labels``, e.g. ``["actuator"]`` and
``["sensor"]``), ``name`` the system's name unless python-control gave it a generic
one; :func:`read_tf_json` restores them, and reads files written without them (the
generic names then).  Extra keys (poles, modes, fit metrics from ``avc fit``) are
kept beside them and ignored by :func:`read_tf_json`.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np

from avc.errors import DataFileError, InvalidRequestError, excerpt
from avc.io.files import atomic_write

#: largest coefficient magnitude relative to the leading denominator coefficient
MAX_COEFFICIENT = 1e150
#: most coefficients of one polynomial (a degree above a few hundred is not a fitted model)
MAX_TERMS = 1000


def tf_coefficients(tf):
    """Return ``(num, den)`` of a SISO transfer function as float lists, highest power first."""
    if tf.ninputs != 1 or tf.noutputs != 1:
        raise InvalidRequestError(
            f"a JSON transfer function is SISO; got {tf.noutputs} outputs x {tf.ninputs} inputs")
    num = np.atleast_1d(np.asarray(tf.num[0][0], float))
    den = np.atleast_1d(np.asarray(tf.den[0][0], float))
    return [float(c) for c in num], [float(c) for c in den]


def write_tf_json(path, tf, **extra):
    """Write ``tf`` and any JSON-serialisable ``extra`` keys to ``path`` (atomically).

    Parameters
    ----------
    path : str or Path
        Output file.
    tf : control.TransferFunction
        SISO transfer function with real coefficients.
    **extra
        Further top-level keys (e.g. ``poles``, ``modes``, ``fit_percent``).
    """
    num, den = tf_coefficients(tf)
    taken = [k for k in ("num", "den", "inputs", "outputs", "name") if k in extra]
    if taken:
        raise InvalidRequestError(f"extra keys may not be named {', '.join(map(repr, taken))}")
    doc = {"num": num, "den": den, **signal_names(tf), **extra}
    return atomic_write(path, json.dumps(doc, indent=2) + "\n")


def signal_names(tf) -> dict:
    """``{"inputs": [...], "outputs": [...]}`` of a python-control system, and its ``name`` unless
    python-control made it up (:func:`generic_name`)."""
    names = {"inputs": list(tf.input_labels), "outputs": list(tf.output_labels)}
    if not generic_name(tf.name):
        names["name"] = tf.name
    return names


def generic_name(name) -> bool:
    """Whether ``name`` names no system: empty, not a string, or python-control's ``sys[k]``."""
    return not isinstance(name, str) or not name or re.fullmatch(r"sys\[\d*\]", name) is not None


def read_tf_json(path):
    """Read a transfer function written by :func:`write_tf_json` (or ``avc fit -o``), its signal
    names and name restored (python-control's generic ones for a file without them).

    Raises
    ------
    DataFileError
        Missing file, invalid JSON, missing ``num``/``den``, non-numeric or
        non-finite coefficient, zero leading denominator coefficient, names that
        are not one non-empty string per signal.
    """
    import control

    from avc.io.files import read_text
    path = Path(path)
    text = read_text(path, "transfer-function file")
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise DataFileError(f"invalid JSON ({exc.msg})", file=path, line=exc.lineno) from None
    except (RecursionError, ValueError) as exc:      # nested too deeply, an integer of 5000 digits
        raise DataFileError(f"invalid JSON ({excerpt(exc, 60)})", file=path) from None
    if not isinstance(doc, dict):
        raise DataFileError("expected a JSON object with keys 'num' and 'den'", file=path)
    num = _coefficients(doc, "num", path)
    den = _coefficients(doc, "den", path)
    if den[0] == 0.0:
        raise DataFileError("leading denominator coefficient is zero", file=path, key="den")
    _check_scale(num, den, path)
    return control.tf(num, den, **_names(doc, path))


def _names(doc, path) -> dict:
    """The ``inputs``, ``outputs`` and ``name`` keys of ``doc`` as :func:`control.tf` takes them."""
    out = {}
    for key in ("inputs", "outputs"):
        if key not in doc:
            continue
        value = doc[key]
        if not (isinstance(value, list) and len(value) == 1 and isinstance(value[0], str) and value[0]):
            raise DataFileError(f"expected a list of one signal name (a SISO transfer function), got "
                                f"{excerpt(json.dumps(value), 60)}", file=path, key=key)
        out[key] = value
    if "name" in doc:
        if not (isinstance(doc["name"], str) and doc["name"]):
            raise DataFileError(f"expected the system's name (a string), got {excerpt(json.dumps(doc['name']), 60)}",
                                file=path, key="name")
        out["name"] = doc["name"]
    return out


def _check_scale(num, den, path):
    """Coefficients that python-control can evaluate without overflow: the ratios to the leading
    denominator coefficient stay within ``MAX_COEFFICIENT`` and the poles and zeros are finite."""
    ratios = np.abs(np.concatenate([num, den])) / abs(den[0])
    if not np.all(np.isfinite(ratios)) or ratios.max() > MAX_COEFFICIENT:
        raise DataFileError(f"coefficients relative to den[0] reach {ratios.max():.3g}, above "
                            f"{MAX_COEFFICIENT:g}: rescale the model (frequencies in rad/s, SI units)",
                            file=path, key="num" if np.abs(num).max() >= np.abs(den).max() else "den")
    for key, c in (("den", den), ("num", num)):
        c = np.trim_zeros(np.asarray(c, float), "f")
        if c.size > 1:
            if not np.all(np.isfinite(np.roots(c / np.abs(c).max()))):
                raise DataFileError("the roots of these coefficients cannot be computed reliably",
                                    file=path, key=key)


def _coefficients(doc, key, path):
    if key not in doc:
        raise DataFileError("missing key; expected a list of coefficients, highest power first",
                            file=path, key=key)
    value = doc[key]
    if not isinstance(value, list) or not value:
        raise DataFileError(f"expected a non-empty list of numbers, got {type(value).__name__}",
                            file=path, key=key)
    if len(value) > MAX_TERMS:
        raise DataFileError(f"{len(value)} coefficients: at most {MAX_TERMS}", file=path, key=key)
    out = []
    for i, c in enumerate(value):
        try:
            x = float(c) if isinstance(c, (int, float)) and not isinstance(c, bool) else math.nan
        except OverflowError:
            x = math.inf
        if not math.isfinite(x):
            raise DataFileError(f"coefficient {i} is {excerpt(repr(c))}; expected a finite number",
                                file=path, key=f"{key}[{i}]")
        out.append(x)
    return out
