"""The diagnosis of one prototype: where the model departs, which effect, how far the gap shrinks.

:func:`diagnose` reads a manifest (:mod:`avc.gap.manifest`), checks its
channels against the model, and for the chosen prototype

1. on its modal table (first by default): pairs the modes and gives the per-mode
   frequency and damping errors of the nominal model; ranks every structural
   (and, with damping ratios, damping) candidate fitted on the modes not held
   out, by BIC, with likelihood-ratio significance and held-out errors; runs
   forward selection; gives the gap measures before and after on fit and
   held-out modes (mean |f error| %, mean |zeta error| %);
2. on its first FRF, if any: localises against the nominal model (resonances,
   antiresonances, k_eff^2, residues, band residuals, the signature class,
   :mod:`avc.gap.localise`); corrects the poles with the structural and damping
   effects selected on the FRF's own resonances and half-power damping ratios
   (step 1 on the peaks: the FRF and a separately measured table need not
   agree, as Table 8 and eq. 3.4 do not for prototype 3); localises again; then
   ranks the measurement-chain candidates on the FRF residual
   (:class:`avc.gap.frf.FrfMeasured`) over the fit band, with the held-out
   modes' bands as held-out data, and runs forward selection; log-spectral
   distances at each step.  The damping model is fitted on the peaks' damping
   ratios, not on the FRF residual: with the peaks misaligned by a percent, a
   log-residual fit widens every peak instead.

A forward-selection step that would leave no residual degree of freedom
(as many parameters as fitted residuals) is not taken: with two fitted
frequencies any two-parameter correction fits exactly.

When the modal table names measured shapes, the nominal model's first
modes (all kinds) are sampled at the measured points and components and
paired with the table's modes by frequency and MAC
(:func:`avc.gap.localise.shape_pairs`): the report gives each pair's MAC,
flags those below 0.8, and notes a measured mode whose MAC partner is not
the bending mode the ranking compares it with.

Held-out modes are given 1-based (``holdout=(3,)`` holds out the third mode of
the table and the FRF points nearest to the third resonance).

References
----------
Thesis Sections 3.2.2 (measurements), 3.3 (adjustment: boundary conditions, Rayleigh
coefficients, eq. 3.3), 4.1 (the epoxy layer and damping model as suspects).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from avc.cuf.structure import build_structure
from avc.errors import DataFileError, InvalidRequestError, ModelFileError
from avc.gap import attribution, modelform, separate
from avc.gap.attribution import Measured, forward_selection, rank
from avc.gap.effects import REGISTRY
from avc.gap.frf import (
    FeatureMeasured,
    FrfFeaturePredictor,
    FrfMeasured,
    FrfPredictor,
    band_indices,
    log_spectral_distance,
    polarity,
)
from avc.gap.localise import (
    band_residuals,
    chain_trend,
    classify,
    frf_errors,
    frf_features,
    shape_pairs,
)
from avc.gap.manifest import check_channels, load_manifest
from avc.gap.predict import CONDITIONS, MissingModeError, Mode, Points, Predictor, read_raw
from avc.io.model import validate_model
from avc.progress import messages

#: With surrogates, the leading candidates re-fitted (and re-ranked) on the FEM itself.
REFIT = 3
#: Relative uncertainty of half-power damping ratios read from an FRF's peaks: 15 %, the error on
#: mode 1 of eq. 3.4, where a zero 4 % above the pole widens the peak (tests/test_gap_localise.py).
PEAK_SIGMA_ZETA = 0.15


@dataclass
class Diagnosis:
    """Everything :func:`diagnose` found; :meth:`to_dict` is the JSON report."""

    model: str
    prototype: str
    holdout: list
    modal: dict = field(default_factory=dict)
    frf: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)

    def to_dict(self) -> dict:
        out = {"model": self.model, "prototype": self.prototype, "holdout": self.holdout, "notes": self.notes}
        out["modal"] = {k: v for k, v in self.modal.items() if not k.startswith("_")}
        out["frf"] = {k: v for k, v in self.frf.items() if not k.startswith("_")}
        return _plain(out)


def _plain(x):
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return _plain(x.tolist())
    if isinstance(x, (np.floating, float)):
        return None if not np.isfinite(x) else float(x)
    if isinstance(x, (np.integer, np.bool_)):
        return x.item()
    if hasattr(x, "to_dict"):
        return _plain(x.to_dict())
    if hasattr(x, "__dataclass_fields__"):
        return _plain(dict(x.__dict__))
    return x


def diagnose(model, manifest, holdout=(), prototype=None, overrides=(), modal_table=None, use_zeta=True,
             surrogate=False, frf_sigma=0.05, max_effects=3, candidates=None, refit=REFIT, progress=print,
             cache=None, model_form=True, calibration=None) -> Diagnosis:
    """Diagnose ``prototype`` of ``manifest`` against ``model`` (module docstring).

    Parameters
    ----------
    model : model file path; ``overrides`` as for ``--set`` (e.g. a coarser mesh).
    manifest : manifest path (or a loaded :class:`~avc.gap.manifest.Manifest`).
    holdout : 1-based rows of the modal table (of the stacked tables) held out of every fit.
    prototype : its name (default: the manifest's first).
    modal_table : name of the modal table, or a list of names whose rows are stacked (each in its own
        electrical condition); default: the prototype's first.
    use_zeta : fit damping ratios too (when the table has them).
    surrogate : rank on Chebyshev surrogates of the FEM (:mod:`avc.gap.surrogate`); the
        ``refit`` leading candidates (:data:`REFIT` by default) are then re-fitted and re-ranked
        on the FEM itself, and forward selection runs on the FEM among them and the damping
        candidates (which the surrogates represent exactly).
    frf_sigma : log-magnitude (Np) and phase (rad) uncertainty of the FRF residuals.
    candidates : names of the structural and damping effects to consider (default: all).
    progress : callable taking one message, or None; silent while ``AVC_QUIET`` is set (:mod:`avc.progress`).
    cache : dict shared between calls (:func:`diagnose_all`) to re-use predictors and surrogates.
    model_form : estimate the model's form error per mode and add it to every residual
        (:mod:`avc.gap.modelform`); False: measurement uncertainty only.
    calibration : a manifest (path or loaded) whose first prototype is an independent nominal of
        the structure (its modal tables by condition and label): raises the form error where the
        model misses it by more (:func:`avc.gap.modelform.estimate`).
    """
    say = messages(progress)
    man = manifest if hasattr(manifest, "prototypes") else load_manifest(manifest)
    proto = man.prototype(prototype)
    holdout = sorted(int(h) for h in holdout)
    cache = {} if cache is None else cache
    check_channels(man, read_raw(model), model)
    cal = None
    if calibration is not None:
        cal = calibration if hasattr(calibration, "prototypes") else load_manifest(calibration)
    diag = Diagnosis(str(model), proto.name, holdout)
    names = _names(candidates, ("structure", "damping"))
    if proto.modal:
        tables = _tables(proto, modal_table)
        shapes = {}
        for t in tables:
            if t.shapes is not None:
                shapes[t.name] = _shape_part(model, overrides, t, cache, say)
                diag.notes += _relabel_by_mac(t, shapes[t.name])
        for t in tables:
            if "modes" not in t.stated:
                diag.notes.append(f"table {t.name!r} gives no mode kinds: its rows are compared as "
                                  f"{', '.join(t.labels)} (state them with modes = [...])")
            if "electrodes" not in t.stated:
                diag.notes.append(f"table {t.name!r} states no electrical condition: taken as {t.electrodes} "
                                  "(electrodes = 'short', 'open' or 'as_wired')")
        meas = _stack_measured(tables, use_zeta)
        _indices(len(meas.f_hz), holdout)
        say(f"{proto.name}: modal table{'s' if len(tables) > 1 else ''} {', '.join(t.name for t in tables)}, "
            f"{len(meas.f_hz)} modes ({', '.join(sorted({t.electrodes for t in tables}))})")
        fem, ranking = _predictors(model, overrides, tables, surrogate, cache, say)
        mf = _model_form(fem, tables, model_form, cal, cache, say)
        meas.sigma_model = None if mf is None else np.concatenate([m.sigma for m in mf])
        if meas.shapes is not None and mf is not None:
            meas.sigma_shape_model = mf[0].shape_sigma
        diag.modal = {"tables": [t.name for t in tables], "table": tables[0].name,
                      "source": "; ".join(t.source for t in tables if t.source),
                      "labels": meas.labels, "electrodes": [t.electrodes for t in tables for _ in t.f_hz],
                      "f_hz": meas.f_hz, "zeta": meas.zeta, "sigma": meas.sigma(),
                      "model_form": [m.to_dict() for m in mf] if mf else None,
                      **_modal_part(fem, ranking, meas, holdout, max_effects, say, names, refit)}
        if shapes:
            diag.modal["shapes"] = next(iter(shapes.values()))
            diag.notes += [n for s in shapes.values() for n in _shape_notes(s, meas.labels)]
        diag.notes += diag.modal.pop("_notes")
    if proto.frf:
        frf = proto.frf[0]
        say(f"{proto.name}: FRF {frf.name!r} ({frf.kind}, {frf.freq_hz.size} points)")
        diag.frf = _frf_part(model, overrides, frf, holdout, frf_sigma, max_effects, say, names, cache, model_form,
                             refit)
        diag.notes += diag.frf.pop("_notes")
        if len(proto.frf) > 1:
            diag.notes.append(f"only the first FRF ({frf.name}) is diagnosed; "
                              f"{', '.join(f.name for f in proto.frf[1:])} were read and validated")
    if proto.time:
        diag.notes.append(f"time records {', '.join(t.name for t in proto.time)} were read and validated; "
                          "the diagnosis uses modal tables and FRFs")
    return diag


def diagnose_all(model, manifest, holdout=(), prototypes=None, **kw) -> list[Diagnosis]:
    """:func:`diagnose` for several prototypes (all by default), sharing predictors and surrogates."""
    man = manifest if hasattr(manifest, "prototypes") else load_manifest(manifest)
    names = prototypes or [p.name for p in man.prototypes]
    cache: dict = {}
    return [diagnose(model, man, holdout, name, cache=cache, **kw) for name in names]


class Stacked:
    """Several predictors (one per table: their own modes and condition) as one: rows concatenated."""

    def __init__(self, parts):
        self.parts = list(parts)
        multi = len({p.electrodes for p in self.parts}) > 1
        self.labels = [f"{lab} ({p.electrodes})" if multi else lab for p in self.parts for lab in p.labels]
        self.damping = self.parts[0].damping
        self.electrodes = self.parts[0].electrodes if not multi else "mixed"

    @property
    def evaluations(self):
        return sum(p.evaluations for p in self.parts)

    def predict(self, effects=()):
        from avc.gap.predict import ModalTable
        tables = [p.predict(effects) for p in self.parts]
        shapes = [t.shapes for t in tables]
        return ModalTable(np.concatenate([t.f_hz for t in tables]), np.concatenate([t.zeta for t in tables]),
                          self.labels, None if any(s is None for s in shapes) else np.hstack(shapes))


def _predictors(model, overrides, tables, surrogate, cache, say):
    """(FEM predictor, ranking predictor) of the tables' modes and conditions, cached."""
    shaped = len(tables) == 1 and tables[0].shapes is not None
    key = ("predictors", tuple((tuple(t.labels), t.electrodes) for t in tables), shaped and str(tables[0].shapes.file))
    if key not in cache:
        points = Points(tables[0].shapes.points_m, tables[0].shapes.dirs) if shaped else None
        parts = [Predictor(model, overrides, modes=t.modes, electrodes=t.electrodes, points=points) for t in tables]
        fem = parts[0] if len(parts) == 1 else Stacked(parts)
        ranking = fem
        if surrogate:
            from avc.gap.surrogate import SurrogatePredictor
            say(f"building surrogates of the FEM ({len(fem.labels)} modes) over every candidate's box")
            ranking = SurrogatePredictor(fem)
        cache[key] = (fem, ranking)
    return cache[key]


def _model_form(fem, tables, enabled, cal, cache, say):
    """The form error of each table's predictor (cached), with the calibration's table of the same condition."""
    if not enabled:
        return None
    parts = fem.parts if isinstance(fem, Stacked) else [fem]
    out = []
    for p, t in zip(parts, tables):
        key = ("model_form", tuple(p.labels), p.electrodes, None if cal is None else str(cal.path),
               None if p.points is None else str(t.shapes.file))
        if key not in cache:
            cache[key] = modelform.estimate(p, _calibration(cal, t), progress=say)
        out.append(cache[key])
    return out


def _calibration(cal, table):
    """The independent nominal's frequencies for ``table``'s labels and condition (None where absent)."""
    if cal is None:
        return None
    proto = cal.prototypes[0]
    for t in proto.modal:
        if t.electrodes == table.electrodes:
            by = dict(zip(t.labels, t.f_hz))
            if all(lab in by for lab in table.labels):
                return {"f_hz": [by[lab] for lab in table.labels],
                        "source": f"{cal.path.name}: {proto.name}.{t.name}"}
    raise InvalidRequestError(f"the calibration {str(cal.path)!r} has no table in condition {table.electrodes!r} "
                              f"with the modes {', '.join(table.labels)}", key="--calibration")


def _stack_measured(tables, use_zeta) -> Measured:
    ms = [t.measured(use_zeta=use_zeta) for t in tables]
    if len(ms) == 1:
        return ms[0]
    zeta = None if any(m.zeta is None for m in ms) else np.concatenate([m.zeta for m in ms])
    multi = len({m.electrodes for m in ms}) > 1
    labels = [f"{lab} ({m.electrodes})" if multi else lab for m in ms for lab in m.labels]
    sigma = np.concatenate([np.broadcast_to(np.asarray(m.sigma_f, float), m.f_hz.shape) for m in ms])
    return Measured(np.concatenate([m.f_hz for m in ms]), zeta, sigma, ms[0].sigma_zeta, labels,
                    ms[0].electrodes if not multi else "mixed")


def _shape_part(model, overrides, table, cache, say) -> dict:
    """The nominal model's modes (in the table's condition) sampled where ``table``'s shapes were
    measured, paired by frequency and MAC."""
    key = ("shapes", table.electrodes)
    if key not in cache:
        p = Predictor(model, overrides, electrodes=table.electrodes)
        structure = build_structure(validate_model(copy.deepcopy(p.raw), file=p.path))
        cache[key] = (structure, structure.modal(p.n_modes, electrodes=CONDITIONS[p.electrodes]))
    structure, modes = cache[key]
    sh = table.shapes
    say(f"pairing modes by MAC at {len(sh.dirs)} measured points ({sh.file.name})")
    N = sp.vstack([_sample_row(structure, sh, k) for k in range(len(sh.dirs))])
    counts: dict = {}
    labels = []
    for kind in modes.kinds:
        counts[kind] = counts.get(kind, 0) + 1
        labels.append(f"{kind} {counts[kind]}")
    out = shape_pairs(modes.frequencies_hz, labels, N @ modes.shapes, table.f_hz, sh.values)
    return {"file": str(sh.file), "points": len(sh.dirs), **out}


def _relabel_by_mac(table, shapes) -> list:
    """When the table states no kinds, label its rows by their MAC partners (MAC >= MIN_MAC)."""
    if "modes" in table.stated:
        return []
    partner = {p["mode"]: p["model_mode"] for p in shapes["pairs"] if not p["low_mac"]}
    if len(partner) != len(table.f_hz):
        return []
    from avc.gap.predict import parse_modes
    labels = [partner[j + 1] for j in range(len(table.f_hz))]
    modes = parse_modes(labels)
    if modes == table.modes:
        return []
    table.modes = modes
    table.stated = table.stated + ("modes",)
    return [f"table {table.name!r} gives no mode kinds: its rows are labelled by their MAC partners "
            f"({', '.join(labels)})"]


def _sample_row(structure, sh, k):
    """The row of the interpolation matrix giving measured component k; DataFileError off the model."""
    try:
        return structure.interpolation(sh.points_m[k], key=sh.key)[int(sh.dirs[k])]
    except ModelFileError:
        x, y, z = 1e3 * sh.points_m[k]
        raise DataFileError(f"point ({x:g}, {y:g}, {z:g}) mm is outside the model "
                            f"{str(structure.spec.get('_file'))!r}", file=sh.file, key=sh.key,
                            line=int(sh.lines[k])) from None


def _shape_notes(shapes, labels) -> list:
    """Notes on pairs of low MAC and on measured modes whose MAC partner is not the mode they are compared with."""
    notes = [f"measured mode {p['mode']} pairs with the model's {p['model_mode']} at MAC {p['mac']:.2f}, "
             f"below {shapes['min_mac']}" for p in shapes["pairs"] if p["low_mac"]]
    notes += [f"by MAC, measured mode {p['mode']} is the model's {p['model_mode']}, but the ranking compares it "
              f"with {labels[p['mode'] - 1]}" for p in shapes["pairs"]
              if p["mode"] <= len(labels) and p["model_mode"] != labels[p["mode"] - 1].split(" (")[0]]
    if shapes["unpaired"]:
        notes.append(f"measured modes {shapes['unpaired']} have no model mode within a factor 2 in frequency")
    return notes


def _tables(proto, names):
    if names is None:
        return [proto.modal[0]]
    names = [names] if isinstance(names, str) else list(names)
    out = []
    for name in names:
        t = next((t for t in proto.modal if t.name == name), None)
        if t is None:
            raise InvalidRequestError(f"prototype {proto.name!r} has no modal table {name!r}; it has "
                                      f"{', '.join(t.name for t in proto.modal)}", key="--table")
        out.append(t)
    return out


def _indices(n, holdout):
    if any(h < 1 or h > n for h in holdout):
        raise InvalidRequestError(f"held-out modes {holdout}: expected numbers 1 to {n}", key="holdout")
    hold = np.array([h - 1 for h in holdout], int)
    fit = np.array([i for i in range(n) if i + 1 not in holdout], int)
    if fit.size == 0:
        raise InvalidRequestError("every mode is held out: nothing left to fit", key="holdout")
    return fit, hold


def _names(names, kinds):
    """The candidate effects of ``kinds`` among ``names`` (all of them by default)."""
    if names is not None:
        unknown = [n for n in names if n not in REGISTRY]
        if unknown:
            raise InvalidRequestError(f"no candidate effect {unknown[0]!r}; known: {', '.join(REGISTRY)}",
                                      key="candidates")
    return [n for n, e in REGISTRY.items() if e.kind in kinds and (names is None or n in names)]


def _modal_part(fem, predictor, meas, holdout, max_effects, say, names, refit) -> dict:
    """Ranking, forward selection, identifiability and gap measures on a modal table."""
    fit, hold = _indices(len(meas.f_hz), holdout)
    candidates = [(n,) for n in names if meas.zeta is not None or REGISTRY[n].kind != "damping"]
    say(f"ranking {len(candidates)} candidates on {len(meas.f_hz)} modes (fit {[int(i) + 1 for i in fit]}, "
        f"held out {holdout})")
    nominal, ranked = rank(predictor, meas, candidates, fit_idx=fit, hold_idx=hold)
    on_fem = {r.candidate for r in ranked}
    if predictor is not fem:
        # damping-only fits are exact on the surrogates (same nominal frequencies); re-fit the leading others
        on_fem = {r.candidate for r in ranked[:refit]} | \
            {r.candidate for r in ranked if REGISTRY[r.candidate[0]].kind == "damping"}
        say(f"re-fitting the {refit} leading candidates on the FEM; forward selection among them on the FEM")
        nominal = attribution.nominal(fem, meas, fit, hold)
        ranked = attribution.flag_and_sort(nominal, [_refit(fem, meas, fit, hold, r) if r.candidate in on_fem
                                                     else r for r in ranked])
    pool = [r for r in ranked if r.candidate in on_fem]
    path = forward_selection(fem, meas, fit, hold, candidates, max_effects=max_effects, ranked=(nominal, pool))
    gap = attribution.gap_beyond_uncertainty(nominal)
    out = {"nominal_chi2": nominal.chi2_fit, "n_fit": nominal.n, "gap_beyond_uncertainty": gap,
           "ranking": [dict(_row(r), fitted_on="FEM" if r.candidate in on_fem else "surrogate") for r in ranked],
           "path": [_row(r) for r in path], "stopped": path.stopped}
    if predictor is not fem:
        out["surrogate_accuracy"] = predictor.accuracy()
    # identifiability: candidates the data cannot separate, and what would
    conf = []
    first = set(path[-1].candidate) | set(ranked[0].candidate)
    for a, b in separate.confounded(fem, meas, np.concatenate([fit, hold]), [r for r in ranked if r.candidate in on_fem]):
        if not hasattr(fem, "with_") or not first & (set(a.candidate) | set(b.candidate)):
            seps = []           # the separating measurement is searched for pairs with the leading candidate
        else:
            say(f"{a.candidate[0]} and {b.candidate[0]} are not separated by the data: searching a measurement that would")
            seps = separate.separating_measurements(fem, a, b, meas, meas.sigma_model)
        conf.append({"a": list(a.candidate), "b": list(b.candidate), "bic": [a.score, b.score], "separating": seps})
    out["confounded"] = conf
    tables = {"nominal": fem.predict([]), "top": _safe(fem, ranked[0]), "selected": fem.predict(_effects(path[-1]))}
    for name, t in tables.items():
        out[f"{name}_f_hz"], out[f"{name}_zeta"] = t.f_hz, t.zeta
        out[f"errors_{name}"] = label_errors(t, meas)
    out["measures"] = {name: _measures(t, meas, fit, hold) for name, t in tables.items()}
    out["curve"] = [dict(effects=list(r.candidate), **_measures(fem.predict(_effects(r)), meas, fit, hold))
                    for r in path]
    out["claimed"] = list(path[-1].candidate)
    out["summary"], notes = _summary(nominal, ranked, path, conf, gap)
    out["_notes"] = notes
    out["_path"], out["_top"] = path, ranked[0]
    return out


def _safe(fem, r):
    try:
        return fem.predict(_effects(r))
    except MissingModeError:
        return fem.predict([])


def label_errors(table, meas) -> list:
    """Per-row errors (model - measured, relative) of a predicted table against the measured rows, by label."""
    out = []
    for j, lab in enumerate(meas.labels or [f"mode {j + 1}" for j in range(len(meas.f_hz))]):
        e = {"label": lab, "f_meas": float(meas.f_hz[j]), "f_model": float(table.f_hz[j]),
             "df": float(table.f_hz[j] / meas.f_hz[j] - 1), "zeta_meas": None, "zeta_model": None, "dzeta": None}
        if meas.zeta is not None:
            e.update(zeta_meas=float(meas.zeta[j]), zeta_model=float(table.zeta[j]),
                     dzeta=float(table.zeta[j] / meas.zeta[j] - 1))
        out.append(e)
    return out


def _summary(nominal, ranked, path, conf, gap):
    """One sentence on what is claimed (and notes on bounds, confounding, pairs)."""
    notes = []
    claimed = path[-1] if len(path) > 1 else None
    if claimed is not None:
        text = "claimed: " + " + ".join(claimed.candidate) + " (" + _values_text(claimed.values) + ")"
        if not claimed.adequate:
            text += (f"; it explains part of the gap only (chi2 {claimed.chi2_fit:.3g} over {claimed.n} fitted "
                     f"residuals and {claimed.chi2_hold:.3g} over {claimed.n_hold} held out remain)")
        if claimed.at_bound:
            text += f"; AT ITS BOUND: {', '.join(claimed.at_bound)}"
            notes.append(f"the claimed {', '.join(claimed.at_bound)} sits at its physical bound: the effect may be "
                         "larger than the candidate allows, or another cause is at work")
        for c in conf:
            if c["a"][0] in claimed.candidate or c["b"][0] in claimed.candidate:
                other = c["b"] if c["a"][0] in claimed.candidate else c["a"]
                sep = c["separating"][0] if c["separating"] else None
                text += f"; or {' + '.join(other)}: the data cannot separate them"
                if sep:
                    text += (f" ({sep['mode']} {sep['electrodes']} would: {sep['f_a_hz']:.1f} against "
                             f"{sep['f_b_hz']:.1f} Hz)")
    elif not gap:
        text = (f"nothing claimed: the nominal model's misfit (chi2 {nominal.chi2_fit:.3g} over {nominal.n} "
                "residuals) is within the measurement and model-form uncertainty")
    else:
        top = ranked[0] if ranked else None
        text = "nothing claimed"
        if top is not None:
            text += f": {' + '.join(top.candidate)} ranks first but " + "; ".join(top.verdict or ["is not significant"])
    if path.stopped and claimed is not None and "degree of freedom" in path.stopped:
        notes.append("pairs of effects: " + path.stopped)
    return text, notes


def _values_text(values: dict) -> str:
    return ", ".join(f"{p} = {v:.3g}" for pv in values.values() for p, v in pv.items())


def _effects(r):
    return [(REGISTRY[n], r.values[n]) for n in r.candidate]


def _refit(base, meas, fit, hold, r):
    return attribution.fit_candidate(base, r.candidate, meas, fit, hold)


def _measures(table, meas, fit, hold) -> dict:
    def ferr(idx):
        return float(100 * np.mean(np.abs(table.f_hz[idx] / meas.f_hz[idx] - 1))) if len(idx) else None

    def zerr(idx):
        if meas.zeta is None or not len(idx):
            return None
        return float(100 * np.mean(np.abs(table.zeta[idx] / meas.zeta[idx] - 1)))
    return {"f_error_pct_fit": ferr(fit), "f_error_pct_hold": ferr(hold),
            "zeta_error_pct_fit": zerr(fit), "zeta_error_pct_hold": zerr(hold)}


def _row(r) -> dict:
    """A ranking row: the fit, its uncertainty and flags for implausible values."""
    flags = [f"{p} at its physical bound" for p in r.at_bound]
    flags += [f"{p} held at its nominal value (too few residuals to fit it)" for p in r.held]
    for key, (lo, hi) in r.uncertainty.items():
        if lo > 0 and hi / lo > 10:
            flags.append(f"{key} undetermined (1-sigma range spans a factor {hi / lo:.0f})")
    return {"candidate": list(r.candidate), "values": r.values, "uncertainty": r.uncertainty, "k": r.k, "n": r.n,
            "chi2_fit": r.chi2_fit, "chi2_hold": r.chi2_hold, "aic": r.aic, "bic": r.bic,
            "gap_fit": r.f_error_fit, "gap_hold": r.f_error_hold, "significant": r.significant,
            "adequate": r.adequate, "verdict": r.verdict, "implausible": flags}


def _localise(freq, H_meas, H_model, feat_meas):
    feat = frf_features(freq, H_model)
    errors = frf_errors(feat, feat_meas)
    trend = chain_trend(freq, H_model, H_meas, [feat_meas, feat])
    return {"features": feat, "errors": errors, "signature": classify(errors, trend),
            "bands": band_residuals(freq, H_model, H_meas, feat_meas.f_r)}


#: a peak's half-power band must hold at least this many grid steps for its damping ratio to be read
MIN_STEPS_PER_BAND = 2.0


def grid_resolution(freq_hz, feat) -> list[dict]:
    """Each resonance's half-power band (2 zeta f_r) against the local grid step (a fraction of f_r)."""
    f = np.asarray(freq_hz, float)
    out = []
    for i, (fr, z) in enumerate(zip(feat.f_r, feat.zeta)):
        k = int(np.clip(np.searchsorted(f, fr), 1, f.size - 1))
        step = float((f[k] - f[k - 1]) / fr)
        band = float(2 * z) if np.isfinite(z) else float("nan")
        out.append({"peak": i + 1, "f_hz": float(fr), "step": step, "band": band,
                    "resolved": bool(np.isfinite(band) and band >= MIN_STEPS_PER_BAND * step)})
    return out


def _frf_part(model, overrides, frf, holdout, sigma, max_effects, say, names, cache, model_form, refit) -> dict:
    from avc.gap.manifest import ModalData
    f = frf.freq_hz
    notes = []
    nominal_pred = FrfPredictor(model, f, overrides, frf.kind, frf.input, frf.output)
    nominal = nominal_pred.predict([])
    sign = polarity(nominal.H, frf.H)
    feat_meas = frf_features(f, frf.H)
    grid = grid_resolution(f, feat_meas)
    out = {"name": frf.name, "kind": frf.kind, "source": frf.source, "input": frf.input, "output": frf.output,
           "electrodes": frf.electrodes, "polarity": sign, "freq_hz": f, "features_measured": feat_meas,
           "grid": grid, "nominal": _localise(f, frf.H, sign * nominal.H, feat_meas)}
    # 1. the poles: structural and damping effects fitted on the FRF's own resonances
    n_peaks = feat_meas.f_r.size
    peak_hold = [h for h in holdout if h <= n_peaks]
    zeta = feat_meas.zeta if np.all(np.isfinite(feat_meas.zeta)) else None
    coarse = [g for g in grid if not g["resolved"]]
    if coarse:
        notes.append("FRF grid too coarse for the half-power bands of peak" + ("s " if len(coarse) > 1 else " ") +
                     ", ".join(f"{g['peak']} (step {100 * g['step']:.2f} % of f against a band of "
                               f"{100 * g['band']:.2f} %)" for g in coarse) +
                     ": their damping ratios are not fitted")
        zeta = None
    peaks = ModalData("frf peaks", feat_meas.f_r, zeta, None, modes=[Mode("bending", i + 1) for i in range(n_peaks)],
                      electrodes=frf.electrodes)
    say(f"correcting the poles and zeros on the FRF's {n_peaks} resonances and "
        f"{int(np.isfinite(feat_meas.f_a).sum())} antiresonances")
    modal_fem, _ranking = _predictors(model, overrides, [peaks], False, cache, say)
    mf = _model_form(modal_fem, [peaks], model_form, None, cache, say)
    meas_peaks = FeatureMeasured(feat_meas.f_r, feat_meas.f_a, zeta, sigma_zeta=PEAK_SIGMA_ZETA,
                                 sigma_model=None if mf is None else mf[0].sigma,
                                 labels=[f"peak {i + 1}" for i in range(n_peaks)], electrodes=frf.electrodes)
    features = FrfFeaturePredictor(FrfPredictor(model, f, overrides, frf.kind, frf.input, frf.output), n_peaks)
    poles = _modal_part(features, features, meas_peaks, peak_hold, max_effects, say, names, refit)
    structural = _effects(poles["_path"][-1])
    notes += poles.pop("_notes")
    out["poles"] = {k: v for k, v in poles.items() if not k.startswith("_")}
    # 2. what remains: chain and damping candidates on the FRF residual
    pred = FrfPredictor(model, f, overrides, frf.kind, frf.input, frf.output, base_effects=structural)
    aligned = pred.predict([])
    out["aligned"] = _localise(f, frf.H, sign * aligned.H, feat_meas)
    fit, hold = band_indices(f, feat_meas.f_r, peak_hold)
    meas = FrfMeasured(f, frf.H, sigma, sigma, sign)
    # the aligned model's own misfit is model form: judge the chain candidates against it (Birge ratio)
    r0 = meas.residuals(aligned, fit)
    birge = float(np.sqrt(max(1.0, np.sum(r0 ** 2) / max(r0.size - 1, 1))))
    meas = FrfMeasured(f, frf.H, sigma * birge, sigma * birge, sign)
    out["sigma_scale"] = birge
    if birge > 1:
        notes.append(f"the pole-corrected model misses the FRF by {birge:.3g} times the stated uncertainty: the "
                     "chain candidates are judged against that misfit (model form), not the stated uncertainty")
    candidates = [(n,) for n, e in REGISTRY.items() if e.kind == "chain"
                  and (frf.kind == "voltage" or not e.meta.get("sensor"))]
    say(f"ranking {len(candidates)} chain candidates on the FRF "
        f"({fit.size} fit, {hold.size} held-out points)")
    base, ranked = rank(pred, meas, candidates, fit, hold)
    path = forward_selection(pred, meas, fit, hold, candidates, max_effects=max_effects, ranked=(base, ranked))
    corrected = pred.predict(_effects(path[-1]))
    out["corrected"] = _localise(f, frf.H, sign * corrected.H, feat_meas)
    out["ranking"], out["path"] = [_row(r) for r in ranked], [_row(r) for r in path]
    out["stopped"] = path.stopped

    def lsd(H, idx):
        return log_spectral_distance(sign * H[idx], frf.H[idx]) if len(idx) else None
    curve = [{"effects": [], "lsd_fit": lsd(nominal.H, fit), "lsd_hold": lsd(nominal.H, hold)}]
    curve.append({"effects": [e.name for e, _ in structural], "lsd_fit": base.f_error_fit,
                  "lsd_hold": base.f_error_hold})
    curve += [{"effects": curve[1]["effects"] + list(r.candidate), "lsd_fit": r.f_error_fit,
               "lsd_hold": r.f_error_hold} for r in path[1:]]
    out["curve"] = curve
    out["_H"] = {"measured": frf.H, "nominal": sign * nominal.H, "corrected": sign * corrected.H}
    out["_notes"] = notes
    return out
