"""Gap sweeps on dask: candidate fits, surrogate builds and blind cases through :func:`avc.parallel.sweep`.

Every task is a picklable top-level function of one item, so the same code runs
in this process (``n_workers=0``), on a local cluster (default) or on a
cluster given by its scheduler address; progress is shown while results arrive (by the rule of
:mod:`avc.progress`: ``progress=None`` when stderr is a terminal, ``AVC_QUIET=1`` silences it).

    base, ranked = rank_parallel(Predictor("models/thesis_plate.toml"), measured, n_workers=2)
    run = run_blind(surrogate, truth, plan(20, 10, 1, seed=7, names=names), fit_idx, hold_idx)
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from avc.gap.attribution import fit_candidate, flag_and_sort, nominal
from avc.gap.blind import diagnose, draw, score, summary
from avc.gap.effects import REGISTRY
from avc.parallel import sweep


def mapper(scheduler: str | None = None, n_workers: int | None = None, progress: bool | None = None,
           desc: str = "gap"):
    """A ``map(fn, items)`` running through :func:`avc.parallel.sweep` with these options."""
    return functools.partial(_map, scheduler=scheduler, n_workers=n_workers, progress=progress, desc=desc)


def _map(fn, items, scheduler, n_workers, progress, desc):
    return sweep(fn, items, scheduler=scheduler, n_workers=n_workers, progress=progress, desc=desc)


def default_candidates(measured) -> list:
    kinds = getattr(measured, "kinds", ("structure", "damping") if measured.zeta is not None else ("structure",))
    return [(name,) for name, e in REGISTRY.items() if e.kind in kinds]


def _fit(task):
    predictor, names, measured, fit_idx, hold_idx = task
    return fit_candidate(predictor, names, measured, fit_idx, hold_idx)


def rank_parallel(predictor, measured, candidates=None, fit_idx=None, hold_idx=(), alpha: float = 0.01,
                  scheduler=None, n_workers=None, progress=None):
    """:func:`avc.gap.attribution.rank` with one sweep item per candidate fit."""
    fit_idx = np.arange(len(measured.f_hz)) if fit_idx is None else np.asarray(fit_idx)
    hold_idx = np.asarray(hold_idx, dtype=int)
    candidates = candidates or default_candidates(measured)
    base = nominal(predictor, measured, fit_idx, hold_idx)
    fits = sweep(_fit, [(predictor, tuple(c), measured, fit_idx, hold_idx) for c in candidates],
                 scheduler=scheduler, n_workers=n_workers, progress=progress, desc="candidates")
    return base, flag_and_sort(base, fits, alpha)


@dataclass
class BlindRun:
    """Cases, their diagnoses and scores, and the summary of :func:`avc.gap.blind.summary`."""

    cases: list
    diagnoses: list
    scores: list
    summary: dict

    def to_dict(self) -> dict:
        rows = []
        for c, d, s in zip(self.cases, self.diagnoses, self.scores):
            rows.append({"index": c.index, "name": c.name, "kind": c.kind, "truth": c.hidden, "expected": [list(r) for r in c.expected],
                         "visibility": c.visibility,
                         "measured_hz": c.measured.f_hz.tolist(), "sigma_f": c.measured.sigma_f,
                         "diagnosis": d.to_dict(), "score": s})
        return {"summary": self.summary, "cases": rows}


def _draw(task):
    truth, spec, noise, sigma_f = task
    return draw(truth, spec, noise, sigma_f)


def _diagnose(task):
    predictor, case, fit_idx, hold_idx, candidates = task
    return diagnose(predictor, case.measured, fit_idx, hold_idx, candidates)


def run_cases(predictor, cases, splits, candidates, sigma_model=None, scheduler=None, n_workers=None,
              progress=None) -> BlindRun:
    """Diagnose given blind ``cases`` (e.g. :func:`avc.gap.blind.solid_cases`) on ``predictor`` as one sweep.

    ``splits`` maps a case kind to its ``(fit_idx, hold_idx)``; ``sigma_model`` (relative, per mode) is
    the diagnosis model's form error, set on every case's measurement.
    """
    for c in cases:
        c.measured.sigma_model = None if sigma_model is None else np.asarray(sigma_model, float)
    opts = {"scheduler": scheduler, "n_workers": n_workers, "progress": progress}
    diags = sweep(_diagnose, [(predictor, c, *splits[c.kind], candidates) for c in cases], desc="diagnoses", **opts)
    scores = [score(c, d) for c, d in zip(cases, diags)]
    return BlindRun(cases, diags, scores, summary(cases, scores))


def run_blind(predictor, truth, specs, fit_idx, hold_idx, candidates=None, noise: float = 0.002,
              sigma_f: float = 0.005, splits=None, scheduler=None, n_workers=None, progress=None) -> BlindRun:
    """Draw the cases of ``specs`` from ``truth`` and diagnose each on ``predictor``, both as sweeps.

    ``candidates`` default to every structural effect of the registry; ``splits`` maps a case kind to
    its own ``(fit_idx, hold_idx)`` (e.g. two-effect cases fitted on every mode).
    """
    splits = {**{k: (fit_idx, hold_idx) for k in ("single", "pair", "noise")}, **(splits or {})}
    candidates = candidates or [(n,) for n, e in REGISTRY.items() if e.kind == "structure"]
    opts = {"scheduler": scheduler, "n_workers": n_workers, "progress": progress}
    cases = sweep(_draw, [(truth, s, noise, sigma_f) for s in specs], desc="blind cases", **opts)
    diags = sweep(_diagnose, [(predictor, c, *splits[c.kind], candidates) for c in cases], desc="diagnoses", **opts)
    scores = [score(c, d) for c, d in zip(cases, diags)]
    return BlindRun(cases, diags, scores, summary(cases, scores))
