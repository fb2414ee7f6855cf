"""Surrogates of the modal table over each candidate's parameter box.

Fitting a candidate calls the FEM a few hundred times; a blind suite of tens
of cases would call it thousands of times.  :class:`SurrogatePredictor`
replaces, for each structural effect, the map from its parameters (in the
unit box) to the relative frequency change by a tensor Chebyshev interpolant
built once from ``order`` points per parameter (``order**k`` FEM solves, through
``mapper(fn, items)`` when given, e.g. :func:`avc.parallel.sweep` on dask),
and combines several effects multiplicatively (interactions neglected:
their cost shows up as model-form error, which the blind tests include).
With ``reference`` (a finer model) the ratios multiply that model's nominal
table instead of the base's: the coarse mesh supplies only the relative changes.
:meth:`SurrogatePredictor.accuracy` measures the interpolation error against
the FEM at random points.  :func:`cached` stores the interpolants in a file
keyed by a fingerprint of everything they depend on (the model file with its
overrides, the modes, the electrical condition, each candidate's box, the
orders) and rebuilds them when any of it changes.
"""

from __future__ import annotations

import functools
import itertools

import numpy as np
from numpy.polynomial import chebyshev as cheb

from avc.errors import NumericalError, SingularMatrixError
from avc.gap.effects import REGISTRY
from avc.gap.predict import MissingModeError, ModalTable


class SurrogatePredictor:
    """The :class:`~avc.gap.predict.Predictor` interface, on interpolants of ``base``."""

    def __init__(self, base, effects=None, order: int = 11, order_2d: int = 7, mapper=None, reference=None,
                 _models=None):
        self.base = base
        self.labels = base.labels
        self.damping = base.damping
        self.f_base = base.predict([]).f_hz
        # the nominal table the ratios multiply: the base's, or a finer model's (bias-corrected surrogate)
        self.f0 = self.f_base if reference is None else reference.predict([]).f_hz
        names = effects or [n for n, e in REGISTRY.items() if e.kind == "structure"]
        self.names = list(names)
        if _models is not None:           # restored by :func:`cached`
            self.models, self.dropped = _models, {}
            return
        plan = []
        for name in names:
            e = REGISTRY[name]
            q = order if len(e.params) == 1 else order_2d
            nodes = np.cos(np.pi * (np.arange(q) + 0.5) / q)[::-1]          # Chebyshev points in (-1, 1)
            plan.append((name, q, np.array(list(itertools.product(nodes, repeat=len(e.params))))))
        tasks = [(name, (g + 1) / 2) for name, _q, grid in plan for g in grid]
        solved = iter((mapper or _serial)(functools.partial(_solve, base), tasks))
        self.models = {}
        self.dropped = {}
        for name, q, grid in plan:
            ratios = np.array([next(solved) / self.f_base for _ in grid])
            ok = np.all(np.isfinite(ratios), axis=1)          # nodes where the model lost a mode: left out
            if ok.sum() < 0.75 * len(grid):
                raise NumericalError(f"surrogate of {name}: the model loses a requested mode (or cannot be solved) at "
                                     f"{np.sum(~ok)} of "
                                     f"{len(grid)} nodes of the candidate's box; diagnose on the FEM instead")
            V = self._vander(grid[ok], q, grid.shape[1])
            coef, *_ = np.linalg.lstsq(V, np.log(ratios[ok]), rcond=None)
            self.models[name] = (q, coef)
            self.dropped[name] = int(np.sum(~ok))

    def _true(self, e, u):
        return _solve(self.base, (e.name, u))

    @staticmethod
    def _vander(x, q, k):
        if k == 1:
            return cheb.chebvander(x[:, 0], q - 1)
        return cheb.chebvander2d(x[:, 0], x[:, 1], [q - 1, q - 1])

    def ratio(self, e, values) -> np.ndarray:
        q, coef = self.models[e.name]
        values = e.complete(values)
        u = np.array([[p.to_unit(values[p.name]) * 2 - 1 for p in e.params]])
        return np.exp(self._vander(u, q, len(e.params)) @ coef)[0]

    def predict(self, effects=()) -> ModalTable:
        f = self.f0.copy()
        alpha, beta = self.damping
        for e, v in effects:
            if e.kind == "damping":
                alpha, beta = v["alpha"], v["beta"]
            else:
                f = f * self.ratio(e, v)
        w = 2 * np.pi * f
        return ModalTable(f, (alpha / w + beta * w) / 2, self.labels)

    def accuracy(self, n: int = 3, seed: int = 0) -> dict:
        """Largest relative frequency error of each effect's interpolant at ``n`` random points."""
        rng = np.random.default_rng(seed)
        out = {}
        for name in self.models:
            e = REGISTRY[name]
            errs = []
            for _ in range(n):
                u = rng.uniform(0, 1, len(e.params))
                values = {p.name: p.from_unit(float(ui)) for p, ui in zip(e.params, u)}
                errs.append(np.max(np.abs(self.ratio(e, values) * self.f_base / self._true(e, u) - 1)))
            out[name] = float(np.nanmax(errs)) if np.any(np.isfinite(errs)) else float("nan")
        return out


def _serial(fn, items):
    return [fn(item) for item in items]


def _solve(base, task):
    """The FEM frequencies with effect ``name`` at unit-box point ``u`` (picklable for parallel sweeps);
    NaN where the model loses a requested mode or cannot be solved accurately."""
    name, u = task
    e = REGISTRY[name]
    values = {p.name: p.from_unit(float(ui)) for p, ui in zip(e.params, u)}
    try:
        return base.predict([(e, values)]).f_hz
    except (MissingModeError, SingularMatrixError):
        return np.full(len(base.labels), np.nan)


def fingerprint(base, names, order: int = 11, order_2d: int = 7) -> str:
    """A hash of everything a surrogate of ``base`` over ``names`` depends on."""
    import hashlib
    import json
    boxes = {n: [[p.name, p.lo, p.hi, p.log] for p in REGISTRY[n].params] for n in names}
    key = {"raw": base.raw, "labels": base.labels, "electrodes": getattr(base, "electrodes", ""),
           "n_modes": getattr(base, "n_modes", None), "boxes": boxes, "order": [order, order_2d], "version": 1}
    return hashlib.sha256(json.dumps(key, sort_keys=True, default=str).encode()).hexdigest()


def cached(base, names, path, order: int = 11, order_2d: int = 7, mapper=None, progress=None) -> SurrogatePredictor:
    """The surrogate of ``base`` over ``names`` from ``path`` when its fingerprint matches, else built
    (``mapper`` as for :class:`SurrogatePredictor`) and written there."""
    from pathlib import Path

    from avc.io.files import atomic_path
    path = Path(path)
    fp = fingerprint(base, names, order, order_2d)
    if path.is_file():
        with np.load(path, allow_pickle=False) as data:
            if str(data["fingerprint"]) == fp:
                models = {n: (int(data[f"{n}.q"]), data[f"{n}.coef"]) for n in names}
                return SurrogatePredictor(base, names, order, order_2d, _models=models)
    from avc.progress import messages
    messages(progress)(f"building surrogates of {len(names)} candidates ({path.name} absent or stale)")
    s = SurrogatePredictor(base, names, order, order_2d, mapper=mapper)
    arrays = {"fingerprint": np.array(fp)}
    for n, (q, coef) in s.models.items():
        arrays[f"{n}.q"], arrays[f"{n}.coef"] = np.array(q), coef
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)
    return s
