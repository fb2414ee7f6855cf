"""Blind cases: hidden effects drawn at random, synthetic measurements, diagnosis scored.

A case hides zero, one or two effects in the *truth* model (a model-form
difference from the diagnosing model: another mesh or expansion of the same
file), takes its modal table, adds relative Gaussian noise, and hands only the
measured table to :func:`diagnose`, which ranks every candidate and runs
forward selection.  :func:`draw_case` picks parameter values uniformly in the
effects' boxes and keeps a draw only if it is *visible*: the mean relative
frequency change is at least ``visibility`` times the noise level (for two
hidden effects: each of them alone, too), so the magnitudes range from barely
visible to large.  Each case has its own seed
(``[seed, index]``), so cases can be drawn in parallel and re-drawn one by one.

Scores (:func:`score`): a single-effect case is a hit when a candidate that
represents the hidden effect ranks first, and its held-out gap shrink is
``1 - e_hold(fit) / e_hold(nominal)`` with that candidate fitted; a two-effect
case is a hit when each hidden effect has a representative among the first
three of the diagnosis.  A hidden effect of the blind suites on avc's own model
is represented by the candidate of the same name; a physical effect of the
independent truth by the candidates that model the same part of the structure
(:data:`SOLID_CANDIDATE`: a clamp held only near its bolts by the partial clamp
and by the uniform elastic clamp, which both replace the clamp).  ``exact``
records whether the first (own-named) candidate itself ranks first.  The diagnosis also groups the
causes the data cannot tell apart (:mod:`avc.gap.separate`: each claimed effect
with the candidates that could replace it, or the first candidate with those
confounded with it), and a single-effect case records whether the hidden effect
is in the first group, a two-effect case whether both are in the first three
groups; a noise-only (or nominal)
case is a hit when no effect is claimed significant.  Each score also says
whether what is claimed is right (a subset of the hidden effects), confounded
(wrong, but reported as inseparable from a hidden effect), wrong, or nothing.

The uncertainty given to the diagnosis is
``sigma_f = max(floor, sqrt(noise^2 + model_form^2))``, where the model-form
part is the diagnosing model's own discretisation error, estimated against a
finer model (:func:`model_form_sigma`): the diagnosis never sees the truth model.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from avc.gap.attribution import (
    Measured,
    fit_candidate,
    forward_selection,
    rank,
)
from avc.gap.effects import REGISTRY
from avc.gap.separate import alternatives, confounded

#: The thesis plate's blind setting: truth on the 1701-DOF mesh of Table 24 (six B3 elements, three L9 per
#: layer), diagnosis on a 1215-DOF mesh (four B4 elements, two L9 per layer), bending 1-3 and torsion 1-3;
#: single-effect and noise cases fitted on bending 1-2, torsion 1-2 and checked on bending 3, torsion 3,
#: two-effect cases fitted on all six.  ``REFINED`` refines the diagnosis mesh for its model-form sigma.
THESIS_TRUTH = (("beam.breaks_mm", [0, 8, 28, 48, 68, 88, 108]), ("section.nx", 3))
THESIS_DIAGNOSIS = (("beam.breaks_mm", [0, 8, 38, 68, 108]), ("section.nx", 2), ("beam.element", "B4"))
THESIS_REFINED = (("beam.breaks_mm", [0, 8, 23, 38, 53, 68, 88, 108]), ("section.nx", 3), ("beam.element", "B4"))
MODES = (("bending", 3), ("torsion", 3))
FIT, HOLD = (0, 1, 3, 4), (2, 5)
SPLITS = {"single": (FIT, HOLD), "noise": (FIT, HOLD), "pair": (tuple(range(6)), ())}
#: the structural effects hidden and diagnosed; the PZT coupling scale moves the open-circuit frequencies by
#: < 0.5 % over its whole box (invisible in modal tables at 0.2 % noise), so it is left out
EFFECTS = ("clamp_compliance", "bond_layer", "tip_mass", "substrate_thickness", "patch_thickness", "patch_position",
           "pzt_stiffness")

#: scan points of every fit in a diagnosis (``fit_candidate``'s ``scan``): 25 gives 25 starts for one
#: parameter, 5 x 5 for two and 3 x 3 x 3 for three
SCAN = 25


@dataclass
class BlindCase:
    hidden: dict            # {effect: {param: value}}
    measured: Measured
    visibility: float       # mean |relative change| / noise
    kind: str = "single"    # "single", "pair", "noise" or "nominal"
    index: int = 0
    name: str = ""
    expected: list = field(default_factory=list)   # per hidden effect: the candidates that represent it

    def __post_init__(self):
        self.expected = [tuple(e) if isinstance(e, (tuple, list)) else (e,) for e in self.expected] or \
            [(h,) for h in self.hidden]


@dataclass
class Diagnosis:
    """What the diagnosis says: its ranking, the effects it claims, the fitted values, held-out errors."""

    ranking: list                 # effect names: forward-selection path, then the rest by the BIC of path + it
    claimed: list                 # effects of the forward-selection path (significant)
    values: dict                  # fitted parameters of the claimed combination
    hold_nominal: float           # mean |relative error| on the held-out modes, nominal model
    hold_claimed: float           # ... with the claimed effects
    hold_by_effect: dict = field(default_factory=dict)   # ... with each single effect fitted
    confounded: list = field(default_factory=list)       # pairs of single effects the data cannot separate
    groups: list = field(default_factory=list)           # the ranking by causes the data can tell apart

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def draw_case(truth, names, rng, noise: float = 0.002, visibility: float = 3.0, tries: int = 20,
              sigma_f: float = 0.005) -> BlindCase:
    """A visible blind case with the effects ``names`` hidden in ``truth``'s modal table."""
    f_nominal = truth.predict([]).f_hz
    for _ in range(tries):
        hidden = {}
        for name in names:
            e = REGISTRY[name]
            hidden[name] = {p.name: p.from_unit(float(rng.uniform(0.05, 0.95))) for p in e.params}
        f = truth.predict([(REGISTRY[n], v) for n, v in hidden.items()]).f_hz
        vis = float(np.mean(np.abs(f / f_nominal - 1))) / noise
        if vis >= visibility and (len(names) == 1 or all(
                np.mean(np.abs(truth.predict([(REGISTRY[n], v)]).f_hz / f_nominal - 1)) >= visibility * noise
                for n, v in hidden.items())):
            meas = Measured(f * (1 + noise * rng.standard_normal(f.size)), sigma_f=sigma_f)
            return BlindCase(hidden, meas, vis, "pair" if len(names) > 1 else "single")
    raise ValueError(f"no visible draw of {names} in {tries} tries")


