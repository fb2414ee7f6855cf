"""Stepped-sine FRF extraction from time records (thesis Sections 2.6.2.2, 3.2.2).

For each excitation frequency ``f`` the input and output records are
processed alike:

1. the first 25 % of the record and its last 50 cycles are cut, leaving the
   steady state;
2. a zero-phase 10th-order Butterworth band-pass ``[0.975 f, 1.025 f]``
   removes other frequencies;
3. amplitude and phase at ``f`` come from a least-squares fit of
   ``A cos(2 pi f t) + B sin(2 pi f t) + C`` over the steady state (the same
   quantity as the thesis's mean crest/trough amplitude and their time
   shift, without the quantisation of crests to the sampling grid);
4. the response is the ratio of the output and input phasors.

What is left of a start-up transient at a resonance decays as
``exp(-2 pi zeta n)`` over ``n`` cycles, so the default cut suits
``zeta`` above about 1 % with 200-cycle records; lighter damping needs longer
records (``cut_fraction`` and the record length are parameters).

References
----------
.. [1] Thesis, Section 2.6.2.2 (steps 1-7) and Section 3.2.2 (cut and filter
   parameters).
"""

from __future__ import annotations

import math

import numpy as np

from avc.errors import InvalidRequestError
from avc.signals.filters import bandpass


def _sample_rate(t):
    t = np.asarray(t, float)
    dt = np.diff(t)
    if t.ndim != 1 or t.size < 8 or np.any(dt <= 0) or np.ptp(dt) > 1e-6 * dt.mean():
        raise InvalidRequestError("time must be a uniformly sampled increasing 1-D array")
    return 1.0 / dt.mean()


def steady_state_mask(t, f, cut_fraction=0.25, tail_cycles=50):
    """Samples left after cutting the first ``cut_fraction`` and the last ``tail_cycles``."""
    t = np.asarray(t, float)
    start = t[0] + cut_fraction * (t[-1] - t[0])
    stop = t[-1] - tail_cycles / f
    mask = (t >= start) & (t <= stop)
    if np.count_nonzero(mask) < 8 or (stop - start) * f < 5:
        raise InvalidRequestError(
            f"record at {f:g} Hz is too short: after cutting {100 * cut_fraction:g} % and "
            f"{tail_cycles} cycles fewer than 5 cycles remain")
    return mask


def phasor(t, x, f):
    """Complex amplitude ``X`` with ``x(t) ~ Re(X exp(j 2 pi f t)) + C`` (least squares)."""
    wt = 2 * math.pi * f * np.asarray(t, float)
    basis = np.column_stack([np.cos(wt), np.sin(wt), np.ones_like(wt)])
    (a, b, _c), *_ = np.linalg.lstsq(basis, np.asarray(x, float), rcond=None)
    return complex(a, -b)


def extract_point(t, u, y, f, cut_fraction=0.25, tail_cycles=50, rel_half_width=0.025,
                  order=10):
    """Complex response ``Y/U`` at excitation frequency ``f`` (Hz) from one record pair.

    Parameters
    ----------
    t : array_like
        Uniform sample times (s).
    u, y : array_like
        Input and output records.
    f : float
        Excitation frequency (Hz).

    Returns
    -------
    complex
        Output phasor divided by input phasor.
    """
    fs = _sample_rate(t)
    t = np.asarray(t, float)
    u, y = np.asarray(u, float), np.asarray(y, float)
    if u.shape != t.shape or y.shape != t.shape:
        raise InvalidRequestError("t, u and y must have the same length")
    mask = steady_state_mask(t, f, cut_fraction, tail_cycles)
    ts = t[mask]
    uf = bandpass(u[mask], fs, f, rel_half_width, order)
    yf = bandpass(y[mask], fs, f, rel_half_width, order)
    pu = phasor(ts, uf, f)
    if abs(pu) == 0:
        raise InvalidRequestError(f"input record at {f:g} Hz has no component at {f:g} Hz")
    return phasor(ts, yf, f) / pu


def extract_frf(records, **kwargs):
    """FRD from stepped-sine records ``[(f_hz, t, u, y), ...]``.

    Returns
    -------
    control.FrequencyResponseData
        Frequencies in rad/s, sorted; duplicates are an error.
    """
    import control
    points = sorted((float(f), extract_point(t, u, y, f, **kwargs)) for f, t, u, y in records)
    freq = np.array([p[0] for p in points])
    if freq.size == 0:
        raise InvalidRequestError("no records given")
    if np.any(np.diff(freq) == 0):
        raise InvalidRequestError("two records share the same excitation frequency")
    return control.FrequencyResponseData(np.array([p[1] for p in points]), 2 * math.pi * freq)
