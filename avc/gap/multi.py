"""Several prototypes in one fit: shared parameters (materials, bond) and per-prototype ones (clamp).

The prototypes are built from the same drawing with the same materials and
glue, but each was clamped on its own: a joint fit gives the shared effects
one set of values for all prototypes and the per-prototype effects one set
each.  The residuals of all prototypes (each normalised by its own
uncertainty, :func:`avc.gap.attribution._residuals`) are stacked and fitted
by bounded least squares in the unit box; the start is the mean of the
prototypes' separate fits (shared parameters) and each separate fit
(per-prototype parameters), so the joint problem is never scanned as a whole.

    k = k_shared + P k_per,   BIC = chi^2 + k ln n

compares splits of the effects (which are shared, which are not), like
:func:`avc.gap.attribution.rank` compares candidates.

References
----------
Thesis Tables 5 and 7-10 (three prototypes: dimensions, frequencies, damping);
Section 3.2.2 (the clamp adjusted by hand, Table 8's adjusted model).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import optimize

from avc.errors import InvalidRequestError
from avc.gap.attribution import _ferr, _residuals, fit_candidate
from avc.gap.effects import REGISTRY


@dataclass
class MultiFit:
    """A joint fit: the shared values, each prototype's own, and the gap before and after per prototype."""

    shared: dict                 # {effect: {param: value}}
    per_prototype: list          # [{effect: {param: value}}, ...] one per prototype
    chi2: float
    k: int
    n: int
    bic: float
    f_error_fit: list            # per prototype, mean |relative frequency error| on the fit modes
    f_error_hold: list           # ... on the held-out modes
    nominal_fit: list
    nominal_hold: list
    at_bound: list

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def _params(names):
    for n in names:
        if n not in REGISTRY:
            raise InvalidRequestError(f"unknown effect {n!r}; known: {', '.join(REGISTRY)}", key="effects")
    return [(REGISTRY[n], p) for n in names for p in REGISTRY[n].params]


def _values(params, u):
    out = {}
    for (e, p), ui in zip(params, np.clip(u, 0, 1)):
        out.setdefault(e.name, {})[p.name] = p.from_unit(float(ui))
    return out


def fit_multi(predictors, measured, shared=(), per_prototype=(), fit_idx=None, hold_idx=(), scan: int = 25) -> MultiFit:
    """Fit ``shared`` effects jointly and ``per_prototype`` effects per prototype (see the module docstring).

    Parameters
    ----------
    predictors : Predictor or list of them
        One model for all prototypes, or one per prototype (e.g. with its measured dimensions).
    measured : list of Measured
        One modal table per prototype, modes in the same order.
    """
    measured = list(measured)
    preds = list(predictors) if isinstance(predictors, (list, tuple)) else [predictors] * len(measured)
    if len(preds) != len(measured) or not measured:
        raise InvalidRequestError(f"{len(measured)} measured tables for {len(preds)} predictors", key="prototypes")
    if set(shared) & set(per_prototype):
        raise InvalidRequestError(f"{sorted(set(shared) & set(per_prototype))} both shared and per prototype",
                                  key="effects")
    fit_idx = np.arange(len(measured[0].f_hz)) if fit_idx is None else np.asarray(fit_idx)
    hold_idx = np.asarray(hold_idx, dtype=int)
    ps, pp = _params(shared), _params(per_prototype)
    names = tuple(shared) + tuple(per_prototype)
    P = len(measured)

    def split(u):
        us, up = u[:len(ps)], u[len(ps):].reshape(P, len(pp))
        common = _values(ps, us)
        return [{**common, **_values(pp, up[i])} for i in range(P)]

    def tables(u):
        return [pr.predict([(REGISTRY[n], vals[n]) for n in names]) for pr, vals in zip(preds, split(u))]

    def res(u):
        return np.concatenate([_residuals(t, m, fit_idx) for t, m in zip(tables(u), measured)])

    u0 = _start(preds, measured, names, ps, pp, fit_idx, scan)
    sol = optimize.least_squares(res, u0, bounds=(0.0, 1.0), diff_step=1e-3, max_nfev=200)
    tabs = tables(sol.x)
    r = res(sol.x)
    k = len(ps) + P * len(pp)
    chi2 = float(np.sum(r ** 2))
    vals = split(sol.x)
    nominal = [pr.predict([]) for pr in preds]
    labels = [f"{e.name}.{p.name}" for e, p in ps] + [f"{e.name}.{p.name}[{i}]" for i in range(P) for e, p in pp]
    return MultiFit({n: vals[0][n] for n in shared}, [{n: v[n] for n in per_prototype} for v in vals], chi2, k,
                    r.size, chi2 + k * np.log(max(r.size, 1)),
                    [_ferr(t, m, fit_idx) for t, m in zip(tabs, measured)],
                    [_ferr(t, m, hold_idx) for t, m in zip(tabs, measured)],
                    [_ferr(t, m, fit_idx) for t, m in zip(nominal, measured)],
                    [_ferr(t, m, hold_idx) for t, m in zip(nominal, measured)],
                    [lab for lab, u in zip(labels, sol.x) if u < 1e-3 or u > 1 - 1e-3])


def _start(preds, measured, names, ps, pp, fit_idx, scan):
    """Separate fits per prototype: their mean for the shared parameters, each one for its own."""
    us, up = [], []
    for pr, m in zip(preds, measured):
        f = fit_candidate(pr, names, m, fit_idx, (), scan)
        u = [p.to_unit(f.values[e.name][p.name]) for e, p in ps + pp]
        us.append(u[:len(ps)])
        up.append(u[len(ps):])
    return np.clip(np.concatenate([np.mean(us, axis=0) if ps else [], np.ravel(up)]), 0.0, 1.0)