def noise_case(truth, rng, noise: float = 0.002, sigma_f: float = 0.005) -> BlindCase:
    """No hidden effect: the truth model's nominal table with noise only."""
    f = truth.predict([]).f_hz
    return BlindCase({}, Measured(f * (1 + noise * rng.standard_normal(f.size)), sigma_f=sigma_f), 0.0, "noise")


def model_form_sigma(model, finer, floor: float = 0.005, noise: float = 0.002) -> float:
    """``max(floor, sqrt(noise^2 + rms(f_model / f_finer - 1)^2))``: noise and the model's discretisation error."""
    rel = model.predict([]).f_hz / finer.predict([]).f_hz - 1
    return float(max(floor, np.hypot(noise, np.sqrt(np.mean(rel ** 2)))))


@dataclass(frozen=True)
class CaseSpec:
    """What to draw: ``kind``, the hidden effect names, and the case's own seed ``[seed, index]``."""

    kind: str
    names: tuple
    seed: int
    index: int


def plan(n_single: int, n_pair: int, n_noise: int, seed: int, names) -> list[CaseSpec]:
    """Case specs: single effects cycling through ``names``, pairs through a seeded shuffle of all pairs."""
    names = list(names)
    pairs = list(itertools.combinations(names, 2))
    order = np.random.default_rng(seed).permutation(len(pairs))
    specs = [CaseSpec("single", (names[k % len(names)],), seed, k) for k in range(n_single)]
    specs += [CaseSpec("pair", pairs[order[k % len(pairs)]], seed, n_single + k) for k in range(n_pair)]
    specs += [CaseSpec("noise", (), seed, n_single + n_pair + k) for k in range(n_noise)]
    return specs


def draw(truth, spec: CaseSpec, noise: float = 0.002, sigma_f: float = 0.005, visibility: float = 3.0) -> BlindCase:
    """The case of ``spec`` (its own generator: reproducible alone and in parallel)."""
    rng = np.random.default_rng([spec.seed, spec.index])
    if spec.kind == "noise":
        case = noise_case(truth, rng, noise, sigma_f)
    else:
        case = draw_case(truth, list(spec.names), rng, noise, visibility, sigma_f=sigma_f)
    case.index = spec.index
    return case


def diagnose(predictor, measured: Measured, fit_idx, hold_idx, candidates, alpha: float = 0.01,
             scan: int = SCAN) -> Diagnosis:
    """Rank every candidate, then forward selection (:mod:`avc.gap.attribution`), without the truth.

    ``scan`` starting points per fit (:data:`SCAN`: 5 per parameter for two parameters, 3 for three).
    """
    fit_idx, hold_idx = np.asarray(fit_idx, dtype=int), np.asarray(hold_idx, dtype=int)
    base, singles = rank(predictor, measured, candidates, fit_idx, hold_idx, alpha, scan)
    return _diagnosis(predictor, measured, fit_idx, hold_idx, candidates, alpha, base, singles, scan)


