"""Which effect: fit every candidate to the measured modes and rank them.

Each candidate (one effect or a combination) is fitted by bounded least
squares (scipy, finite-difference sensitivities, parameters mapped to the unit
box, log scale where declared) on the *fit* modes, after a coarse scan of the
box for a global start.  Residuals are normalised by the total uncertainty of
each mode: the measurement's (relative ``sigma_f`` on frequencies,
``sigma_zeta`` on damping ratios) and the model's own form error
(``sigma_model``, relative, per mode: :mod:`avc.gap.modelform`), added in
quadrature, so that chi^2 is meaningful even with a few modes; then

    AIC = chi^2 + 2 k,   BIC = chi^2 + k ln n,

with k parameters and n residuals.  Candidates are ranked by ``BIC + chi^2_hold``
(:attr:`FitResult.score`): the held-out modes, which no parameter was fitted to,
count as evidence at full weight (with two to four fitted modes the BIC's
``k ln n`` alone would prefer a one-parameter candidate that the held-out modes
reject).  A candidate is *significant* (claimed as a cause) only when all of
these hold (:func:`judge`):

1. the nominal model misses the fit data beyond the total uncertainty: its chi^2
   exceeds the chi^2_n quantile at ``1 - alpha`` (a gap the model-form error
   does not explain);
2. the candidate's chi^2 drop passes a likelihood-ratio test (chi^2_k at ``1 - alpha``);
3. it lowers the BIC;
4. it does not make the held-out modes worse: their chi^2 stays at or below
   ``max(nominal's, number of held-out modes)``.

A significant candidate is also *adequate* when it leaves no gap beyond the
uncertainty (chi^2_{n-k} on the fit modes and chi^2 on the held-out modes, both
at ``1 - alpha``); otherwise it explains only part of the gap, and the report
says so.

The reasons a candidate fails are kept (``FitResult.verdict``).  Held-out modes
measure how far the gap shrinks on data the fit did not see.  A parameter set
for which the model loses a requested mode (:class:`~avc.gap.predict.MissingModeError`)
or cannot be solved accurately (:class:`~avc.errors.SingularMatrixError`: e.g. a
clamp so soft that the coupled plant's factorisation fails its residual check) is
infeasible: its residuals are a large penalty.

A candidate with as many parameters as fitted residuals would fit them exactly,
whatever its values mean (a tip mass and its inset on two modes).  Its secondary
parameters (all but the first of each effect) are then held at their nominal
values and only the first ones fitted (``FitResult.held`` names them; the report
flags them).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize, stats

from avc.errors import SingularMatrixError
from avc.gap.effects import REGISTRY, compatible
from avc.gap.predict import MissingModeError

#: what makes a parameter set infeasible in a fit (a lost mode, an unsolvable model)
INFEASIBLE = (MissingModeError, SingularMatrixError)

#: residual given to every datum of an infeasible parameter set (a lost mode)
PENALTY = 1e3


@dataclass
class Measured:
    """A measured modal table: frequencies (Hz), optional damping ratios, and their uncertainties.

    ``labels`` name each row's mode (``"bending 1"``), ``electrodes`` the electrical condition;
    ``sigma_model`` is the model's relative form error per mode, added to ``sigma_f`` in quadrature.
    """

    f_hz: np.ndarray
    zeta: np.ndarray | None = None
    sigma_f: float | np.ndarray = 0.005
    sigma_zeta: float = 0.25
    labels: list | None = None
    electrodes: str = "as_wired"
    sigma_model: np.ndarray | None = None
    shapes: np.ndarray | None = None          # measured components at points (n_points, n_modes)
    sigma_shape: float = 0.03                 # relative RMS uncertainty of a measured shape
    sigma_shape_model: np.ndarray | None = None

    def sigma(self) -> np.ndarray:
        """Total relative uncertainty of each frequency."""
        s = np.broadcast_to(np.asarray(self.sigma_f, float), self.f_hz.shape)
        if self.sigma_model is None:
            return np.array(s)
        return np.hypot(s, self.sigma_model)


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
    n_hold: int = 0
    verdict: list = field(default_factory=list)     # why it is not claimed (empty when significant)
    adequate: bool = False                          # leaves no gap beyond the uncertainty (fit and held out)
    held: list = field(default_factory=list)        # parameters held at their nominal values (too few residuals)

    @property
    def score(self) -> float:
        """The ranking criterion: BIC on the fit modes plus the chi^2 on the held-out modes (which no
        parameter was fitted to: -2 log-likelihood of all data at the fitted values, penalised for k)."""
        return self.bic + self.chi2_hold

    def to_dict(self) -> dict:
        out = {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}
        out["score"] = self.score
        return out


def _residuals(pred, meas: Measured, idx):
    if hasattr(meas, "residuals"):          # other kinds of data (e.g. avc.gap.frf.FrfMeasured)
        return meas.residuals(pred, idx)
    sigma = meas.sigma()[idx]
    r = (pred.f_hz[idx] - meas.f_hz[idx]) / (sigma * meas.f_hz[idx])
    if meas.zeta is not None:
        r = np.concatenate([r, (pred.zeta[idx] - meas.zeta[idx]) / (meas.sigma_zeta * meas.zeta[idx])])
    if meas.shapes is not None and getattr(pred, "shapes", None) is not None:
        r = np.concatenate([r, shape_residuals(pred.shapes, meas, idx)])
    return r


def shape_error(p: np.ndarray, m: np.ndarray) -> float:
    """Relative RMS difference ``||a p - m|| / ||m||`` after the best scale ``a`` (any sign, any normalisation)."""
    a = float(p @ m) / max(float(p @ p), 1e-300)
    return float(np.linalg.norm(a * p - m) / max(np.linalg.norm(m), 1e-300))


def shape_residuals(pred_shapes, meas, idx) -> np.ndarray:
    """One residual per mode with a measured shape: its relative shape error over the shape uncertainty
    (measurement and model form in quadrature)."""
    s = np.full(len(meas.f_hz), meas.sigma_shape)
    if meas.sigma_shape_model is not None:
        s = np.hypot(s, meas.sigma_shape_model)
    return np.array([shape_error(pred_shapes[:, j], meas.shapes[:, j]) / s[j] for j in idx])


def _ferr(pred, meas, idx):
    """The gap measure: mean |relative frequency error|, or the data's own ``meas.gap``."""
    if not len(idx):
        return float("nan")
    if hasattr(meas, "gap"):
        return meas.gap(pred, idx)
    return float(np.mean(np.abs(pred.f_hz[idx] / meas.f_hz[idx] - 1)))


