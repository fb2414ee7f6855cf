"""Independent dense-grid verification of a PD design on one or several plants.

The check does not reuse the optimiser's grid or formulas: the loop
``C(j w) G(j w) exp(-j w T)`` (exact delay) goes through
:func:`avc.analysis.sensitivity_peaks` and :func:`avc.analysis.allmargin`
on a denser grid refined with other offsets; closed-loop stability comes
from both the Nyquist count (exact delay) and the eigenvalues of
:func:`avc.tuning.pd.closed_loop_matrices` (Pade delay); the actuator peak
from an exact zero-order-hold simulation.

References
----------
Skogestad, S., Postlethwaite, I. (2005). Multivariable Feedback Control,
2nd ed., Sections 2.4.3 (Ms) and 7.5 (robust stability ``|W T| < 1``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from avc.analysis.margins import allmargin
from avc.analysis.response import LoopResponse
from avc.analysis.sensitivity import sensitivity_peaks
from avc.tuning.pd import PDController, closed_loop_matrices, disturbance_response


class ControlledLoop:
    """``L = C G`` with the exact delay, following the frequency-response protocol."""

    def __init__(self, plant, controller: PDController):
        self.plant = LoopResponse(plant)
        self.controller = controller

    def frequency_response(self, omega):
        return self.controller.response(omega) * self.plant(omega)

    def poles(self):
        extra = [] if self.controller.ideal else [-1.0 / self.controller.tau]
        return np.concatenate([self.plant.poles, extra])


def _is_frd(plant):
    import control
    return isinstance(plant, control.FrequencyResponseData)


def dense_grid(plants, points_per_decade=400, per_resonance=121):
    """A grid independent of :meth:`LoopResponse.grid`: denser, other offsets.

    For measured plants: the data and 7 spline points in every data interval.
    """
    if all(_is_frd(p) for p in plants):
        w = np.unique(np.concatenate([np.asarray(p.omega, float) for p in plants]))
        w = w[w > 0]
        t = np.linspace(0, 1, 9)[:-1]
        return np.concatenate([(w[:-1, None] * (w[1:, None] / w[:-1, None]) ** t).ravel(),
                               w[-1:]])
    poles = np.concatenate([LoopResponse(p).poles for p in plants])
    mags = np.abs(poles[np.abs(poles) > 0])
    lo, hi = mags.min() / 30, mags.max() * 300
    base = np.logspace(np.log10(lo), np.log10(hi), int(points_per_decade * np.log10(hi / lo)))
    t = np.tan(np.linspace(-1.55, 1.55, per_resonance)) * 0.7
    extra = [abs(p.imag) + abs(p.real) * t for p in poles if p.imag > 0]
    w = np.concatenate([base, *extra])
    return np.unique(w[(w > 0)])


def band_decay_rate(plant, controller, band):
    """Slowest decay rate ``min(-Re lambda)`` of closed-loop modes with ``|Im lambda|`` in band.

    The modal settling time to 2 % is ``ln(50) / rate``.
    """
    lam = np.linalg.eigvals(closed_loop_matrices(plant, controller)[0])
    sel = lam[(np.abs(lam.imag) >= band[0]) & (np.abs(lam.imag) <= band[1])]
    return float(np.min(-sel.real)) if sel.size else float("nan")


@dataclass
class PlantCheck:
    """Dense-grid verification of one plant (``ok`` when every limit holds)."""

    Ms: float
    w_ms: float
    stable_eigenvalues: bool | None
    stable_nyquist: bool
    max_WT: float | None
    max_L_above_wc: float | None
    peak_actuator: float | None
    decay_rate: float | None
    band_peak: float | None
    violations: list = field(default_factory=list)
    w_worst: list = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.violations

    def to_dict(self):
        return {**self.__dict__, "ok": self.ok}


def verify_pd(plants, controller, *, ms_max, weight=None, wc_max=None, v_max=None,
              disturbance=1.0, horizon=None, band=None, omega=None, rtol=1e-3):
    """Check a PD design on every plant; return one :class:`PlantCheck` per plant.

    Parameters
    ----------
    plants : list of control.LTI or FrequencyResponseData
    controller : PDController
    ms_max : float
        Sensitivity limit (relative tolerance ``rtol``).
    weight, wc_max, v_max, disturbance : optional
        The limits of :func:`avc.tuning.tune_pd` (``|W T| < 1``, ``|L| < 1`` above
        ``wc_max``, peak actuator voltage for a step of ``disturbance`` V, 1 % tolerance).
    horizon : float, optional
        Simulated time for the actuator peak (default three periods of the slowest mode).
    band : (float, float), optional
        Settling band for the reported decay rate and band peak.
    omega : array_like, optional
        Grid; default :func:`dense_grid`.
    """
    w = dense_grid(plants) if omega is None else np.asarray(omega, float)
    if v_max is not None and horizon is None:
        wd = np.concatenate([np.abs(LoopResponse(p).poles.imag) for p in plants])
        horizon = 3 * 2 * np.pi / wd[wd > 0].min()
    return [_check(p, controller, w, ms_max, weight, wc_max, v_max, disturbance,
                   horizon, band, rtol) for p in plants]


def _check(plant, pd, w, ms_max, weight, wc_max, v_max, d0, horizon, band, rtol):
    loop = ControlledLoop(plant, pd)
    resp = LoopResponse(loop)
    s = sensitivity_peaks(resp, omega=w)
    nyq = allmargin(resp, omega=w).stable
    measured = _is_frd(plant)
    eig = None if measured else bool(np.all(
        np.linalg.eigvals(closed_loop_matrices(plant, pd)[0]).real < 0))
    h = resp(w)
    bad = []
    if s.Ms > ms_max * (1 + rtol):
        bad.append(f"Ms = {s.Ms:.4g} > {ms_max:.4g} at {s.w_ms:.6g} rad/s")
    if eig is False or not nyq:
        bad.append(f"closed loop unstable (eigenvalues: {_word(eig)}, Nyquist: {_word(nyq)})")
    worst = [s.w_ms]
    wt = None
    if weight is not None:
        wth = np.abs(weight_response(weight, w) * h / (1 + h))
        wt = float(np.max(wth))
        worst.append(float(w[np.argmax(wth)]))
        if wt > 1 + rtol:
            bad.append(f"|W T| = {wt:.4g} > 1 at {worst[-1]:.6g} rad/s")
    lc = None
    if wc_max is not None and np.any(w >= wc_max):
        above = np.abs(h[w >= wc_max])
        lc = float(np.max(above))
        worst.append(float(w[w >= wc_max][np.argmax(above)]))
        if lc > 1 + rtol:
            bad.append(f"|L| = {lc:.4g} > 1 above the crossover limit {wc_max:.6g} rad/s")
    peak = None
    if v_max is not None and eig:  # never for measured plants (eig is None)
        t = np.linspace(0, horizon, 4001)
        peak = float(np.max(np.abs(disturbance_response(plant, pd, t, d0)[2])))
        if peak > v_max * (1 + 1e-2):
            bad.append(f"peak actuator {peak:.4g} V > {v_max:.4g} V")
    rate = band_decay_rate(plant, pd, band) if band is not None and not measured else None
    bp = None
    if band is not None:
        inband = (w >= band[0]) & (w <= band[1])
        bp = float(np.max(np.abs(loop.plant(w[inband]) / (1 + h[inband]))))
    return PlantCheck(s.Ms, s.w_ms, eig, nyq, wt, lc, peak, rate, bp, bad, worst)


def _word(flag):
    return "n/a" if flag is None else ("stable" if flag else "unstable")


def weight_response(weight, omega):
    """``W(j omega)`` of a python-control system or a callable of omega."""
    import control
    if isinstance(weight, control.LTI):
        return LoopResponse(weight)(omega)
    return np.asarray(weight(np.asarray(omega, float)), complex)