def _diagnosis(predictor, measured, fit_idx, hold_idx, candidates, alpha, base, singles, scan) -> Diagnosis:
    path = forward_selection(predictor, measured, fit_idx, hold_idx, candidates, alpha=alpha, ranked=(base, singles),
                             scan=scan)
    claimed = list(path[-1].candidate)
    rest = [r.candidate[0] for r in singles if r.candidate[0] not in claimed]
    alt = {}
    if claimed:     # the others in the order of what each would add to the claimed effects
        trials = [fit_candidate(predictor, tuple(claimed) + (name,), measured, fit_idx, hold_idx, scan)
                  for name in rest]
        rest = [t.candidate[-1] for t in sorted(trials, key=lambda t: t.score)]
        # what could replace each claimed effect: the claim cannot exclude it
        alt = alternatives(predictor, measured, fit_idx, hold_idx, path[-1], rest, scan)
    ranking = claimed + rest
    # causes the data cannot tell apart form one group: each claimed effect with its alternatives, then the
    # remaining candidates one by one (without a claim, the first single with those confounded with it)
    idx = np.concatenate([fit_idx, hold_idx])
    pairs = [[a.candidate[0], b.candidate[0]] for a, b in confounded(predictor, measured, idx, singles)]
    if claimed:
        groups = [[e] + [a for a, _ in alt[e]] for e in claimed]
        conf = [[e, a] for e in claimed for a, _ in alt[e]]
    else:
        groups = [[ranking[0]] + [b for a, b in pairs if a == ranking[0]]] if ranking else []
        conf = []
    conf += [p for p in pairs if p not in conf]
    grouped = {x for g in groups for x in g}
    groups += [[x] for x in ranking if x not in grouped]
    return Diagnosis(ranking, claimed, path[-1].values, base.f_error_hold, path[-1].f_error_hold,
                     {r.candidate[0]: r.f_error_hold for r in singles}, conf, groups)


def score(case: BlindCase, diag: Diagnosis) -> dict:
    """Hit or miss for the case's kind, and the held-out shrink (see the module docstring)."""
    reps = case.expected                                   # per hidden effect: its representatives
    accepted = {x for r in reps for x in r}

    def found(names):
        return all(set(r) & set(names) for r in reps)

    out = {}
    if case.kind in ("noise", "nominal"):
        hit = not diag.claimed
        shrink = None
    elif case.kind == "single":
        hit = diag.ranking[0] in reps[0]
        shrink = 1 - diag.hold_by_effect[diag.ranking[0]] / diag.hold_nominal if hit else 0.0
        out["exact"] = diag.ranking[0] == reps[0][0]
        out["first_or_confounded"] = bool(diag.groups) and bool(set(reps[0]) & set(diag.groups[0]))
    else:
        hit = found(diag.ranking[:3])
        out["exact"] = {r[0] for r in reps} <= set(diag.ranking[:3])
        out["top3_groups"] = found({x for g in diag.groups[:3] for x in g})
        shrink = 1 - diag.hold_claimed / diag.hold_nominal if diag.claimed else 0.0
        shrink = shrink if np.isfinite(shrink) else None           # no held-out modes
    partners = {b for a, b in diag.confounded if a in diag.claimed} | {a for a, b in diag.confounded if b in diag.claimed}
    if not diag.claimed:
        claim = "none"
    elif set(diag.claimed) <= accepted:
        claim = "right"
    else:               # a wrong claim the data cannot separate from a hidden effect is reported as such
        claim = "confounded" if accepted & partners else "wrong"
    return {"hit": bool(hit), "shrink": None if shrink is None else float(shrink), "claim": claim, **out}


def summary(cases, scores) -> dict:
    """Hit rates per kind and the median held-out shrink of the single-effect cases."""
    out = {}
    for kind in ("single", "pair", "noise", "nominal"):
        s = [sc for c, sc in zip(cases, scores) if c.kind == kind]
        if s:
            out[kind] = {"cases": len(s), "hits": sum(x["hit"] for x in s),
                         "hit_rate": sum(x["hit"] for x in s) / len(s),
                         "claims": {k: sum(x.get("claim") == k for x in s)
                                    for k in ("right", "confounded", "wrong", "none")}}
            if kind in ("single", "pair"):
                out[kind]["exact"] = sum(x.get("exact", x["hit"]) for x in s)
            if kind == "single":
                out[kind]["first_or_confounded"] = sum(x.get("first_or_confounded", x["hit"]) for x in s)
            if kind == "pair":
                out[kind]["top3_groups"] = sum(x.get("top3_groups", x["hit"]) for x in s)
            shrinks = [x["shrink"] for x in s if x["shrink"] is not None]
            if shrinks:
                out[kind]["median_shrink"] = float(np.median(shrinks))
    return out


