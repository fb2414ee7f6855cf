"""Which effect: fit every candidate to the measured modes and rank them.

Each candidate (one effect or a combination) is fitted by bounded least
squares (scipy, finite-difference sensitivities, parameters mapped to the unit
box, log scale where declared) on the *fit* modes, after a coarse scan of the
box for a global start.  Residuals are normalised by the measurement
uncertainty (relative ``sigma_f`` on frequencies, ``sigma_zeta`` on damping
ratios), so that chi^2 is meaningful even with a few modes; then

    AIC = chi^2 + 2 k,   BIC = chi^2 + k ln n,

with k parameters and n residuals.  A candidate is *significant* when its
chi^2 drop from the nominal model passes a likelihood-ratio test
(chi^2_k at ``alpha``) and lowers the BIC.  Held-out modes measure how far the
gap shrinks on data the fit did not see.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize, stats

from avc.gap.effects import REGISTRY


@dataclass
class Measured:
    """A measured modal table: frequencies (Hz), optional damping ratios, and their uncertainties."""

    f_hz: np.ndarray
    zeta: np.ndarray | None = None
    sigma_f: float = 0.005
    sigma_zeta: float = 0.25


@dataclass
class FitResult:
    candidate: tuple                  # effect names
    values: dict                      # {effect: {param: value}}
    chi2_fit: float
    chi2_hold: float
    k: int
    n: int
    aic: float
    bic: float
    f_error_fit: float                # mean |relative frequency error| on the fit modes
    f_error_hold: float               # ... on the held-out modes
    significant: bool = False
    uncertainty: dict = field(default_factory=dict)
    at_bound: list = field(default_factory=list)

    def to_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}


def _residuals(pred, meas: Measured, idx):
    if hasattr(meas, "residuals"):          # other kinds of data (e.g. avc.gap.frf.FrfMeasured)
        return meas.residuals(pred, idx)
    sigma_f = np.broadcast_to(meas.sigma_f, meas.f_hz.shape)[idx]
    r = (pred.f_hz[idx] - meas.f_hz[idx]) / (sigma_f * meas.f_hz[idx])
    if meas.zeta is not None:
        r = np.concatenate([r, (pred.zeta[idx] - meas.zeta[idx]) / (meas.sigma_zeta * meas.zeta[idx])])
    return r


def _ferr(pred, meas, idx):
    """The gap measure: mean |relative frequency error|, or the data's own ``meas.gap``."""
    if not len(idx):
        return float("nan")
    if hasattr(meas, "gap"):
        return meas.gap(pred, idx)
    return float(np.mean(np.abs(pred.f_hz[idx] / meas.f_hz[idx] - 1)))


def fit_candidate(predictor, names, meas: Measured, fit_idx, hold_idx, scan: int = 5) -> FitResult:
    """Fit the parameters of the effects ``names`` together; see the module docstring."""
    effects = [REGISTRY[n] for n in names]
    params = [(e, p) for e in effects for p in e.params]
    k = len(params)

    def table(u):
        values = {e.name: {} for e in effects}
        for (e, p), ui in zip(params, np.clip(u, 0, 1)):
            values[e.name][p.name] = p.from_unit(float(ui))
        return predictor.predict([(e, values[e.name]) for e in effects]), values

    def res(u):
        return _residuals(table(u)[0], meas, fit_idx)

    # coarse scan of the unit box (fewer points per axis for more parameters), then least squares
    per_axis = max(2, int(round(scan ** (1 / max(k, 1)))) if k > 1 else scan)
    grid = np.linspace(0.05, 0.95, per_axis)
    starts = [np.array(u) for u in itertools.product(grid, repeat=k)]
    best = min(starts, key=lambda u: float(np.sum(res(u) ** 2)))
    sol = optimize.least_squares(res, best, bounds=(0.0, 1.0), diff_step=1e-3, x_scale=1.0, max_nfev=40)
    pred, values = table(sol.x)
    r_fit = _residuals(pred, meas, fit_idx)
    r_hold = _residuals(pred, meas, hold_idx) if len(hold_idx) else np.zeros(0)
    chi2 = float(np.sum(r_fit ** 2))
    n = r_fit.size
    unc = {}
    try:
        cov = np.linalg.pinv(sol.jac.T @ sol.jac)
        for (e, p), s in zip(params, np.sqrt(np.maximum(np.diag(cov), 0.0))):
            lo, hi = p.from_unit(max(0.0, sol.x[params.index((e, p))] - s)), \
                p.from_unit(min(1.0, sol.x[params.index((e, p))] + s))
            unc[f"{e.name}.{p.name}"] = [lo, hi]
    except np.linalg.LinAlgError:
        pass
    at_bound = [f"{e.name}.{p.name}" for (e, p), u in zip(params, sol.x) if u < 1e-3 or u > 1 - 1e-3]
    return FitResult(tuple(names), values, chi2, float(np.sum(r_hold ** 2)), k, n, chi2 + 2 * k,
                     chi2 + k * np.log(max(n, 1)), _ferr(pred, meas, fit_idx), _ferr(pred, meas, hold_idx),
                     uncertainty=unc, at_bound=at_bound)


