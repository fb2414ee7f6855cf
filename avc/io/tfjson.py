"""SISO transfer functions as JSON: ``{"num": [...], "den": [...], ...}``.

Coefficients are listed highest power of ``s`` first (as
:func:`control.tf` takes them).  Extra keys (poles, modes, fit metrics from
``avc fit``) are kept beside ``num`` and ``den`` and ignored by
:func:`read_tf_json`.
"""

from __future__ import annotations

import json
import math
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
    if "num" in extra or "den" in extra:
        raise InvalidRequestError("extra keys may not be named 'num' or 'den'")
    doc = {"num": num, "den": den, **extra}
    return atomic_write(path, json.dumps(doc, indent=2) + "\n")


def read_tf_json(path):
    """Read a transfer function written by :func:`write_tf_json` (or ``avc fit -o``).

    Raises
    ------
    DataFileError
        Missing file, invalid JSON, missing ``num``/``den``, non-numeric or
        non-finite coefficient, zero leading denominator coefficient.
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
    return control.tf(num, den)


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