def _n_residuals(meas, idx) -> int:
    if hasattr(meas, "n_residuals"):
        return meas.n_residuals(idx)
    per = 1 + (getattr(meas, "zeta", None) is not None) + (getattr(meas, "shapes", None) is not None)
    return len(idx) * per


def fit_candidate(predictor, names, meas: Measured, fit_idx, hold_idx, scan: int = 5) -> FitResult:
    """Fit the parameters of the effects ``names`` together; see the module docstring."""
    effects = [REGISTRY[n] for n in names]
    params = [(e, p) for e in effects for p in e.params]
    n_fit = _n_residuals(meas, fit_idx)
    held = []
    if len(params) >= n_fit:            # an exact fit decides nothing: the secondary parameters keep their nominal
        held = [f"{e.name}.{p.name}" for e, p in params if p is not e.params[0]]
        params = [(e, e.params[0]) for e in effects]
    k = len(params)
    if not compatible(names):
        r = _infeasible(names, params, np.full(k, 0.5), n_fit, len(hold_idx))
        r.verdict = ["effects that replace the same part of the model"]
        return r

    def table(u):
        values = {e.name: {} for e in effects}
        for (e, p), ui in zip(params, np.clip(u, 0, 1)):
            values[e.name][p.name] = p.from_unit(float(ui))
        values = {e.name: e.complete(values[e.name]) for e in effects}
        return predictor.predict([(e, values[e.name]) for e in effects]), values

    def res(u):
        try:
            return _residuals(table(u)[0], meas, fit_idx)
        except INFEASIBLE:
            return np.full(n_fit, PENALTY)

    # coarse scan of the unit box (fewer points per axis for more parameters), then least squares
    per_axis = max(2, int(round(scan ** (1 / max(k, 1)))) if k > 1 else scan)
    grid = np.linspace(0.05, 0.95, per_axis)
    starts = [np.array(u) for u in itertools.product(grid, repeat=k)]
    best = min(starts, key=lambda u: float(np.sum(res(u) ** 2)))
    sol = optimize.least_squares(res, best, bounds=(0.0, 1.0), diff_step=1e-3, x_scale=1.0, max_nfev=40)
    try:
        pred, values = table(sol.x)
    except INFEASIBLE:
        return _infeasible(names, params, sol.x, n_fit, len(hold_idx))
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
                     uncertainty=unc, at_bound=at_bound, n_hold=len(hold_idx), held=held)


def _infeasible(names, params, u, n, n_hold) -> FitResult:
    values: dict = {}
    for (e, p), ui in zip(params, np.clip(u, 0, 1)):
        values.setdefault(e.name, {})[p.name] = p.from_unit(float(ui))
    chi2 = float(n * PENALTY ** 2)
    return FitResult(tuple(names), values, chi2, float(n_hold * PENALTY ** 2), len(params), n, chi2, chi2,
                     float("nan"), float("nan"), n_hold=n_hold, verdict=["the model loses a measured mode"])


def nominal(predictor, meas: Measured, fit_idx, hold_idx) -> FitResult:
    pred = predictor.predict([])
    r_fit = _residuals(pred, meas, fit_idx)
    r_hold = _residuals(pred, meas, hold_idx) if len(hold_idx) else np.zeros(0)
    chi2 = float(np.sum(r_fit ** 2))
    n = r_fit.size
    return FitResult((), {}, chi2, float(np.sum(r_hold ** 2)), 0, n, chi2, chi2, _ferr(pred, meas, fit_idx),
                     _ferr(pred, meas, hold_idx), n_hold=len(hold_idx))


