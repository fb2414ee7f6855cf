"""Digital filters and integration of measured records.

References
----------
.. [1] Thesis, Section 2.6.2.2 (zero-phase band-pass, trapezoidal
   integration of the vibrometer velocity), Section 3.2.2 (10th-order
   band-pass ``[0.975 f, 1.025 f]``), Section 3.6.2.2 (6th-order 200 Hz
   high-pass on the tip displacement).
"""

from __future__ import annotations

import numpy as np

from avc.errors import InvalidRequestError


def _check_rate(fs, *freqs):
    if not np.isfinite(fs) or fs <= 0:
        raise InvalidRequestError(f"sample rate must be positive, got {fs!r}", key="fs")
    for f in freqs:
        if not 0 < f < fs / 2:
            raise InvalidRequestError(f"frequency {f:g} Hz must lie in (0, fs/2 = {fs / 2:g}) Hz")


def _apply(sos, x, zero_phase):
    from scipy.signal import sosfilt, sosfiltfilt
    x = np.asarray(x, float)
    return sosfiltfilt(sos, x) if zero_phase else sosfilt(sos, x)


def bandpass(x, fs, f, rel_half_width=0.025, order=10, zero_phase=True):
    """Butterworth band-pass ``[(1 - w) f, (1 + w) f]`` of total ``order`` (even).

    The default is the thesis filter: 10th order, ``[0.975 f, 1.025 f]``,
    zero-phase (``filtfilt``).
    """
    from scipy.signal import butter
    if order < 2 or order % 2:
        raise InvalidRequestError(f"band-pass order must be even and >= 2, got {order}")
    lo, hi = (1 - rel_half_width) * f, (1 + rel_half_width) * f
    _check_rate(fs, lo, hi)
    sos = butter(order // 2, [lo, hi], btype="bandpass", fs=fs, output="sos")
    return _apply(sos, x, zero_phase)


def highpass(x, fs, cutoff=200.0, order=6, zero_phase=True):
    """Butterworth high-pass; default the 6th-order 200 Hz filter of Section 3.6.2.2."""
    from scipy.signal import butter
    _check_rate(fs, cutoff)
    sos = butter(order, cutoff, btype="highpass", fs=fs, output="sos")
    return _apply(sos, x, zero_phase)


def integrate_trapezoid(t, v, initial=0.0):
    """Running trapezoidal integral of ``v(t)`` (velocity to displacement, Section 2.6.2.2)."""
    from scipy.integrate import cumulative_trapezoid
    t = np.asarray(t, float)
    v = np.asarray(v, float)
    if t.shape != v.shape or t.ndim != 1:
        raise InvalidRequestError("t and v must be equal-length 1-D arrays")
    return cumulative_trapezoid(v, t, initial=0.0) + initial
