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
from avc.gap import attribution
from avc.gap.attribution import Measured, forward_selection, rank
from avc.gap.effects import REGISTRY
from avc.gap.frf import (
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
    modal_errors,
    shape_pairs,
)
from avc.gap.manifest import check_channels, load_manifest
from avc.gap.predict import read_raw
from avc.gap.predict import Predictor
from avc.io.model import validate_model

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
             cache=None) -> Diagnosis:
    """Diagnose ``prototype`` of ``manifest`` against ``model`` (module docstring).

    Parameters
    ----------
    model : model file path; ``overrides`` as for ``--set`` (e.g. a coarser mesh).
    manifest : manifest path (or a loaded :class:`~avc.gap.manifest.Manifest`).
    holdout : 1-based mode numbers held out of every fit.
    prototype : its name (default: the manifest's first).
    modal_table : name of the modal table (default: the prototype's first).
    use_zeta : fit damping ratios too (when the table has them).
    surrogate : rank on Chebyshev surrogates of the FEM (:mod:`avc.gap.surrogate`); the
        ``refit`` leading candidates (:data:`REFIT` by default) are then re-fitted and re-ranked
        on the FEM itself, and forward selection runs on the FEM among them and the damping
        candidates (which the surrogates represent exactly).
    frf_sigma : log-magnitude (Np) and phase (rad) uncertainty of the FRF residuals.
    candidates : names of the structural and damping effects to consider (default: all).
    progress : callable taking one message, or None.
    cache : dict shared between calls (:func:`diagnose_all`) to re-use predictors and surrogates.
    """
    say = progress or (lambda _msg: None)
    man = manifest if hasattr(manifest, "prototypes") else load_manifest(manifest)
    proto = man.prototype(prototype)
    holdout = sorted(int(h) for h in holdout)
    cache = {} if cache is None else cache
    get = _predictors(model, overrides, surrogate, cache, say, refit)
    check_channels(man, read_raw(model), model)
    diag = Diagnosis(str(model), proto.name, holdout)
    names = _names(candidates, ("structure", "damping"))
    if proto.modal:
        table = _table(proto, modal_table)
        _indices(len(table.f_hz), holdout)
        say(f"{proto.name}: modal table {table.name!r}, {len(table.f_hz)} modes")
        meas = table.measured(use_zeta=use_zeta)
        shapes = None if table.shapes is None else _shape_part(model, overrides, table, cache, say)
        diag.modal = {"table": table.name, "source": table.source, "f_hz": meas.f_hz, "zeta": meas.zeta,
                      **_modal_part(get, meas, holdout, max_effects, say, names)}
        if shapes is not None:
            diag.modal["shapes"] = shapes
            diag.notes += _shape_notes(shapes)
    if proto.frf:
        frf = proto.frf[0]
        say(f"{proto.name}: FRF {frf.name!r} ({frf.kind}, {frf.freq_hz.size} points)")
        diag.frf = _frf_part(model, overrides, get, frf, holdout, frf_sigma, max_effects, say, names)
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


def _predictors(model, overrides, surrogate, cache, say, refit):
    """``get(n)`` -> (FEM predictor, ranking predictor) of the first n bending modes, cached;
    ``get.refit``: how many leading candidates to re-fit on the FEM after a surrogate ranking."""
    def get(n):
        if n not in cache:
            base = Predictor(model, overrides, modes=(("bending", n),))
            ranking = base
            if surrogate:
                from avc.gap.surrogate import SurrogatePredictor
                say(f"building surrogates of the FEM ({n} modes) over every candidate's box")
                ranking = SurrogatePredictor(base)
            cache[n] = (base, ranking)
        return cache[n]
    get.refit = refit
    return get


def _shape_part(model, overrides, table, cache, say) -> dict:
    """The nominal model's modes sampled where ``table``'s shapes were measured, paired by MAC."""
    if "shapes" not in cache:
        p = Predictor(model, overrides)
        structure = build_structure(validate_model(copy.deepcopy(p.raw), file=p.path))
        cache["shapes"] = (structure, structure.modal(p.n_modes, electrodes=p.electrodes))
    structure, modes = cache["shapes"]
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


