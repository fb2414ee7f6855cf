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

from avc.errors import DataFileError, InvalidRequestError
from avc.io.files import atomic_write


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
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DataFileError("transfer-function file not found", file=path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DataFileError(f"cannot read transfer-function file ({exc})", file=path) from None
    except json.JSONDecodeError as exc:
        raise DataFileError(f"invalid JSON ({exc.msg})", file=path, line=exc.lineno) from None
    if not isinstance(doc, dict):
        raise DataFileError("expected a JSON object with keys 'num' and 'den'", file=path)
    num = _coefficients(doc, "num", path)
    den = _coefficients(doc, "den", path)
    if den[0] == 0.0:
        raise DataFileError("leading denominator coefficient is zero", file=path, key="den")
    return control.tf(num, den)


def _coefficients(doc, key, path):
    if key not in doc:
        raise DataFileError("missing key; expected a list of coefficients, highest power first",
                            file=path, key=key)
    value = doc[key]
    if not isinstance(value, list) or not value:
        raise DataFileError(f"expected a non-empty list of numbers, got {type(value).__name__}",
                            file=path, key=key)
    for i, c in enumerate(value):
        if isinstance(c, bool) or not isinstance(c, (int, float)) or not math.isfinite(c):
            raise DataFileError(f"coefficient {i} is {c!r}; expected a finite number",
                                file=path, key=f"{key}[{i}]")
    return [float(c) for c in value]
