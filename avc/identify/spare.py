"""Spare poles of an over-modelled fit: their limits, detection and the bounded start.

A model with more poles than the data determine has pole groups (a pair or a
real pole) that the fit does not need.  The least-squares objective is flat
along them and its infimum often lies on the edge of the parameter space:
spare poles run off to infinity or to zero (emulating a direct term or an
integrator), an undamped pair fits one noisy point between two frequencies
of the grid, or two real poles merge with opposite, growing residues.  The
second phase of the refinement (:func:`avc.identify.refine.refine`) keeps
every pole inside the :class:`Limits` and starts from :func:`bounded_start`;
:func:`redundant_groups` names the groups the data do not need (removing one
and refitting the numerators at most doubles the objective).

References
----------
.. [1] L. Ljung, *System Identification: Theory for the User*, 2nd ed.,
   Prentice Hall, 1999, Section 16.6 (over-parameterised models, pole-zero
   cancellations).
.. [2] Thesis, Section 2.3.2, eqs. 2.74 and 2.75 (the objective).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from avc.identify.rational import SectionModel, evaluate, fit_numerators, model_poles

#: Largest pole magnitude in units of the highest data frequency, and smallest in units of
#: the lowest (at least a thousandth of the highest).
POLE_LIMIT = 1e3
#: Damping floor as a fraction of the median relative frequency step: a resonance whose
#: half-power band ``2 zeta omega`` is a tenth of the grid step is not resolved by the data.
ZETA_FLOOR = 0.05
#: A pole group is redundant when removing it (numerators refitted) at most multiplies the
#: weighted squared error by this factor; removing a mode the data show multiplies it by
#: 100-5000 on the test and benchmark cases.
REDUNDANT_RATIO = 2.0


@dataclass(frozen=True)
class Limits:
    """Pole magnitudes ``[w_lo, w_hi]`` and damping floor ``zeta_min`` (scaled units)."""

    w_lo: float
    w_hi: float
    zeta_min: float

    @classmethod
    def of(cls, w):
        """Limits for the scaled, increasing frequencies ``w`` of a fit."""
        w = np.asarray(w, float)
        steps = np.diff(w) / w[1:] if len(w) > 1 else np.array([1.0])
        return cls(max(w.min(), 1e-3 * w.max()) / POLE_LIMIT, POLE_LIMIT * w.max(),
                   ZETA_FLOOR * float(np.median(steps)))


def objective(model: SectionModel, s, y, weight) -> float:
    """Weighted squared error ``sum_k |W (y - G)|^2`` of eq. 2.74 over every input."""
    return float(np.sum(np.abs(weight * (y - evaluate(model, s))) ** 2))


def groups(model: SectionModel):
    """Pole groups: ``('pair', j)`` for each section, ``('real', k)`` for each real pole."""
    return [("pair", j) for j in range(len(model.omega))] + \
        [("real", k) for k in range(len(model.lam))]


def without(model: SectionModel, group, s, y, weight) -> SectionModel | None:
    """The model without one pole group, numerators refitted (same relative degree)."""
    kind, j = group
    sigma, omega, lam = model.sigma, model.omega, model.lam
    if kind == "pair":
        sigma, omega, removed = np.delete(sigma, j), np.delete(omega, j), 2
    else:
        lam, removed = np.delete(lam, j), 1
    n_poles = 2 * len(omega) + len(lam)
    if n_poles == 0:
        return None
    n_zeros = n_poles if model.has_direct else max(min(model.n_zeros - removed, n_poles - 1), 0)
    return fit_numerators(s, y, weight, sigma, omega, lam, n_zeros)


def removal_ratios(model: SectionModel, s, y, weight):
    """``(group, ratio)``: the objective without each group over the objective with it."""
    base = objective(model, s, y, weight)
    out = []
    with np.errstate(all="ignore"):
        for group in groups(model):
            reduced = without(model, group, s, y, weight)
            value = np.inf if reduced is None else objective(reduced, s, y, weight)
            ratio = value / base if base > 0 else (1.0 if value <= 0 else np.inf)
            out.append((group, float(ratio) if np.isfinite(ratio) else np.inf))
    return out


def redundant_groups(model: SectionModel, s, y, weight):
    """Groups whose removal at most multiplies the objective by :data:`REDUNDANT_RATIO`."""
    return [g for g, ratio in removal_ratios(model, s, y, weight) if ratio <= REDUNDANT_RATIO]


def group_poles(model: SectionModel, group):
    """The poles of one group (scaled units)."""
    kind, j = group
    if kind == "real":
        return np.array([-model.lam[j] + 0j])
    return np.roots([1.0, 2 * model.sigma[j], model.omega[j] ** 2]).astype(complex)


def outside(model: SectionModel, limits: Limits) -> bool:
    """True if a pole lies beyond the magnitude limits (or is not finite)."""
    mag = np.abs(model_poles(model))
    return bool(np.any(~np.isfinite(mag)) or np.any(mag > limits.w_hi) or
                np.any(mag < limits.w_lo))


def degenerate(model: SectionModel, limits: Limits, s, y, weight) -> bool:
    """True if a converged fit has a pole beyond the limits or a redundant pair below the floor.

    A pair lighter than the floor that the data need (its removal raises the
    objective) is a real, lightly damped mode and is kept.
    """
    if outside(model, limits):
        return True
    light = np.flatnonzero(model.sigma < limits.zeta_min * np.abs(model.omega))
    if not light.size:
        return False
    spare = redundant_groups(model, s, y, weight)
    return any(("pair", int(j)) in spare for j in light)


def bounded_start(model: SectionModel, s, y, weight, limits: Limits) -> SectionModel:
    """Start of the bounded refinement: real poles paired, poles inside the limits.

    Real poles are joined two by two into sections (two real poles that merge
    are then a critically damped section, not two terms with opposite, growing
    residues), magnitudes beyond the limits are brought inside (distinct
    values, so that no two poles coincide), damping ratios raised to twice
    the floor, and the numerators refitted.
    """
    lam = np.sort(_inside(np.abs(model.lam), limits))
    n_join = len(lam) // 2 * 2
    omega = np.concatenate([_inside(np.abs(model.omega), limits),
                            np.sqrt(lam[0:n_join:2] * lam[1:n_join:2])])
    sigma = np.concatenate([model.sigma, (lam[0:n_join:2] + lam[1:n_join:2]) / 2])
    sigma = np.clip(sigma, 2 * limits.zeta_min * omega, limits.w_hi / 2)
    sigma = np.minimum(sigma, omega * omega / (4 * limits.w_lo))
    return fit_numerators(s, y, weight, sigma, omega, lam[n_join:], model.n_zeros)


def _inside(values, limits: Limits):
    """Magnitudes beyond the limits replaced by ``w_hi / 2^k`` or ``w_lo 2^k`` (k = 1, 2, ...)."""
    out = np.array(values, float)
    out[~np.isfinite(out)] = np.inf
    high = np.flatnonzero(out > limits.w_hi / 2)
    out[high[np.argsort(-out[high])]] = limits.w_hi / 2.0 ** np.arange(1, len(high) + 1)
    low = np.flatnonzero(out < 2 * limits.w_lo)
    out[low[np.argsort(out[low])]] = limits.w_lo * 2.0 ** np.arange(1, len(low) + 1)
    return out