def _sample_row(structure, sh, k):
    """The row of the interpolation matrix giving measured component k; DataFileError off the model."""
    try:
        return structure.interpolation(sh.points_m[k], key=sh.key)[int(sh.dirs[k])]
    except ModelFileError:
        x, y, z = 1e3 * sh.points_m[k]
        raise DataFileError(f"point ({x:g}, {y:g}, {z:g}) mm is outside the model "
                            f"{str(structure.spec.get('_file'))!r}", file=sh.file, key=sh.key,
                            line=int(sh.lines[k])) from None


def _shape_notes(shapes) -> list:
    """Notes on pairs of low MAC and on measured modes whose MAC partner is not bending mode j."""
    notes = [f"measured mode {p['mode']} pairs with the model's {p['model_mode']} at MAC {p['mac']:.2f}, "
             f"below {shapes['min_mac']}" for p in shapes["pairs"] if p["low_mac"]]
    notes += [f"by MAC, measured mode {p['mode']} is the model's {p['model_mode']}, but the ranking compares it "
              f"with bending {p['mode']}" for p in shapes["pairs"] if p["model_mode"] != f"bending {p['mode']}"]
    if shapes["unpaired"]:
        notes.append(f"measured modes {shapes['unpaired']} have no model mode within a factor 2 in frequency")
    return notes


def _table(proto, name):
    if name is None:
        return proto.modal[0]
    for t in proto.modal:
        if t.name == name:
            return t
    raise InvalidRequestError(f"prototype {proto.name!r} has no modal table {name!r}; it has "
                              f"{', '.join(t.name for t in proto.modal)}", key="--table")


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


def _modal_part(get, meas, holdout, max_effects, say, names) -> dict:
    """Ranking, forward selection and gap measures on a modal table (private keys: the FitResults)."""
    base, predictor = get(len(meas.f_hz))
    fit, hold = _indices(len(meas.f_hz), holdout)
    candidates = [(n,) for n in names if meas.zeta is not None or REGISTRY[n].kind != "damping"]
    say(f"ranking candidates on {len(meas.f_hz)} modes (fit {[i + 1 for i in fit]}, held out {holdout})")
    nominal, ranked = rank(predictor, meas, candidates, fit_idx=fit, hold_idx=hold)
    on_fem = {r.candidate for r in ranked}
    if predictor is not base:
        # damping-only fits are exact on the surrogates (same nominal frequencies); re-fit the leading others
        on_fem = {r.candidate for r in ranked[:get.refit]} | \
            {r.candidate for r in ranked if REGISTRY[r.candidate[0]].kind == "damping"}
        say(f"re-fitting the {get.refit} leading candidates on the FEM; forward selection among them on the FEM")
        nominal = attribution.nominal(base, meas, fit, hold)
        ranked = attribution.flag_and_sort(nominal, [_refit(base, meas, fit, hold, r) if r.candidate in on_fem
                                                     else r for r in ranked])
    pool = [r for r in ranked if r.candidate in on_fem]
    path = forward_selection(base, meas, fit, hold, candidates, max_effects=max_effects, ranked=(nominal, pool))
    out = {"ranking": [dict(_row(r), fitted_on="FEM" if r.candidate in on_fem else "surrogate") for r in ranked],
           "path": [_row(r) for r in path]}
    if predictor is not base:
        out["surrogate_accuracy"] = predictor.accuracy()
    tables = {"nominal": base.predict([]), "top": base.predict(_effects(ranked[0])),
              "selected": base.predict(_effects(path[-1]))}
    for name, t in tables.items():
        out[f"{name}_f_hz"], out[f"{name}_zeta"] = t.f_hz, t.zeta
        out[f"errors_{name}"] = modal_errors(t, meas.f_hz, meas.zeta)
    out["measures"] = {name: _measures(t, meas, fit, hold) for name, t in tables.items()}
    out["curve"] = [dict(effects=list(r.candidate), **_measures(base.predict(_effects(r)), meas, fit, hold))
                    for r in path]
    out["_path"], out["_top"] = path, ranked[0]
    return out


def _effects(r):
    return [(REGISTRY[n], r.values[n]) for n in r.candidate]


