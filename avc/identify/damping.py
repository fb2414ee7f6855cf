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


def decay_envelope_damping(t, u, min_ratio=0.05):
    """Damping of a free decay from an exponential fit of its crests (eq. 2.63).

    The crests (local maxima, refined by parabolic interpolation) above
    ``min_ratio`` times the largest are fitted by ``U0 exp(-a t)`` (a
    log-linear regression weighted by the crest heights, so that it
    approximates the least-squares exponential fit); the damped frequency is
    the mean crest spacing, and ``zeta = a / omega_n`` with
    ``omega_n = sqrt(a^2 + omega_d^2)``.

    Returns
    -------
    dict
        ``zeta``, ``wn_rad_s``, ``wd_rad_s``, ``decay_rate`` (``a``, 1/s),
        ``u0`` and ``n_crests``.
    """
    from scipy.signal import find_peaks
    t = np.asarray(t, float)
    u = np.asarray(u, float)
    if t.shape != u.shape or t.ndim != 1:
        raise InvalidRequestError("t and u must be equal-length 1-D arrays")
    peaks, _ = find_peaks(u)
    if peaks.size == 0:
        raise NumericalError("no crests found in the decay record")
    peaks = peaks[(peaks > 0) & (peaks < len(u) - 1)]
    tc, uc = _refine_crests(t, u, peaks)
    keep = uc > min_ratio * uc.max()
    tc, uc = tc[keep], uc[keep]
    if tc.size < 3:
        raise NumericalError(f"only {tc.size} crests above {min_ratio:g} of the largest; "
                             "need at least 3 for the envelope fit")
    slope, intercept = np.polyfit(tc, np.log(uc), 1, w=uc)
    a = -slope
    wd = 2 * np.pi * (tc.size - 1) / (tc[-1] - tc[0])
    wn = float(np.hypot(a, wd))
    return {"zeta": float(a / wn), "wn_rad_s": wn, "wd_rad_s": float(wd), "decay_rate": float(a),
            "u0": float(np.exp(intercept)), "n_crests": int(tc.size)}


def _refine_crests(t, u, peaks):
    y0, y1, y2 = u[peaks - 1], u[peaks], u[peaks + 1]
    denom = y0 - 2 * y1 + y2
    safe = np.where(denom < 0, denom, -1.0)
    dx = np.where(denom < 0, 0.5 * (y0 - y2) / safe, 0.0)
    dt = np.gradient(t)[peaks]
    return t[peaks] + dx * dt, y1 - 0.25 * (y0 - y2) * dx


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
