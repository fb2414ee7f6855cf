"""Time-response metrics of a disturbance step response.

Settling: a response is settled at ``t_s`` when it stays inside the band from ``t_s`` to the end
of the record *and* that stretch lasts at least ``hold`` (default the last 10 % of the record):
a record that ends inside the band by chance (an oscillation passing through its mean, or the
last sample itself taken as the final value) is "not settled within the record", reported as
``inf`` and ``settled = False``.

References
----------
Thesis Section 3.6.2.2 and Table 22: settling time with an absolute band
(70 mV on the sensor voltage, 0.3 um on the tip displacement) and the mean
squared error about the equilibrium value; Figure 71 (peak actuation).
"""

from __future__ import annotations

import numpy as np

from avc.errors import InvalidRequestError


#: Fraction of the record a response must end inside its band to count as settled.
HOLD_FRACTION = 0.1


def _final(y, final):
    return float(y[-1]) if final is None else float(final)


def _hold(t, hold):
    t = np.asarray(t, float)
    return HOLD_FRACTION * (t[-1] - t[0]) if hold is None else float(hold)


def tail_mean(t, y, hold=None) -> float:
    """Mean of ``y`` over the last ``hold`` of the record (default 10 %): the equilibrium."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    return float(np.mean(y[t >= t[-1] - _hold(t, hold)]))


def settling_time(t, y, *, band=None, percent=None, final=None, hold=None) -> float:
    """Time after which ``|y - final|`` stays within a band for good (see the module docstring).

    Parameters
    ----------
    t, y : array_like
        Time (s) and signal.
    band : float, optional
        Absolute half-width of the band (Table 22 uses 70 mV).
    percent : float, optional
        Band as a percentage of ``|final|`` (2 for the usual 2 % settling).
    final : float, optional
        Equilibrium value; default the mean of ``y`` over the last ``hold`` of the record.
    hold : float, optional
        Time the response must end inside the band (s); default 10 % of the record.

    Returns
    -------
    float
        The first sample time after the last excursion; ``inf`` ("not settled within the
        record") if the signal is outside the band at the last sample or has been inside for
        less than ``hold``.
    """
    t, y = np.asarray(t, float), np.asarray(y, float)
    hold = _hold(t, hold)
    yf = tail_mean(t, y, hold) if final is None else float(final)
    if (band is None) == (percent is None):
        raise InvalidRequestError("give exactly one of band= (absolute) or percent=")
    width = band if band is not None else abs(yf) * percent / 100.0
    if width <= 0:
        raise InvalidRequestError(f"the settling band must be positive, got {width}")
    outside = np.nonzero(np.abs(y - yf) > width)[0]
    if outside.size == 0:
        return float(t[0])
    last = outside[-1]
    if last == t.size - 1 or t[-1] - t[last + 1] < hold:
        return float("inf")
    return float(t[last + 1])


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


def step_metrics(t, y, u=None, *, band=None, percent=None, final=None, hold=None) -> dict:
    """Settling time (with ``settled``: False when not settled within the record), the final
    value used (default :func:`tail_mean`), overshoot, MSE about it and (if ``u`` given) peak
    actuation in one dict."""
    final = tail_mean(t, y, hold) if final is None else float(final)
    ts = settling_time(t, y, band=band, percent=percent, final=final, hold=hold)
    out = {"settling_time_s": ts, "settled": bool(np.isfinite(ts)), "final": final,
           "mse": mse(y, final=final), "peak_output": peak_value(y)}
    if final != 0:
        out["overshoot_percent"] = overshoot(y, final=final)
    if u is not None:
        out["peak_actuator"] = peak_value(u)
    return out
