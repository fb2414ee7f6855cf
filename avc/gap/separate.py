"""Identifiability: which candidates the data cannot tell apart, and what measurement would.

Two fitted candidates A and B are *confounded* on the given data when both
explain them about equally well and predict the same values there:

* their BIC differ by less than :data:`BIC_MARGIN` (6: "strong" evidence in
  Kass and Raftery's scale starts there), and
* their predictions on the fit and held-out modes differ, RMS over the modes,
  by less than one total standard deviation (measurement and model form).

For a confounded pair, :func:`separating_measurements` evaluates both fitted
models on a catalogue of observables the data do not contain -- the model's
first :data:`CATALOGUE` modes of every kind in each electrical condition
(short, open, as wired; the open and short frequencies of a bending mode give
its effective coupling k_eff^2 = (f_open^2 - f_short^2) / f_open^2) -- and
names those where A and B differ most, in units of the uncertainty such a
measurement would have (the table's median measurement sigma and the model's
median form sigma).  The diagnosis then reports "A or B" rather than picking
one silently.

References
----------
R. E. Kass and A. E. Raftery, Bayes factors, JASA 90 (1995) 773-795 (BIC
differences); thesis Section 3.3.3 (resonance-antiresonance spacing as a
measure of coupling).
"""

from __future__ import annotations

import copy

import numpy as np

from avc.cuf.structure import build_structure
from avc.gap.effects import REGISTRY
from avc.gap.predict import CONDITIONS, MissingModeError, Mode, label
from avc.io.model import validate_model

BIC_MARGIN = 6.0
CATALOGUE = 8


def _effects(r):
    return [(REGISTRY[n], r.values[n]) for n in r.candidate]


def confounded(predictor, meas, idx, ranked, top: int = 4) -> list[tuple]:
    """Pairs (A, B) among the ``top`` ranked fits (A the better) that the data cannot separate."""
    fits = [r for r in ranked[:top] if np.isfinite(r.score)]
    sigma = meas.sigma()[idx]
    preds = {}
    for r in fits:
        try:
            preds[r.candidate] = predictor.predict(_effects(r)).f_hz[idx]
        except MissingModeError:
            continue
    out = []
    for i, a in enumerate(fits):
        for b in fits[i + 1:]:
            if a.candidate not in preds or b.candidate not in preds or b.score - a.score >= BIC_MARGIN:
                continue
            d = (preds[a.candidate] - preds[b.candidate]) / (sigma * meas.f_hz[idx])
            if np.sqrt(np.mean(d ** 2)) < 1.0:
                out.append((a, b))
    return out


def catalogue_labels(fem, condition: str, n: int = CATALOGUE) -> list:
    """Labels of the nominal model's first ``n`` modes in ``condition``."""
    s = build_structure(validate_model(copy.deepcopy(fem.raw), file=fem.path))
    kinds = s.modal(n, electrodes=CONDITIONS[condition]).kinds
    count: dict = {}
    labels = []
    for k in kinds:
        count[k] = count.get(k, 0) + 1
        labels.append(Mode(k, count[k]))
    return labels


def separating_measurements(fem, a, b, meas, sigma_model, n_best: int = 3) -> list[dict]:
    """Observables where the fitted A and B differ most, in units of a measurement's uncertainty.

    ``fem`` is a :class:`~avc.gap.predict.Predictor` of the diagnosis model (its ``with_`` gives other
    modes and conditions); returns dicts with the condition, the mode, both predictions (Hz), their
    relative difference and that difference over the expected uncertainty.
    """
    s_meas = float(np.median(np.broadcast_to(np.asarray(meas.sigma_f, float), meas.f_hz.shape)))
    s_model = float(np.median(sigma_model)) if sigma_model is not None else 0.0
    sigma = float(np.hypot(s_meas, s_model))
    measured = {(meas.electrodes, lab) for lab in (meas.labels or [])}
    rows = []
    for cond in CONDITIONS:
        modes = [m for m in catalogue_labels(fem, cond) if (cond, label(m)) not in measured]
        if not modes:
            continue
        p = fem.with_(modes=modes, electrodes=cond)
        try:
            fa, fb = p.predict(_effects(a)).f_hz, p.predict(_effects(b)).f_hz
        except MissingModeError:
            continue
        for m, x, y in zip(modes, fa, fb):
            rel = float(x / y - 1)
            rows.append({"electrodes": cond, "mode": label(m), "f_a_hz": float(x), "f_b_hz": float(y),
                         "difference": rel, "z": abs(rel) / sigma})
    rows.sort(key=lambda r: -r["z"])
    return rows[:n_best]


def alternatives(predictor, meas, fit_idx, hold_idx, claimed, pool, scan: int = 5) -> dict:
    """For each effect E of the ``claimed`` fit, the candidates X of ``pool`` that explain the data as well
    in its place: the combination with X instead of E scores within :data:`BIC_MARGIN` of the claimed one.
    Returns ``{E: [(X, score), ...]}`` (best first): what the claim cannot exclude."""
    from avc.gap.attribution import fit_candidate
    out = {}
    names = list(claimed.candidate)
    for i, e in enumerate(names):
        rows = []
        for x in pool:
            if x in names:
                continue
            r = fit_candidate(predictor, tuple(names[:i] + [x] + names[i + 1:]), meas, fit_idx, hold_idx, scan)
            if r.score - claimed.score < BIC_MARGIN:
                rows.append((x, float(r.score)))
        out[e] = sorted(rows, key=lambda t: t[1])
    return out
