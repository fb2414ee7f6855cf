"""Damping estimation: half-power bandwidth, decay envelope, Rayleigh fit.

References
----------
.. [1] Thesis, Section 2.2.7: Rayleigh damping (eqs. 2.60, 2.61), free decay
   envelope (eq. 2.63), half-power bandwidth (eq. 2.64); Section 3.3.2,
   Tables 9-11.
.. [2] A. K. Chopra, Dynamics of Structures, 4th ed., 2012, Section 3.2.5
   (half-power bandwidth).
"""

from __future__ import annotations

import numpy as np

from avc.errors import InvalidRequestError, NumericalError
from avc.signals.spectrum import half_power_damping  # noqa: F401  (re-exported)


def zeta_from_q(q):
    """Damping ratio from the quality factor, ``zeta = 1 / (2 Q)`` (Section 2.2.7)."""
    return 0.5 / np.asarray(q, float)


def decay_envelope_damping(t, u, min_ratio=0.1):
    """Damping of a free decay from an exponential fit of its crests (eq. 2.63).

    The crest of each cycle is measured as the amplitude of a least-squares
    sinusoid ``A cos(wd t) + B sin(wd t) + C`` over that cycle (so that noise
    is averaged over the cycle instead of biasing a sampled maximum); ``wd``
    starts from the largest FFT bin and is corrected by the drift of the
    per-cycle phases.  The crests above ``min_ratio`` times the largest are
    fitted by ``U0 exp(-a t)`` (log-linear regression weighted by the crest
    heights, which approximates the least-squares exponential fit), and
    ``zeta = a / omega_n`` with ``omega_n = sqrt(a^2 + omega_d^2)``.  A record
    holding several modes (a step response) is band-passed around the mode of
    interest first (:func:`avc.signals.bandpass`), as Section 2.6.2.1 describes.

    Returns
    -------
    dict
        ``zeta``, ``wn_rad_s``, ``wd_rad_s``, ``decay_rate`` (``a``, 1/s),
        ``u0`` and ``n_crests``.
    """
    t = np.asarray(t, float)
    u = np.asarray(u, float)
    if t.shape != u.shape or t.ndim != 1 or t.size < 16:
        raise InvalidRequestError("t and u must be equal-length 1-D arrays (>= 16 samples)")
    dt = (t[-1] - t[0]) / (len(t) - 1)
    wd = 2 * np.pi * _dominant_frequency(u, dt)
    centres, phasors = _cycle_phasors(t, u, wd)
    keep = np.abs(phasors) > min_ratio * np.abs(phasors).max()
    if np.count_nonzero(keep) < 3:
        raise NumericalError(f"only {np.count_nonzero(keep)} cycles above {min_ratio:g} of the "
                             "largest; need at least 3 for the envelope fit")
    drift = np.polyfit(centres[keep], np.unwrap(np.angle(phasors[keep])), 1)[0]
    wd += drift
    centres, phasors = _cycle_phasors(t, u, wd)
    amp = np.abs(phasors)
    keep = amp > min_ratio * amp.max()
    slope, intercept = np.polyfit(centres[keep], np.log(amp[keep]), 1, w=amp[keep])
    a = -slope
    wn = float(np.hypot(a, wd))
    return {"zeta": float(a / wn), "wn_rad_s": wn, "wd_rad_s": float(wd), "decay_rate": float(a),
            "u0": float(np.exp(intercept)), "n_crests": int(np.count_nonzero(keep))}


def _dominant_frequency(u, dt):
    """Frequency of the largest FFT bin (zero-padded 4x, mean removed)."""
    spec = np.abs(np.fft.rfft(u - np.mean(u), 4 * len(u)))
    freq = np.fft.rfftfreq(4 * len(u), dt)
    return freq[int(np.argmax(spec[1:])) + 1]


def _cycle_phasors(t, u, wd):
    """Centre time and complex amplitude ``A - jB`` of each whole cycle of ``u``."""
    period = 2 * np.pi / wd
    n_cycles = int((t[-1] - t[0]) / period)
    if n_cycles < 3:
        raise NumericalError(f"the record holds {n_cycles} cycles; need at least 3")
    index = ((t - t[0]) / period).astype(int)
    centres, phasors = [], []
    for k in range(n_cycles):
        sel = index == k
        if np.count_nonzero(sel) < 4:
            raise NumericalError("fewer than 4 samples per cycle; sample faster")
        ts = t[sel]
        basis = np.column_stack([np.cos(wd * ts), np.sin(wd * ts), np.ones_like(ts)])
        (ca, cb, _c), *_ = np.linalg.lstsq(basis, u[sel], rcond=None)
        centres.append(ts.mean())
        phasors.append(complex(ca, -cb))
    return np.array(centres), np.array(phasors)


def rayleigh_fit(freq_hz, zeta):
    """Rayleigh coefficients ``alpha_M, beta_K`` from (f_i, zeta_i) pairs (eq. 2.61).

    Eq. 2.61, ``2 zeta_i omega_i = alpha_M + beta_K omega_i^2``, is solved in
    the least-squares sense with row weights ``1 / omega_i`` (the higher
    weights for the first modes that Section 2.2.7 asks for), i.e. the
    residual is the damping ratio itself,
    ``zeta_i - (alpha_M / (2 omega_i) + beta_K omega_i / 2)``, by the
    trust-region-reflective linear least-squares solver with
    ``alpha_M, beta_K >= 0``.  This weighting reproduces all six rows of
    Table 11 from Tables 9 and 10 to the printed two decimals.

    Returns
    -------
    alpha_m : float
        Mass coefficient (1/s).
    beta_k : float
        Stiffness coefficient (s).
    """
    from scipy.optimize import lsq_linear
    f = np.asarray(freq_hz, float).ravel()
    z = np.asarray(zeta, float).ravel()
    if f.shape != z.shape or f.size < 2:
        raise InvalidRequestError("need at least two (frequency, zeta) pairs of equal length")
    if np.any(f <= 0) or not np.all(np.isfinite(f)) or not np.all(np.isfinite(z)):
        raise InvalidRequestError("frequencies must be positive and values finite")
    w = 2 * np.pi * f
    a = np.column_stack([1 / (2 * w), w / 2])
    col = np.linalg.norm(a, axis=0)
    sol = lsq_linear(a / col, z, bounds=(0, np.inf), method="trf", tol=1e-14)
    alpha, beta = sol.x / col
    return float(alpha), float(beta)


def rayleigh_zeta(alpha_m, beta_k, freq_hz):
    """Modal damping ratio of Rayleigh damping at ``freq_hz`` (eq. 2.61)."""
    w = 2 * np.pi * np.asarray(freq_hz, float)
    return alpha_m / (2 * w) + beta_k * w / 2
