"""Time-domain quality metrics of transient records (thesis Table 22).

References
----------
.. [1] Thesis, Section 3.6.2.2 and Table 22: settling time with an absolute
   band (70 mV on the sensor voltage, 0.3 um on the filtered tip
   displacement) and mean squared deviation from equilibrium.
"""

from __future__ import annotations

import numpy as np

from avc.errors import InvalidRequestError


def _arrays(t, x):
    t = np.asarray(t, float)
    x = np.asarray(x, float)
    if t.shape != x.shape or t.ndim != 1 or t.size < 2:
        raise InvalidRequestError("t and x must be equal-length 1-D arrays (>= 2 samples)")
    return t, x


#: Fraction of the record a signal must end inside its band to count as settled.
HOLD_FRACTION = 0.1


def equilibrium_value(x, tail_fraction=0.1):
    """Mean of the last ``tail_fraction`` of the record (the settled value)."""
    n = max(1, int(round(len(x) * tail_fraction)))
    return float(np.mean(np.asarray(x, float)[-n:]))


def settling_time(t, x, band, equilibrium=None, t0=None):
    """Time after ``t0`` from which ``|x - equilibrium| <= band`` for good.

    Parameters
    ----------
    t, x : array_like
        Record.
    band : float
        Absolute deviation limit (e.g. 0.070 V, 0.3e-6 m as in Table 22).
    equilibrium : float, optional
        Default: :func:`equilibrium_value` of ``x``.
    t0 : float, optional
        Start of the transient (the disturbance instant); default ``t[0]``.

    Returns
    -------
    float
        Settling time; ``0`` if the record never leaves the band and ``inf`` ("not settled
        within the record") if it is still outside the band at its last sample or has been
        back inside for less than the last 10 % of the record (the rule of
        :func:`avc.analysis.settling_time`: a record that ends inside the band by chance).
    """
    t, x = _arrays(t, x)
    if not band > 0:
        raise InvalidRequestError(f"band must be positive, got {band!r}", key="band")
    x_eq = equilibrium_value(x) if equilibrium is None else float(equilibrium)
    t0 = t[0] if t0 is None else float(t0)
    outside = np.flatnonzero((np.abs(x - x_eq) > band) & (t >= t0))
    if outside.size == 0:
        return 0.0
    last = outside[-1]
    if last == len(t) - 1 or t[-1] - t[last + 1] < HOLD_FRACTION * (t[-1] - t0):
        return float("inf")                       # not settled within the record
    return float(t[last + 1] - t0)


def mse_about(x, equilibrium=None):
    """Mean squared deviation from the equilibrium value (Table 22's MSE)."""
    x = np.asarray(x, float)
    x_eq = equilibrium_value(x) if equilibrium is None else float(equilibrium)
    return float(np.mean((x - x_eq) ** 2))
