"""Sensitivity ``S = 1/(1+L)`` and complementary sensitivity ``T = L/(1+L)`` peaks.

References
----------
Thesis Section 3.5, Figures 66-67 and Table 14 (peaks of ``|S|`` of the ROM
with unit feedback and their Nyquist robustness radii ``1/M_i``).
Skogestad, S., Postlethwaite, I. (2005). Multivariable Feedback Control,
2nd ed., Section 2.4.3 (Ms, Mt; ``1/Ms`` is the distance from -1).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize_scalar

from avc.analysis.nyquist import frd_resolution_warnings
from avc.analysis.response import LoopResponse


@dataclass
class Peak:
    """One local maximum of ``|S|`` (or ``|T|``)."""

    w_rad_s: float
    magnitude: float
    dB: float
    radius: float


@dataclass
class SensitivityPeaks:
    """Result of :func:`sensitivity_peaks`.

    ``peaks``: every local maximum of ``|S|`` in increasing frequency;
    ``Ms``, ``w_ms``: the supremum over the grid (a local maximum or a grid
    end, where ``|S| -> 1`` for a strictly proper loop).  ``t_peaks``, ``Mt``, ``w_mt``: the same for
    ``|T|``.  ``radius`` of a peak is ``1/M`` (Table 14).
    """

    peaks: list
    Ms: float
    w_ms: float
    t_peaks: list
    Mt: float
    w_mt: float
    warnings: list = field(default_factory=list)

    def to_dict(self) -> dict:
        """Plain JSON-ready dict."""
        return {
            "peaks": [p.__dict__ for p in self.peaks], "Ms": self.Ms, "w_ms": self.w_ms,
            "Ms_dB": float(20 * np.log10(self.Ms)),
            "t_peaks": [p.__dict__ for p in self.t_peaks], "Mt": self.Mt, "w_mt": self.w_mt,
            "warnings": list(self.warnings),
        }


def sensitivity_peaks(loop, *, omega=None, open_loop_unstable_poles=None) -> SensitivityPeaks:
    """Every local maximum of ``|S|`` and ``|T|``, polished on the exact response.

    Parameters
    ----------
    loop : control.LTI, LoopResponse or protocol object
        Open loop ``L`` (unit negative feedback).
    omega : array_like, optional
        Frequency grid (rad/s); default the resonance-refined grid.

    Returns
    -------
    SensitivityPeaks

    Notes
    -----
    Local maxima on the grid are refined by a bounded scalar search between
    the neighbouring grid points (on a cubic spline for frequency data).

    References
    ----------
    Thesis Table 14; Skogestad & Postlethwaite (2005), Section 2.4.3.
    """
    resp = loop if isinstance(loop, LoopResponse) else LoopResponse(
        loop, open_loop_unstable_poles)
    w = np.asarray(resp.grid() if omega is None else omega, float)
    h = resp(w)
    s_peaks = _peaks(resp, w, h, lambda L: 1.0 / np.abs(1.0 + L))
    t_peaks = _peaks(resp, w, h, lambda L: np.abs(L) / np.abs(1.0 + L))
    warnings = frd_resolution_warnings(resp, w, h) if resp.kind == "frd" else []
    ms = max(s_peaks + _edges(w, h, "S"), key=lambda p: p.magnitude)
    mt = max(t_peaks + _edges(w, h, "T"), key=lambda p: p.magnitude)
    return SensitivityPeaks(s_peaks, ms.magnitude, ms.w_rad_s, t_peaks, mt.magnitude,
                            mt.w_rad_s, warnings)


def _make_peak(w, m):
    m = float(m)
    return Peak(float(w), m, float(20 * np.log10(m)), 1.0 / m if m > 0 else float("inf"))


def _edges(w, h, which):
    """The grid ends: a supremum approached at w -> 0 or w -> inf is not a local maximum."""
    mag = 1 / np.abs(1 + h) if which == "S" else np.abs(h) / np.abs(1 + h)
    return [_make_peak(w[i], mag[i]) for i in (0, -1)]


def _peaks(resp, w, h, fun):
    mag = fun(h)
    idx = np.nonzero((mag[1:-1] > mag[:-2]) & (mag[1:-1] >= mag[2:]))[0] + 1
    out = []
    for i in idx:
        res = minimize_scalar(lambda x: -fun(resp(np.array([x]))[0]), bounds=(w[i - 1], w[i + 1]),
                              method="bounded", options={"xatol": 1e-12 * w[i]})
        wi, mi = (res.x, -res.fun) if res.success and -res.fun >= mag[i] else (w[i], mag[i])
        out.append(_make_peak(wi, mi))
    return out