# -- the independent-truth suite: a piezoelectric 3D solid with physical effects ------------------------
#: the candidates that represent each physical effect of the solid truth (tests/solid_truth.py), its
#: own-named candidate first: the clamp held only near its bolts is represented by both candidates that
#: replace the clamp (``meta["replaces"]`` of :mod:`avc.gap.effects`), the partial and the uniform one
SOLID_CANDIDATE = {"substrate_thickness": ("substrate_thickness",), "patch_thickness": ("patch_thickness",),
                   "patch_offset": ("patch_position",), "bond_layer": ("bond_layer",), "tip_mass": ("tip_mass",),
                   "partial_clamp": ("partial_clamp", "clamp_compliance"), "soft_root": ("soft_root",)}
#: the measured modes (rows in the nominal's frequency order), the electrical condition of the
#: measurement, the noise added and the uncertainty stated; single-effect cases hold out bending 3
SOLID_MODES = ("bending 1", "torsion 1", "bending 2", "torsion 2", "bending 3", "torsion 3")
SOLID_CONDITION = "as_wired"
SOLID_NOISE, SOLID_SIGMA = 0.002, 0.005
SOLID_HOLD = (4,)
#: every candidate the suite ranks: the structural effects (the PZT constants included, which no
#: case hides: a false attribution to them counts as a miss)
SOLID_EFFECTS = ("clamp_compliance", "partial_clamp", "soft_root", "bond_layer", "tip_mass", "substrate_thickness",
                 "patch_thickness", "patch_position", "pzt_stiffness", "pzt_coupling")


def solid_cases(data: dict, sets=None, condition: str = SOLID_CONDITION, modes=SOLID_MODES,
                noise: float = SOLID_NOISE, sigma: float = SOLID_SIGMA, n_noise: int = 2) -> list[BlindCase]:
    """Blind cases from stored solid-truth data (``tests/data/solid_truth/cases.json``).

    Each stored case gives its ``modes`` in ``condition`` with relative Gaussian noise seeded by the
    case's name; each set's nominal also gives ``n_noise`` noise-only cases (other seeds).  ``sets``
    selects the sets (``dev``, ``holdout``; default all).  A case's visibility is the mean relative
    change of its (noise-free) frequencies from its set's nominal, over the noise.
    """
    def table(c):
        entry = c["conditions"][condition]
        count: dict = {}
        by_label = {}
        for f, k in zip(entry["f_hz"], entry["kinds"]):
            count[k] = count.get(k, 0) + 1
            by_label[f"{k} {count[k]}"] = f
        missing = [m for m in modes if m not in by_label]
        if missing:
            raise ValueError(f"solid case {c['name']} shows no {', '.join(missing)} ({condition})")
        return np.array([by_label[m] for m in modes])

    nominal = {c["set"]: table(c) for c in data["cases"] if c["kind"] == "nominal"}
    out = []
    for c in data["cases"]:
        if sets is not None and c["set"] not in sets:
            continue
        f = table(c)
        vis = float(np.mean(np.abs(f / nominal[c["set"]] - 1)) / noise) if c["set"] in nominal else float("nan")
        seeds = [c["name"]] + ([f"{c['name']}-noise{k}" for k in range(n_noise)] if c["kind"] == "nominal" else [])
        for k, s in enumerate(seeds):
            rng = np.random.default_rng(list(s.encode()))
            meas = Measured(f * (1 + noise * rng.standard_normal(f.size)), sigma_f=sigma, labels=list(modes),
                            electrodes=condition)
            kind = c["kind"] if k == 0 else "noise"
            out.append(BlindCase(c["effects"], meas, vis, kind, len(out), s,
                                 [SOLID_CANDIDATE[e] for e in c["effects"]]))
    return out


def solid_splits(n_modes: int = len(SOLID_MODES), hold=SOLID_HOLD) -> dict:
    """(fit, held-out) row indices per case kind: single, noise and nominal cases hold out ``hold``,
    two-effect cases are fitted on every mode."""
    fit = tuple(i for i in range(n_modes) if i not in hold)
    return {"single": (fit, tuple(hold)), "noise": (fit, tuple(hold)), "nominal": (fit, tuple(hold)),
            "pair": (tuple(range(n_modes)), ())}