def rank(predictor, meas: Measured, candidates=None, fit_idx=None, hold_idx=(), alpha: float = 0.01, scan: int = 5):
    """Nominal result and the candidates' fits, best (lowest :attr:`FitResult.score`) first, with significance
    flags.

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


def gap_beyond_uncertainty(base: FitResult, alpha: float = 0.01) -> bool:
    """True when the nominal model misses the fit data beyond their total uncertainty (test 1)."""
    return bool(base.chi2_fit > stats.chi2.ppf(1 - alpha, max(base.n, 1)))


def judge(reference: FitResult, r: FitResult, alpha: float = 0.01, gap: bool = True) -> FitResult:
    """Set ``r.significant`` and ``r.verdict`` against ``reference`` (the nominal, or the previous
    step of forward selection); ``gap``: whether the nominal's miss is beyond the uncertainty."""
    verdict = [v for v in r.verdict if v in ("the model loses a measured mode",
                                            "effects that replace the same part of the model")]
    dk = r.k - reference.k
    drop = reference.chi2_fit - r.chi2_fit
    if not gap:
        verdict.append("the nominal model is within the measurement and model-form uncertainty")
    if dk > 0 and drop <= stats.chi2.ppf(1 - alpha, dk):
        verdict.append(f"chi2 drop {drop:.3g} below the likelihood-ratio threshold {stats.chi2.ppf(1 - alpha, dk):.3g}")
    if r.bic >= reference.bic:
        verdict.append("no lower BIC")
    if r.n_hold and r.chi2_hold > max(reference.chi2_hold, r.n_hold):
        verdict.append(f"held-out modes worse (chi2 {reference.chi2_hold:.3g} -> {r.chi2_hold:.3g})")
    r.verdict = verdict
    r.significant = not verdict
    r.adequate = bool(r.chi2_fit <= stats.chi2.ppf(1 - alpha, max(r.n - r.k, 1)) and
                      (not r.n_hold or r.chi2_hold <= stats.chi2.ppf(1 - alpha, r.n_hold)))
    return r


def flag_and_sort(base: FitResult, results, alpha: float = 0.01) -> list:
    """Judge each fit against ``base`` (:func:`judge`); sort by :attr:`FitResult.score`."""
    gap = gap_beyond_uncertainty(base, alpha)
    for r in results:
        judge(base, r, alpha, gap)
    return sorted(results, key=lambda r: r.score)


class Path(list):
    """Forward-selection path (a list of :class:`FitResult`, from the nominal) and why it stopped."""

    def __init__(self, items=(), stopped: str = ""):
        super().__init__(items)
        self.stopped = stopped


def forward_selection(predictor, meas: Measured, fit_idx=None, hold_idx=(), candidates=None, max_effects: int = 3,
                      alpha: float = 0.01, ranked=None, scan: int = 5) -> Path:
    """Add effects one at a time while each step is judged significant against the previous one.

    Only combinations with fewer parameters than fitted residuals are tried; when none fits in,
    ``stopped`` says so (the data cannot select a pair).
    ``ranked``: the ``(base, singles)`` of :func:`rank` when already computed.
    Returns the path: a list of :class:`FitResult`, starting from the nominal model.
    """
    base, singles = ranked or rank(predictor, meas, candidates, fit_idx, hold_idx, alpha, scan)
    n_modes = len(meas.f_hz)
    fit_idx = np.arange(n_modes) if fit_idx is None else np.asarray(fit_idx)
    hold_idx = np.asarray(hold_idx, dtype=int)
    path = Path([base])
    if not singles or not singles[0].significant:
        path.stopped = "no single effect is significant" if singles else "no candidate"
        return path
    path.append(singles[0])
    pool = [r.candidate[0] for r in singles[1:]]
    gap = gap_beyond_uncertainty(base, alpha)
    while len(path) - 1 < max_effects and pool:
        current = path[-1]
        # fewer parameters than residuals: with k >= n a combination fits exactly and no test judges it
        room = [name for name in pool if current.k + len(REGISTRY[name].params) < current.n]
        if not room:
            path.stopped = (f"{current.n} fitted residuals leave no degree of freedom for another effect "
                            f"({current.k} parameters fitted): add modes to select a combination")
            break
        trials = [fit_candidate(predictor, current.candidate + (name,), meas, fit_idx, hold_idx, scan)
                  for name in room]
        best = min(trials, key=lambda r: r.score)
        judge(current, best, alpha, gap)
        if not best.significant:
            path.stopped = f"adding {best.candidate[-1]}: " + "; ".join(best.verdict)
            break
        path.append(best)
        pool.remove(best.candidate[-1])
    else:
        path.stopped = path.stopped or ("largest combination reached" if pool else "every candidate selected")
    return path