def nominal(predictor, meas: Measured, fit_idx, hold_idx) -> FitResult:
    pred = predictor.predict([])
    r_fit = _residuals(pred, meas, fit_idx)
    r_hold = _residuals(pred, meas, hold_idx) if len(hold_idx) else np.zeros(0)
    chi2 = float(np.sum(r_fit ** 2))
    n = r_fit.size
    return FitResult((), {}, chi2, float(np.sum(r_hold ** 2)), 0, n, chi2, chi2, _ferr(pred, meas, fit_idx),
                     _ferr(pred, meas, hold_idx))


def rank(predictor, meas: Measured, candidates=None, fit_idx=None, hold_idx=(), alpha: float = 0.01, scan: int = 5):
    """Nominal result and the candidates' fits, best (lowest BIC) first, with significance flags.

    ``scan``: starting points of each fit's coarse scan (see :func:`fit_candidate`).
    """
    n_modes = len(meas.f_hz)
    fit_idx = np.arange(n_modes) if fit_idx is None else np.asarray(fit_idx)
    hold_idx = np.asarray(hold_idx, dtype=int)
    if candidates is None:
        kinds = getattr(meas, "kinds", ("structure", "damping") if meas.zeta is not None else ("structure",))
        candidates = [(name,) for name, e in REGISTRY.items() if e.kind in kinds]
    base = nominal(predictor, meas, fit_idx, hold_idx)
    results = [fit_candidate(predictor, c, meas, fit_idx, hold_idx, scan) for c in candidates]
    return base, flag_and_sort(base, results, alpha)


def flag_and_sort(base: FitResult, results, alpha: float = 0.01) -> list:
    """Flag each fit significant (LR test at ``alpha`` and a lower BIC than ``base``); sort by BIC."""
    for r in results:
        drop = base.chi2_fit - r.chi2_fit
        r.significant = bool(drop > stats.chi2.ppf(1 - alpha, r.k) and r.bic < base.bic)
    return sorted(results, key=lambda r: r.bic)


def forward_selection(predictor, meas: Measured, fit_idx=None, hold_idx=(), candidates=None, max_effects: int = 3,
                      alpha: float = 0.01, ranked=None, scan: int = 5):
    """Add effects one at a time while the BIC falls and the chi^2 drop is significant.

    Only combinations with fewer parameters than fitted residuals are tried.
    ``ranked``: the ``(base, singles)`` of :func:`rank` when already computed.
    Returns the path: a list of :class:`FitResult`, starting from the nominal model.
    """
    base, singles = ranked or rank(predictor, meas, candidates, fit_idx, hold_idx, alpha, scan)
    n_modes = len(meas.f_hz)
    fit_idx = np.arange(n_modes) if fit_idx is None else np.asarray(fit_idx)
    hold_idx = np.asarray(hold_idx, dtype=int)
    path = [base]
    if not singles or not singles[0].significant:
        return path
    path.append(singles[0])
    pool = [r.candidate[0] for r in singles[1:]]
    while len(path) - 1 < max_effects and pool:
        current = path[-1]
        # fewer parameters than residuals: with k >= n a combination fits exactly and no test judges it
        room = [name for name in pool if current.k + len(REGISTRY[name].params) < current.n]
        if not room:
            break
        trials = [fit_candidate(predictor, current.candidate + (name,), meas, fit_idx, hold_idx, scan)
                  for name in room]
        best = min(trials, key=lambda r: r.bic)
        drop = current.chi2_fit - best.chi2_fit
        if best.bic >= current.bic or drop <= stats.chi2.ppf(1 - alpha, best.k - current.k):
            break
        best.significant = True
        path.append(best)
        pool.remove(best.candidate[-1])
    return path
