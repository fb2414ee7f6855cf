"""Spectra of records: FFT peaks and half-power damping.

References
----------
.. [1] Thesis, Section 2.2.7, eq. 2.64 (quality factor from the full width
   at half maximum); Section 3.6.2.2, Tables 20, 21 and 25 (damping of the
   second and third modes from the FFT of transient records).
.. [2] A. K. Chopra, Dynamics of Structures, 4th ed., 2012, Section 3.2.5.
"""

from __future__ import annotations

import numpy as np

from avc.errors import InvalidRequestError, NumericalError


def spectrum(t, x, pad_factor=4):
    """Single-sided amplitude spectrum ``(f_hz, |X|)`` of a uniformly sampled record.

    The amplitude is scaled so that a sine of amplitude ``A`` whose
    frequency falls on a bin reads ``A``; ``pad_factor`` zero-pads the record
    to interpolate the spectrum between bins.
    """
    t = np.asarray(t, float)
    x = np.asarray(x, float)
    if t.shape != x.shape or t.ndim != 1 or t.size < 4:
        raise InvalidRequestError("t and x must be equal-length 1-D arrays (>= 4 samples)")
    dt = np.diff(t)
    if np.any(dt <= 0) or np.ptp(dt) > 1e-6 * dt.mean():
        raise InvalidRequestError("the record must be uniformly sampled with increasing time")
    n_fft = int(pad_factor * x.size)
    mag = np.abs(np.fft.rfft(x, n_fft)) * 2.0 / x.size
    return np.fft.rfftfreq(n_fft, dt.mean()), mag


def fft_peaks(t, x, bands, pad_factor=8):
    """Peak magnitude, frequency and half-power damping in each frequency band.

    Parameters
    ----------
    t, x : array_like
        Uniformly sampled record (e.g. a step or free-decay response).
    bands : sequence of (float, float)
        Frequency intervals (Hz), one per peak.

    Returns
    -------
    list of dict
        ``f_hz``, ``magnitude``, ``magnitude_db`` (``20 log10``), ``zeta``
        and ``q`` per band.
    """
    f, mag = spectrum(t, x, pad_factor)
    out = []
    for lo, hi in bands:
        f_n, zeta, q = half_power_damping(f, mag, band=(lo, hi))
        peak = float(np.interp(f_n, f, mag))
        out.append({"f_hz": f_n, "magnitude": peak, "magnitude_db": float(20 * np.log10(peak)),
                    "zeta": zeta, "q": q})
    return out


def half_power_damping(freq, magnitude, band=None):
    """Damping from the full width at half maximum of a resonance peak (eq. 2.64).

    Parameters
    ----------
    freq : array_like
        Increasing frequencies (any unit; the result's ``f_n`` has the same).
    magnitude : array_like
        Linear magnitude ``|H|`` (not dB) at ``freq``.
    band : (float, float), optional
        Frequency interval holding the peak; default the whole range.

    Returns
    -------
    f_n, zeta, q : float
        Peak frequency (parabolic interpolation in log magnitude), damping
        ratio ``1 / (2 Q)`` and quality factor ``Q = f_n / (f_2 - f_1)``
        where ``|H(f_1)| = |H(f_2)| = |H|_max / sqrt(2)`` (linear
        interpolation between samples).

    Raises
    ------
    NumericalError
        When the peak's -3 dB points are not both inside the data.
    """
    f = np.asarray(freq, float)
    h = np.abs(np.asarray(magnitude))
    if f.shape != h.shape or f.ndim != 1 or f.size < 3:
        raise InvalidRequestError("freq and magnitude must be equal-length 1-D arrays (>= 3)")
    lo, hi = (f[0], f[-1]) if band is None else band
    idx = np.flatnonzero((f >= lo) & (f <= hi))
    if idx.size < 3:
        raise InvalidRequestError(f"fewer than 3 points in the band [{lo:g}, {hi:g}]")
    k = idx[np.argmax(h[idx])]
    f_n, h_max = _parabolic_peak(f, h, k)
    level = h_max / np.sqrt(2.0)
    f1 = _crossing(f, h, k, level, -1)
    f2 = _crossing(f, h, k, level, +1)
    q = f_n / (f2 - f1)
    return float(f_n), float(0.5 / q), float(q)


def _parabolic_peak(f, h, k):
    """Vertex of the parabola through three points of log|H| around sample k."""
    if k == 0 or k == len(f) - 1:
        return f[k], h[k]
    x, y = f[k - 1:k + 2], np.log(h[k - 1:k + 2])
    c2, c1, c0 = np.polyfit(x - f[k], y, 2)
    if c2 >= 0:
        return f[k], h[k]
    dx = np.clip(-c1 / (2 * c2), x[0] - f[k], x[2] - f[k])
    return f[k] + dx, float(np.exp(c0 + c1 * dx + c2 * dx * dx))


def _crossing(f, h, k, level, step):
    i = k
    while 0 <= i + step < len(f) and h[i + step] > level:
        i += step
    j = i + step
    if not 0 <= j < len(f):
        raise NumericalError(f"the half-power point {'below' if step < 0 else 'above'} the peak "
                             f"at {f[k]:g} is outside the data")
    t = (h[i] - level) / (h[i] - h[j])
    return f[i] + t * (f[j] - f[i])