def _refit(base, meas, fit, hold, r):
    fr = attribution.fit_candidate(base, r.candidate, meas, fit, hold)
    fr.significant = r.significant
    return fr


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
    for key, (lo, hi) in r.uncertainty.items():
        if lo > 0 and hi / lo > 10:
            flags.append(f"{key} undetermined (1-sigma range spans a factor {hi / lo:.0f})")
    return {"candidate": list(r.candidate), "values": r.values, "uncertainty": r.uncertainty, "k": r.k, "n": r.n,
            "chi2_fit": r.chi2_fit, "chi2_hold": r.chi2_hold, "aic": r.aic, "bic": r.bic,
            "gap_fit": r.f_error_fit, "gap_hold": r.f_error_hold, "significant": r.significant,
            "implausible": flags}


def _localise(freq, H_meas, H_model, feat_meas):
    feat = frf_features(freq, H_model)
    errors = frf_errors(feat, feat_meas)
    trend = chain_trend(freq, H_model, H_meas, [feat_meas, feat])
    return {"features": feat, "errors": errors, "signature": classify(errors, trend),
            "bands": band_residuals(freq, H_model, H_meas, feat_meas.f_r)}


def _frf_part(model, overrides, get, frf, holdout, sigma, max_effects, say, names) -> dict:
    f = frf.freq_hz
    nominal_pred = FrfPredictor(model, f, overrides, frf.kind, frf.input, frf.output)
    nominal = nominal_pred.predict([])
    sign = polarity(nominal.H, frf.H)
    feat_meas = frf_features(f, frf.H)
    out = {"name": frf.name, "kind": frf.kind, "source": frf.source, "input": frf.input, "output": frf.output,
           "polarity": sign, "freq_hz": f, "features_measured": feat_meas,
           "nominal": _localise(f, frf.H, sign * nominal.H, feat_meas)}
    # 1. the poles: structural and damping effects fitted on the FRF's own resonances
    n_peaks = feat_meas.f_r.size
    peak_hold = [h for h in holdout if h <= n_peaks]
    zeta = feat_meas.zeta if np.all(np.isfinite(feat_meas.zeta)) else None
    peaks = Measured(feat_meas.f_r, zeta, sigma_zeta=PEAK_SIGMA_ZETA)
    say(f"correcting the poles on the FRF's {n_peaks} resonances")
    poles = _modal_part(get, peaks, peak_hold, max_effects, say, names)
    structural = _effects(poles["_path"][-1])
    out["poles"] = {k: v for k, v in poles.items() if not k.startswith("_")}
    # 2. what remains: chain and damping candidates on the FRF residual
    pred = FrfPredictor(model, f, overrides, frf.kind, frf.input, frf.output, base_effects=structural)
    aligned = pred.predict([])
    out["aligned"] = _localise(f, frf.H, sign * aligned.H, feat_meas)
    meas = FrfMeasured(f, frf.H, sigma, sigma, sign)
    fit, hold = band_indices(f, feat_meas.f_r, peak_hold)
    candidates = [(n,) for n, e in REGISTRY.items() if e.kind == "chain"
                  and (frf.kind == "voltage" or not e.meta.get("sensor"))]
    say(f"ranking {len(candidates)} chain candidates on the FRF "
        f"({fit.size} fit, {hold.size} held-out points)")
    base, ranked = rank(pred, meas, candidates, fit, hold)
    path = forward_selection(pred, meas, fit, hold, candidates, max_effects=max_effects)
    corrected = pred.predict(_effects(path[-1]))
    out["corrected"] = _localise(f, frf.H, sign * corrected.H, feat_meas)
    out["ranking"], out["path"] = [_row(r) for r in ranked], [_row(r) for r in path]

    def lsd(H, idx):
        return log_spectral_distance(sign * H[idx], frf.H[idx]) if len(idx) else None
    curve = [{"effects": [], "lsd_fit": lsd(nominal.H, fit), "lsd_hold": lsd(nominal.H, hold)}]
    curve.append({"effects": [e.name for e, _ in structural], "lsd_fit": base.f_error_fit,
                  "lsd_hold": base.f_error_hold})
    curve += [{"effects": curve[1]["effects"] + list(r.candidate), "lsd_fit": r.f_error_fit,
               "lsd_hold": r.f_error_hold} for r in path[1:]]
    out["curve"] = curve
    out["_H"] = {"measured": frf.H, "nominal": sign * nominal.H, "corrected": sign * corrected.H}
    return out
