"""All stability margins of a SISO loop, like MATLAB's ``allmargin``.

Every gain crossover (``|L| = 1``) with its phase and delay margin, every
phase crossover (``L`` real and negative) with its gain margin, and the
closed-loop stability of ``1 / (1 + L)``: from the closed-loop eigenvalues
when a realisation exists, and always from the Nyquist encirclement count.

References
----------
Thesis Section 3.5 (Figure 65: margins of the ROM, eq. 3.4).
Skogestad, S., Postlethwaite, I. (2005). Multivariable Feedback Control,
2nd ed., Section 2.4.3 (gain, phase and delay margins), Theorem 4.9
(Nyquist stability criterion).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from avc.analysis.nyquist import encirclements, frd_resolution_warnings
from avc.analysis.response import LoopResponse
from avc.errors import InvalidRequestError


@dataclass
class Margins:
    """Result of :func:`allmargin` (angles in degrees, times in seconds).

    ``gain_margins[i]`` is the factor ``1/|L|`` at phase crossover
    ``gm_frequencies[i]`` (rad/s); ``phase_margins[i]`` is ``180 + arg L``
    wrapped to (-180, 180] at gain crossover ``pm_frequencies[i]``;
    ``delay_margins[i]`` is the smallest extra delay that makes that crossing
    pass through -1 (``dm_frequencies`` equals ``pm_frequencies``).
    """

    gain_margins: np.ndarray
    gm_frequencies: np.ndarray
    phase_margins: np.ndarray
    pm_frequencies: np.ndarray
    delay_margins: np.ndarray
    dm_frequencies: np.ndarray
    stable: bool
    stability_method: str
    open_loop_unstable_poles: int
    encirclements: int
    closed_loop_unstable_poles: int
    warnings: list = field(default_factory=list)

    # The headline margins are those nearest to instability, as MATLAB's ``margin`` and
    # python-control's ``stability_margins`` report them; the arrays keep every crossover.
    def _nearest(self, values, distance):
        return int(np.argmin(distance(values))) if values.size else None

    @property
    def gm(self) -> float:
        """The gain margin nearest to 1 (smallest ``|log GM|``, so a margin below 1 -- a gain
        decrease that destabilises -- counts); ``inf`` without phase crossover."""
        i = self._nearest(self.gain_margins, lambda g: np.abs(np.log(g)))
        return float("inf") if i is None else float(self.gain_margins[i])

    @property
    def gm_frequency(self) -> float:
        """Phase crossover (rad/s) of :attr:`gm` (``nan`` without one)."""
        i = self._nearest(self.gain_margins, lambda g: np.abs(np.log(g)))
        return float("nan") if i is None else float(self.gm_frequencies[i])

    @property
    def pm(self) -> float:
        """The phase margin nearest to instability (smallest ``|PM|``); ``inf`` without gain
        crossover."""
        i = self._nearest(self.phase_margins, np.abs)
        return float("inf") if i is None else float(self.phase_margins[i])

    @property
    def pm_frequency(self) -> float:
        """Gain crossover (rad/s) of :attr:`pm` (``nan`` without one)."""
        i = self._nearest(self.phase_margins, np.abs)
        return float("nan") if i is None else float(self.pm_frequencies[i])

    @property
    def dm(self) -> float:
        """Smallest delay margin (the least extra delay that destabilises); ``inf`` without gain
        crossover."""
        i = self._nearest(self.delay_margins, _nan_last)
        return float("inf") if i is None else float(self.delay_margins[i])

    @property
    def dm_frequency(self) -> float:
        """Gain crossover (rad/s) of :attr:`dm` (``nan`` without one)."""
        i = self._nearest(self.delay_margins, _nan_last)
        return float("nan") if i is None else float(self.dm_frequencies[i])

    def to_dict(self) -> dict:
        """Plain JSON-ready dict (``inf`` written as the string ``"inf"``)."""
        out = {}
        for key, value in self.__dict__.items():
            out[key] = _plain(value)
        for key in ("gm", "pm", "dm"):
            out[key] = _plain(getattr(self, key))
            freq = getattr(self, f"{key}_frequency")
            out[f"{key}_frequency"] = None if np.isnan(freq) else freq
        return out


def _nan_last(values):
    return np.where(np.isnan(values), np.inf, values)


def _plain(value):
    if isinstance(value, np.ndarray):
        return [_plain(v) for v in value.tolist()]
    if isinstance(value, (float, np.floating)):
        return "inf" if np.isinf(value) else float(value)
    if isinstance(value, (np.integer, np.bool_)):
        return value.item()
    return value


def allmargin(loop, *, omega=None, open_loop_unstable_poles=None) -> Margins:
    """Every gain, phase and delay margin of ``L`` and closed-loop stability.

    Parameters
    ----------
    loop : control.LTI, LoopResponse or protocol object
        The open loop ``L`` (unit negative feedback is assumed).
    omega : array_like, optional
        Frequency grid (rad/s).  Default: a grid refined around every
        resonance (:meth:`LoopResponse.grid`); for frequency data, the data.
    open_loop_unstable_poles : int, optional
        Right-half-plane open-loop poles when they cannot be computed
        (frequency data): used by the Nyquist count.

    Returns
    -------
    Margins

    Notes
    -----
    Crossings are bracketed by sign changes of ``log|L|`` and ``Im L`` on
    the grid and polished by Brent's method on the exact response (a cubic
    spline of the data for FRDs).  Delay margin at crossover ``wc`` with
    phase margin ``PM`` (rad): ``PM / wc`` when ``PM >= 0``, else
    ``(PM + 2 pi) / wc``.

    References
    ----------
    Thesis Section 3.5; MATLAB ``allmargin``; Skogestad & Postlethwaite
    (2005), Section 2.4.3.
    """
    resp = loop if isinstance(loop, LoopResponse) else LoopResponse(
        loop, open_loop_unstable_poles)
    if not resp.proper:
        raise InvalidRequestError(
            "the loop is improper (more zeros than poles: an ideal derivative?); "
            "margins and closed-loop stability need a proper loop - add a derivative filter pole")
    w = np.asarray(resp.grid() if omega is None else omega, float)
    h = resp(w)
    wc = _gain_crossovers(resp, w, h)
    wp = _phase_crossovers(resp, w, h)
    lc = resp(wc) if wc.size else np.empty(0, complex)
    lp = resp(wp) if wp.size else np.empty(0, complex)
    pm = np.degrees(np.angle(-lc))
    pm_rad = np.radians(pm)
    dm = np.where(pm_rad >= 0, pm_rad, pm_rad + 2 * np.pi) / np.where(wc > 0, wc, np.nan)
    gm = 1.0 / np.abs(lp)
    warnings = frd_resolution_warnings(resp, w, h) if resp.kind == "frd" else []
    stab = _stability(resp, w, h, warnings)
    return Margins(gm, wp, pm, wc, dm, wc.copy(), *stab, warnings=warnings)


def _polish(fun, w, idx):
    """Roots of ``fun`` bracketed by ``w[idx], w[idx + 1]``."""
    out = []
    for i in idx:
        a, b = w[i], w[i + 1]
        fa, fb = fun(a), fun(b)
        if fa == 0:
            out.append(a)
        elif np.sign(fa) != np.sign(fb):
            out.append(brentq(fun, a, b, xtol=1e-14 * b, rtol=1e-13, maxiter=200))
    return np.array(sorted(set(out)), float)


def _gain_crossovers(resp, w, h):
    f = np.log(np.abs(h))
    idx = np.nonzero(np.sign(f[:-1]) * np.sign(f[1:]) <= 0)[0]
    idx = idx[~((f[idx] == 0) & (f[idx + 1] == 0))]
    return _polish(lambda x: np.log(abs(resp(np.array([x]))[0])), w, idx)


#: ``|Im L|`` below this fraction of ``|L|`` at both ends of a bracket is rounding, not a crossing
ROUNDING = 1e-12


def _phase_crossovers(resp, w, h):
    g = h.imag
    idx = np.nonzero((np.sign(g[:-1]) * np.sign(g[1:]) <= 0)
                     & ((h.real[:-1] < 0) | (h.real[1:] < 0)))[0]
    # a loop that has settled to its feedthrough (Im L ~ 1/w^3 for a displacement output) flips the
    # sign of Im L by rounding alone: not a crossing
    scale = np.maximum(np.abs(h[idx]), np.abs(h[idx + 1]))
    real = np.maximum(np.abs(g[idx]), np.abs(g[idx + 1])) > ROUNDING * scale
    settled = resp.settled(w[idx], h[idx]) & resp.settled(w[idx + 1], h[idx + 1])
    idx = idx[real & ~settled]
    roots = _polish(lambda x: resp(np.array([x]))[0].imag, w, idx)
    if roots.size:
        roots = roots[resp(roots).real < 0]
    at_zero = _dc_value(resp)
    if at_zero is not None and abs(at_zero.imag) <= 1e-12 * abs(at_zero) and at_zero.real < 0:
        roots = np.concatenate([[0.0], roots])
    return roots


def _dc_value(resp):
    if resp.kind == "frd":
        return resp.data[0] if resp.omega_data[0] == 0 else None
    if resp.poles is not None and np.any(np.abs(resp.poles) < 1e-12):
        return None
    with np.errstate(all="ignore"):
        value = resp(np.array([0.0]))[0]
    return value if np.isfinite(value) else None


def _stability(resp, w, h, warnings):
    """(stable, method, P, N, Z) from eigenvalues when possible, else Nyquist."""
    p_ol, p_source = resp.open_loop_rhp()
    dc = _dc_value(resp)
    n_int = 0 if resp.poles is None else int(np.sum(np.abs(resp.poles) < 1e-12))
    n_cw = encirclements(w, h, dc, n_int)
    z_nyq = p_ol + n_cw
    if p_ol:
        warnings.append(f"open loop has {p_ol} pole(s) in the right half-plane: the margins alone "
                        "do not decide stability; see the encirclement count")
    if p_source == "assumed":
        warnings.append("open-loop poles unknown: the Nyquist count assumes a stable open loop")
    cl = resp.closed_loop_poles()
    if cl is None:
        return z_nyq == 0, "nyquist", p_ol, n_cw, z_nyq
    z_eig = int(np.sum(cl.real >= 0))
    if z_eig != z_nyq:
        warnings.append(f"Nyquist count on the grid gives {z_nyq} unstable closed-loop pole(s), "
                        f"the eigenvalues give {z_eig}; the eigenvalues are used")
    return z_eig == 0, "eigenvalues", p_ol, n_cw, z_eig
