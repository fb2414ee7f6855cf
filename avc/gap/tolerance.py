"""Monte Carlo over manufacturing tolerance: the spread of the first bending frequencies.

The three prototypes of the thesis were measured (Table 5): substrate and
patch thicknesses and the distance from the clamp to the patches differ from
prototype to prototype.  :class:`Tolerances` turns those measurements into a
distribution (per dimension, a normal law with the prototypes' mean and sample
standard deviation, truncated to the bounds of the matching effect of
:mod:`avc.gap.effects`) and, optionally, a clamp stiffness range (log-uniform
between the smallest and the largest clamp compliance fitted on the three
prototypes).  :func:`monte_carlo` draws samples, applies them as bounded
effects and predicts the first three bending frequencies with
:class:`~avc.gap.predict.Predictor`, through :func:`avc.parallel.sweep`.

Two scenarios share the same dimension draws: ``dimensions`` (the model's
clamp) and ``dimensions+clamp``.  The samples are solved on a coarse mesh
(:func:`coarse_overrides`); each scenario's centre is solved on the model's
own mesh as well and the coarse frequencies are scaled by the ratio there
(a multiplicative mesh correction), and ``check`` samples per scenario are
solved on both meshes to measure what is left of the mesh error.
:func:`compare_table8` sets the result beside Table 8, and each prototype is
also predicted from its own measured dimensions (and its own fitted clamp).

References
----------
Thesis, Section 2.5.2 (Table 5, measured dimensions of the prototypes) and
Section 3.3.1 (Table 8, natural frequencies of the prototypes, the ideal and
the adjusted model).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from avc.errors import InvalidRequestError
from avc.gap.effects import REGISTRY, apply_effects
from avc.gap.predict import Predictor
from avc.io.model import validate_model

#: Table 5 (mm), prototypes 1, 2, 3: (effect, parameter) -> measured values.
#: C = piezo thickness, E = aluminium thickness, F = distance from the clamp to the patches.
TABLE5_MM = {
    ("substrate_thickness", "thickness"): (1.03, 1.03, 1.04),
    ("patch_thickness", "thickness"): (0.53, 0.49, 0.48),
    ("patch_position", "offset"): (8.65, 8.05, 8.10),
}
#: Table 5, D = epoxy thickness (mm), prototypes 1, 2, 3: sampled by the tolerances of :func:`with_bond`.
TABLE5_EPOXY_MM = (0.07, 0.06, 0.08)
#: Clamp stiffness (N/m^3) of the ``clamp_compliance`` effect fitted on prototypes 1, 2, 3 (issue 10).
CLAMP_FITTED = (8.1e12, 2.2e13, 3.2e13)
#: Table 8: first three bending frequencies (Hz).
TABLE8_HZ = {
    "Prot. 1": (67.9, 489.5, 1163.9),
    "Prot. 2": (81.5, 514.4, 1307.5),
    "Prot. 3": (85.4, 516.5, 1374.3),
    "Adjusted": (82.3, 511.8, 1362.3),
    "Ideal": (98.5, 526.5, 1430.6),
}
PROTOTYPES = ("Prot. 1", "Prot. 2", "Prot. 3")
SCENARIOS = ("dimensions", "dimensions+clamp")
MODES = (("bending", 3),)


@dataclass(frozen=True)
class Tolerances:
    """Measured dimensions (SI) per (effect, parameter), a clamp stiffness range and a spread factor.

    ``spread_scale`` multiplies the dimensions' standard deviations (1 = the prototypes' spread).
    ``fixed`` completes effects with a parameter that is not sampled (the bond's modulus).
    """

    measured: dict = field(default_factory=lambda: {k: tuple(v * 1e-3 for v in vals)
                                                    for k, vals in TABLE5_MM.items()})
    clamp_range: tuple = (min(CLAMP_FITTED), max(CLAMP_FITTED))
    spread_scale: float = 1.0
    clamp_fitted: tuple = CLAMP_FITTED
    fixed: dict = field(default_factory=dict)    # (effect, parameter) -> value of an unsampled parameter

    def __post_init__(self):
        for effect, param in self.fixed:
            _param(effect, param)
        for (effect, param), values in self.measured.items():
            _param(effect, param)
            if len(values) < 2 or len(values) != len(self.clamp_fitted):
                raise InvalidRequestError(f"need at least two measurements for a spread, one per prototype "
                                          f"({len(self.clamp_fitted)} fitted clamps)", key=f"{effect}.{param}")
        lo, hi = self.clamp_range
        p = _param("clamp_compliance", "stiffness")
        if not (p.lo <= lo <= hi <= p.hi):
            raise InvalidRequestError(f"expected {p.lo:g} <= LO <= HI <= {p.hi:g} N/m^3, got {lo:g}, {hi:g}",
                                      key="clamp range")
        if not (math.isfinite(self.spread_scale) and self.spread_scale >= 0):
            raise InvalidRequestError(f"expected a finite factor >= 0, got {self.spread_scale:g}",
                                      key="spread scale")

    def centre(self, clamp: bool) -> dict:
        """The mean dimensions (and the clamp range's geometric mean) as a sample."""
        out = self._nest({k: float(np.mean(v)) for k, v in self.measured.items()})
        if clamp:
            out["clamp_compliance"] = {"stiffness": math.sqrt(self.clamp_range[0] * self.clamp_range[1])}
        return out

    def prototypes(self) -> dict:
        """Each prototype as a sample of each scenario: its measured dimensions (and its fitted clamp)."""
        dims = [self._nest({key: v[k] for key, v in self.measured.items()}) for k in range(len(self.clamp_fitted))]
        clamp = [{**d, "clamp_compliance": {"stiffness": k}} for d, k in zip(dims, self.clamp_fitted)]
        return {"dimensions": dims, "dimensions+clamp": clamp}

    def draw(self, n: int, seed: int) -> dict:
        """``n`` samples of each scenario; both share the dimension draws (common random numbers)."""
        dims_seed, clamp_seed = np.random.SeedSequence(seed).spawn(2)
        rng = np.random.default_rng(dims_seed)
        columns = {k: self._truncated_normal(k, v, n, rng) for k, v in sorted(self.measured.items())}
        lo, hi = np.log(self.clamp_range)
        stiffness = np.exp(lo + (hi - lo) * np.random.default_rng(clamp_seed).uniform(size=n))
        dims = [self._nest({k: float(c[i]) for k, c in columns.items()}) for i in range(n)]
        clamp = [{**d, "clamp_compliance": {"stiffness": float(s)}} for d, s in zip(dims, stiffness)]
        return {"dimensions": dims, "dimensions+clamp": clamp}

    def _nest(self, flat: dict) -> dict:
        out: dict = {}
        for (effect, param), value in {**self.fixed, **flat}.items():
            out.setdefault(effect, {})[param] = value
        return out

    def _truncated_normal(self, key, values, n, rng):
        p = _param(*key)
        mean, std = float(np.mean(values)), float(np.std(values, ddof=1)) * self.spread_scale
        x = mean + std * rng.standard_normal(n)
        while np.any(bad := (x < p.lo) | (x > p.hi)):       # reject outside the effect's physical bounds
            x[bad] = mean + std * rng.standard_normal(int(bad.sum()))
        return x


def with_bond(tol: Tolerances, modulus: float | None = None) -> Tolerances:
    """``tol`` with Table 5's epoxy thickness (D) sampled as the ``bond_layer`` effect (modulus fixed,
    the effect's nominal 3 GPa by default)."""
    E = _param("bond_layer", "E").nominal if modulus is None else modulus
    measured = {**tol.measured, ("bond_layer", "thickness"): tuple(v * 1e-3 for v in TABLE5_EPOXY_MM)}
    return Tolerances(measured, tol.clamp_range, tol.spread_scale, tol.clamp_fitted,
                      {**tol.fixed, ("bond_layer", "E"): E})


def _param(effect: str, param: str):
    if effect not in REGISTRY:
        raise InvalidRequestError(f"unknown effect; expected one of {', '.join(REGISTRY)}", key=effect)
    for p in REGISTRY[effect].params:
        if p.name == param:
            return p
    raise InvalidRequestError("unknown parameter of this effect", key=f"{effect}.{param}")


def effects_of(sample: dict) -> list:
    """``{effect: {param: value}}`` as the (Effect, values) list of :meth:`Predictor.predict`.

    The bond layer goes last: the substrate thickness puts the grounded planes on the substrate's
    faces, and the bond then moves them out by its thickness onto the patches.
    """
    return [(REGISTRY[name], sample[name]) for name in sorted(sample, key=lambda name: name == "bond_layer")]


def coarse_overrides(spec: dict, max_span: float = 0.04, nx: int = 2, element: str = "B4") -> tuple:
    """Model overrides for a coarse mesh of a validated model ``spec``.

    Keeps the beam's ends and every layer's start and end along y (so that
    the patches stay element boundaries, as :func:`avc.gap.effects` needs),
    splits longer spans into equal elements of at most ``max_span`` (m), and
    uses ``nx`` section elements per layer and ``element`` beam elements.
    """
    beam = spec["beam"]
    ends = [beam["breaks"][0], beam["breaks"][-1]] if beam["breaks"] else [0.0, beam["length"]]
    keep = set(ends) | {y for la in spec["layers"] if la.get("y") for y in la["y"] if ends[0] < y < ends[1]}
    pts = sorted(keep)
    breaks = []
    for a, b in itertools.pairwise(pts):
        k = max(1, math.ceil((b - a) / max_span - 1e-9))
        breaks.extend(a + (b - a) * i / k for i in range(k))
    breaks.append(pts[-1])
    return (("beam.breaks", [round(b, 12) for b in breaks]), ("section.nx", nx), ("beam.element", element))


_PREDICTORS: dict = {}


@dataclass(frozen=True)
class Evaluate:
    """Picklable sweep function: ``(mesh, sample) -> first three bending frequencies (Hz)``.

    ``mesh`` is ``"model"`` (the model file's mesh with ``overrides``) or
    ``"coarse"`` (``overrides`` followed by ``coarse``).  One Predictor per
    mesh and worker process.
    """

    model: str
    overrides: tuple
    coarse: tuple = ()

    def predictor(self, mesh: str) -> Predictor:
        overrides = self.overrides + (self.coarse if mesh == "coarse" else ())
        key = (self.model, repr(overrides))
        if key not in _PREDICTORS:
            _PREDICTORS[key] = Predictor(self.model, overrides, modes=MODES)
        return _PREDICTORS[key]

    def __call__(self, item) -> np.ndarray:
        mesh, sample = item
        return self.predictor(mesh).predict(effects_of(sample)).f_hz


@dataclass
class Scenario:
    """Samples and predicted frequencies of one scenario."""

    name: str
    samples: list
    f_hz: np.ndarray                  # (n, 3), mesh-corrected
    mesh_ratio: np.ndarray            # model mesh / coarse mesh at the centre (ones on the model mesh)
    check_error: np.ndarray | None    # largest |corrected coarse / model mesh - 1| per mode over the checks

    def stats(self) -> dict:
        f = self.f_hz
        return {"mean": f.mean(0).tolist(), "std": f.std(0, ddof=1).tolist(),
                "p5": np.percentile(f, 5, axis=0).tolist(), "p95": np.percentile(f, 95, axis=0).tolist(),
                "min": f.min(0).tolist(), "max": f.max(0).tolist()}


@dataclass
class MonteCarlo:
    """The scenarios of a run and each prototype's prediction from its own Table 5 dimensions."""

    scenarios: dict                   # name -> Scenario
    prototypes: dict                  # scenario name -> (n_prototypes, 3) frequencies on the model's mesh


def monte_carlo(model, n_samples: int, seed: int = 0, overrides=(), tolerances: Tolerances | None = None,
                scenarios=SCENARIOS, coarse: bool = True, check: int = 2, n_workers=None, scheduler=None,
                progress: bool | None = None) -> MonteCarlo:
    """Sample ``tolerances`` and predict the first three bending frequencies.

    ``coarse=False`` solves every sample on the model's own mesh (no correction, no checks).  With
    ``scheduler``, the workers read the model file at its absolute path here.

    References
    ----------
    Thesis Table 5 (the measured dimensions sampled) and Table 8 (compared by :func:`compare_table8`).
    """
    from avc.parallel import sweep
    tol = tolerances or Tolerances()
    if n_samples < 2:
        raise InvalidRequestError(f"expected at least 2 samples, got {n_samples}", key="samples")
    unknown = set(scenarios) - set(SCENARIOS)
    if unknown or not scenarios:
        raise InvalidRequestError(f"expected scenarios among {', '.join(SCENARIOS)}", key="scenarios")
    check = min(max(check, 0), n_samples) if coarse else 0
    ev = Evaluate(str(model), tuple(overrides))
    base = ev.predictor("model")
    coarse_mesh = coarse_overrides(validate_model(base.raw, file=base.path))
    ev = Evaluate(str(base.path.resolve()), ev.overrides, coarse_mesh)   # workers read the model at this path
    drawn, protos = tol.draw(n_samples, seed), tol.prototypes()
    for name in scenarios:                        # bad effects or values fail here, before any solve
        for sample in [tol.centre(name != "dimensions"), *protos[name]]:
            validate_model(apply_effects(base.raw, effects_of(sample)), file=base.path)
    items = []
    for name in scenarios:                        # the slow model-mesh solves first
        centre = tol.centre(name != "dimensions")
        items += [("model", s) for s in protos[name]]
        if coarse:
            items += [("model", centre), ("coarse", centre)] + [("model", s) for s in drawn[name][:check]]
        items += [("coarse" if coarse else "model", s) for s in drawn[name]]
    out = sweep(ev, items, scheduler=scheduler, n_workers=n_workers, progress=progress, desc="tolerance")
    return _collect(scenarios, drawn, len(tol.clamp_fitted), np.array(out), coarse, check)


def _collect(names, drawn, n_protos, f, coarse, check) -> MonteCarlo:
    result, protos, pos = {}, {}, 0
    for name in names:
        n = len(drawn[name])
        protos[name], pos = f[pos:pos + n_protos], pos + n_protos
        if coarse:
            ratio = f[pos] / f[pos + 1]
            checks, pos = f[pos + 2:pos + 2 + check], pos + 2 + check
        else:
            ratio, checks = np.ones(f.shape[1]), None
        fs = f[pos:pos + n] * ratio
        err = np.max(np.abs(fs[:check] / checks - 1), axis=0) if coarse and check else None
        result[name] = Scenario(name, drawn[name], fs, ratio, err)
        pos += n
    return MonteCarlo(result, protos)


def compare_table8(scenario: Scenario) -> dict:
    """Each Table 8 row against the scenario's spread: inside the 5-95 % range, percentile, z-score.

    Also the prototypes' own scatter (sample std and min-max per mode) beside the simulated one.
    """
    s = scenario.stats()
    f = scenario.f_hz
    rows = {}
    for label, hz in TABLE8_HZ.items():
        hz = np.asarray(hz)
        rows[label] = {"f_hz": hz.tolist(),
                       "inside_5_95": ((hz >= s["p5"]) & (hz <= s["p95"])).tolist(),
                       "percentile": [float(np.mean(f[:, j] <= hz[j]) * 100) for j in range(hz.size)],
                       "z": ((hz - np.array(s["mean"])) / np.array(s["std"])).tolist()}
    prot = np.array([TABLE8_HZ[p] for p in PROTOTYPES])
    scatter = {"std": prot.std(0, ddof=1).tolist(), "min": prot.min(0).tolist(), "max": prot.max(0).tolist()}
    covered = all(all(rows[p]["inside_5_95"]) for p in PROTOTYPES)
    return {"rows": rows, "prototype_scatter": scatter, "covers_all_prototypes": covered,
            "std_ratio": (np.array(s["std"]) / np.array(scatter["std"])).tolist()}


def summary(result: MonteCarlo, tolerances: Tolerances, seed: int) -> dict:
    """A JSON-ready summary: inputs, spreads, mesh checks, the Table 8 comparison and each prototype's
    prediction from its own dimensions, per scenario."""
    out = {"seed": seed, "modes": ["bending 1", "bending 2", "bending 3"],
           "tolerances": {"measured_m": {f"{e}.{p}": list(v) for (e, p), v in tolerances.measured.items()},
                          "clamp_range_N_m3": list(tolerances.clamp_range),
                          "clamp_fitted_N_m3": list(tolerances.clamp_fitted),
                          "fixed": {f"{e}.{p}": v for (e, p), v in tolerances.fixed.items()},
                          "spread_scale": tolerances.spread_scale},
           "scenarios": {}}
    for name, sc in result.scenarios.items():
        out["scenarios"][name] = {
            "samples": len(sc.samples), "stats_hz": sc.stats(), "mesh_ratio": sc.mesh_ratio.tolist(),
            "mesh_check_max_rel_error": None if sc.check_error is None else sc.check_error.tolist(),
            "table8": compare_table8(sc),
            "prototypes_as_measured_hz": dict(zip(PROTOTYPES, result.prototypes[name].tolist()))}
    return out
