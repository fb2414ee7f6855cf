"""Time-response metrics of a disturbance step response.

References
----------
Thesis Section 3.6.2.2 and Table 22: settling time with an absolute band
(70 mV on the sensor voltage, 0.3 um on the tip displacement) and the mean
squared error about the equilibrium value; Figure 71 (peak actuation).
"""

from __future__ import annotations

import numpy as np

from avc.errors import InvalidRequestError


def _final(y, final):
    return float(y[-1]) if final is None else float(final)


def settling_time(t, y, *, band=None, percent=None, final=None) -> float:
    """Time after which ``|y - final|`` stays within a band.

    Parameters
    ----------
    t, y : array_like
        Time (s) and signal.
    band : float, optional
        Absolute half-width of the band (Table 22 uses 70 mV).
    percent : float, optional
        Band as a percentage of ``|final|`` (2 for the usual 2 % settling).
    final : float, optional
        Equilibrium value; default the last sample.

    Returns
    -------
    float
        The first sample time after the last excursion; ``inf`` if the
        signal leaves the band at the last sample.
    """
    t, y = np.asarray(t, float), np.asarray(y, float)
    yf = _final(y, final)
    if (band is None) == (percent is None):
        raise InvalidRequestError("give exactly one of band= (absolute) or percent=")
    width = band if band is not None else abs(yf) * percent / 100.0
    if width <= 0:
        raise InvalidRequestError(f"the settling band must be positive, got {width}")
    outside = np.nonzero(np.abs(y - yf) > width)[0]
    if outside.size == 0:
        return float(t[0])
    last = outside[-1]
    return float("inf") if last == t.size - 1 else float(t[last + 1])


def overshoot(y, *, final=None) -> float:
    """Percent overshoot beyond the final value (0 when there is none)."""
    y = np.asarray(y, float)
    yf = _final(y, final)
    if yf == 0:
        raise InvalidRequestError("overshoot needs a non-zero final value")
    return float(max(0.0, 100.0 * np.max((y - yf) / yf)))


def mse(y, *, final=None) -> float:
    """Mean squared deviation from the equilibrium value (Table 22)."""
    y = np.asarray(y, float)
    return float(np.mean((y - _final(y, final)) ** 2))


def peak_value(u) -> float:
    """Largest absolute value (peak actuator voltage of Figure 71)."""
    return float(np.max(np.abs(np.asarray(u, float))))


def step_metrics(t, y, u=None, *, band=None, percent=None, final=None) -> dict:
    """Settling time, overshoot, MSE and (if ``u`` given) peak actuation in one dict."""
    out = {"settling_time_s": settling_time(t, y, band=band, percent=percent, final=final),
           "mse": mse(y, final=final), "peak_output": peak_value(y)}
    if _final(np.asarray(y, float), final) != 0:
        out["overshoot_percent"] = overshoot(y, final=final)
    if u is not None:
        out["peak_actuator"] = peak_value(u)
    return out
