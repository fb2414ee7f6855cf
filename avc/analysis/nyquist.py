"""Nyquist helpers: encirclement count, robustness circles, grid-resolution checks.

References
----------
Nyquist, H. (1932). Regeneration theory. Bell System Technical Journal 11.
Skogestad, S., Postlethwaite, I. (2005). Multivariable Feedback Control,
2nd ed., Theorem 4.9 (Z = P + N) and Section 2.4.3 (1/Ms is the distance
from -1 to the Nyquist curve).  Thesis Section 3.5, Figure 67.
"""

from __future__ import annotations

import numpy as np


def encirclements(omega, response, dc=None, integrators=0) -> int:
    """Clockwise encirclements of -1 by ``L(j w)``, w from -inf to +inf.

    Parameters
    ----------
    omega : array_like
        Increasing positive frequencies (rad/s) fine enough that the phase of
        ``1 + L`` changes by less than 180 deg between neighbours.
    response : array_like
        ``L(j omega)``.
    dc : complex, optional
        ``L(0)`` when finite; prepended so the curve starts on the real axis.
    integrators : int
        Open-loop poles at ``s = 0``: the Nyquist contour passes them on a small
        half-circle to the right, which ``L`` maps to ``integrators`` clockwise
        half-turns at infinity.

    Returns
    -------
    int
        ``N`` in ``Z = P + N`` (negative for counter-clockwise turns).

    Notes
    -----
    The curve for negative frequencies is the mirror image of the one for
    positive frequencies, so the winding number of ``1 + L`` is twice the
    unwrapped phase change from ``w = 0`` to ``w = inf`` over ``2 pi``, less
    ``integrators / 2`` for the indentation around the origin.
    """
    h = np.asarray(response, complex)
    if dc is not None:
        h = np.concatenate([[dc], h])
    phase = np.unwrap(np.angle(1.0 + h))
    turns = (2.0 * (phase[-1] - phase[0]) - np.pi * integrators) / (2 * np.pi)
    return -int(np.round(turns))


def robustness_circles(peaks):
    """Centre -1 and radius ``1/M_i`` of every sensitivity peak (Figure 67)."""
    return [(-1.0 + 0j, p.radius) for p in peaks]


def nyquist_points(loop, omega=None):
    """``(omega, L(j omega))`` on the resonance-refined grid of :class:`LoopResponse`."""
    from avc.analysis.response import LoopResponse
    resp = loop if isinstance(loop, LoopResponse) else LoopResponse(loop)
    w = resp.grid() if omega is None else np.asarray(omega, float)
    return w, resp(w)


def frd_resolution_warnings(resp, omega, response):
    """Warnings where frequency data are too coarse to resolve a peak or a turn.

    A local maximum of ``|L|`` whose two neighbours both lie below the
    half-power level ``|L_peak| / sqrt(2)`` is resolved by one point only; a
    jump of more than 90 deg of ``arg(1 + L)`` between neighbours makes the
    encirclement count unreliable.
    """
    mag = np.abs(response)
    out = []
    for i in range(1, mag.size - 1):
        if mag[i] > mag[i - 1] and mag[i] >= mag[i + 1]:
            half = mag[i] / np.sqrt(2)
            if mag[i - 1] < half and mag[i + 1] < half:
                out.append(f"peak of |L| near {omega[i]:.6g} rad/s is resolved by a single point "
                           "within its half-power band: the grid is too coarse, margins and "
                           "sensitivity peaks near it may be missed or wrong")
    jumps = np.abs(np.diff(np.unwrap(np.angle(1.0 + response))))
    bad = np.nonzero(jumps > np.pi / 2)[0]
    if bad.size:
        out.append(f"arg(1 + L) jumps by more than 90 deg between {bad.size} pair(s) of "
                   f"neighbouring points (first near {omega[bad[0]]:.6g} rad/s): "
                   "the encirclement count may be wrong")
    return out
