"""The diagnosis report: Markdown and JSON, with plots, written atomically into a folder.

For each prototype: the per-mode errors (nominal, top-ranked effect, selected
combination), the MAC of every mode pair where shapes were measured (pairs
below the threshold flagged), the ranking table (parameters, 1-sigma ranges,
implausible values flagged, AIC/BIC, significance, fit and held-out gap), the
gap curve of forward selection, and for an FRF its localisation (signature, peaks, zeros, k_eff^2,
band residuals), the pole correction, the chain ranking and a Bode diagram of
measured against nominal against corrected.

Every text that comes from the user's files (prototype, table and FRF names, sources, channel
names, file names, notes quoting them) is written through :func:`avc.report.document.escape` or
:func:`~avc.report.document.code_span`: a name such as ``<script>`` or ``a|b`` stays literal text
and cannot break a table.  Plot files are named after the prototype only when its name is a plain
file name (letters, digits, ``.``, ``_``, ``-``), otherwise ``prototype<N>``.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from avc.errors import one_line
from avc.io.files import atomic_write
from avc.report.document import code_span, escape

_PLAIN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,59}\Z")


def write_report(diagnoses, out_dir, plots: bool = True) -> dict:
    """Write ``report.md``, ``report.json`` and the PNGs; returns the JSON dict."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    diagnoses = diagnoses if isinstance(diagnoses, list) else [diagnoses]
    data = {"prototypes": [d.to_dict() for d in diagnoses]}
    lines = ["# Sim-to-real gap diagnosis", "", f"Model: {code_span(diagnoses[0].model)}.", ""]
    stems = _stems([d.prototype for d in diagnoses])
    for d, j, stem in zip(diagnoses, data["prototypes"], stems):
        lines += _prototype(d, j, out, plots, stem)
    atomic_write(out / "report.md", "\n".join(lines) + "\n")
    atomic_write(out / "report.json", json.dumps(data, indent=1) + "\n")
    return data


def _stems(names) -> list:
    """A plot-file stem per prototype: its name when plain and unique, else ``prototype<N>`` (a number no
    plain name of the report takes)."""
    plain = [n if _PLAIN.match(str(n)) and names.count(n) == 1 else None for n in names]
    used = {n for n in plain if n}
    out = []
    for i, n in enumerate(plain):
        k = i + 1
        while n is None and f"prototype{k}" in used:
            k += len(names)
        stem = n or f"prototype{k}"
        used.add(stem)
        out.append(stem)
    return out


def _title(text) -> str:
    """A plot title quoting user text: one line, no mathtext (``$`` literal)."""
    return one_line(text).replace("$", r"\$")


def _join(names) -> str:
    return escape(" + ".join(names))


def _fmt(x, spec=".3g"):
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    return format(x, spec)


def _values(values: dict) -> str:
    return escape("; ".join(f"{e}.{p} = {v:.3g}" for e, pv in values.items() for p, v in pv.items()) or "-")


def _ranking(rows, gap_name, scale=1.0) -> list:
    head = ["candidate", "fitted values", "1-sigma ranges", "k", "chi2 fit", "chi2 held out", "AIC", "BIC",
            "significant", f"{gap_name} fit", f"{gap_name} held out", "fitted on", "flags", "not claimed because"]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        ranges = escape("; ".join(f"{k} {lo:.3g}-{hi:.3g}" for k, (lo, hi) in r["uncertainty"].items()) or "-")
        out.append("| " + " | ".join([_join(r["candidate"]) or "nominal", _values(r["values"]), ranges,
                                      str(r["k"]), _fmt(r["chi2_fit"]), _fmt(r["chi2_hold"]), _fmt(r["aic"]),
                                      _fmt(r["bic"]), _fmt(r["significant"]), _fmt(_times(r["gap_fit"], scale), ".3f"),
                                      _fmt(_times(r["gap_hold"], scale), ".3f"), escape(r.get("fitted_on", "FEM")),
                                      escape("; ".join(r["implausible"]) or "-"),
                                      escape("; ".join(r.get("verdict", [])) or "-")])
                   + " |")
    return out


def _times(x, scale):
    return None if x is None else x * scale


def _modes_table(j) -> list:
    out = [("| mode | measured f (Hz) | nominal f (Hz) | error | top effect f (Hz) | error | selected f (Hz) "
            "| error | measured zeta | nominal zeta |"), "|" + "---|" * 10]
    for n, t, s in zip(j["errors_nominal"], j["errors_top"], j["errors_selected"]):
        out.append(f"| {escape(n['label'])} | {n['f_meas']:.1f} | {n['f_model']:.1f} | {100 * n['df']:+.2f} % "
                   f"| {t['f_model']:.1f} | {100 * t['df']:+.2f} % | {s['f_model']:.1f} | {100 * s['df']:+.2f} % "
                   f"| {_fmt(n['zeta_meas'])} | {_fmt(n['zeta_model'])} |")
    return out


def _measures(m) -> list:
    out = ["| model | mean abs f error fit | held out | mean abs zeta error fit | held out |", "|---|---|---|---|---|"]
    for name, v in m.items():
        out.append(f"| {name} | {_fmt(v['f_error_pct_fit'], '.2f')} % | {_fmt(v['f_error_pct_hold'], '.2f')} % "
                   f"| {_fmt(v['zeta_error_pct_fit'], '.1f')} % | {_fmt(v['zeta_error_pct_hold'], '.1f')} % |")
    return out


def _model_form(forms) -> list:
    out = ["Model-form error per mode (relative; `avc.gap.modelform`): the change of each refinement, the "
           "discretisation estimate, the calibration against an independent nominal when given, and the sigma "
           "added to the measurement's in every residual:", "",
           "| mode | condition | beam x2 | section x2 | other rule | discretisation | calibration | sigma used |",
           "|---|---|---|---|---|---|---|---|"]
    for m in forms:
        cal = m.get("calibration", {}).get("error")
        for i, lab in enumerate(m["labels"]):
            p = m["parts"]
            out.append(f"| {escape(lab)} | {escape(m['electrodes'])} | {100 * p['beam'][i]:+.3f} % | {100 * p['section'][i]:+.3f} % "
                       f"| {100 * p['rule'][i]:+.3f} % | {100 * m['sigma_disc'][i]:.3f} % | "
                       f"{'-' if cal is None else f'{100 * cal[i]:+.3f} %'} | {100 * m['sigma'][i]:.3f} % |")
    return out + [""]


def _confounded(conf) -> list:
    out = []
    for c in conf:
        a, b = _join(c["a"]), _join(c["b"])
        line = f"- **{a}** and **{b}** explain these data equally well (scores {c['bic'][0]:.3g} and {c['bic'][1]:.3g}) " \
               "and predict the same modes within their uncertainty: the data cannot separate them."
        if c["separating"]:
            seps = "; ".join(f"{escape(s['mode'])} ({escape(s['electrodes'])}): {s['f_a_hz']:.1f} Hz against {s['f_b_hz']:.1f} Hz "
                             f"({100 * s['difference']:+.2f} %, {s['z']:.1f} sigma)" for s in c["separating"])
            line += f" Measurements that would: {seps}."
        out.append(line)
    return out + ([""] if out else [])


def _mac_table(sh) -> list:
    out = [(f"Mode pairing by frequency and MAC ({sh['points']} measured points, {code_span(sh['file'])}; "
            f"pairs with MAC below {sh['min_mac']} flagged):"), "",
           "| measured mode | f (Hz) | model mode | f (Hz) | error | MAC | by frequency alone | flag |",
           "|" + "---|" * 8]
    for p in sh["pairs"]:
        out.append(f"| {escape(p['mode'])} | {p['f_meas']:.1f} | {escape(p['model_mode'])} | {p['f_model']:.1f} "
                   f"| {100 * p['df']:+.2f} % | {p['mac']:.3f} | {escape(p['by_frequency'] or '-')} "
                   f"| {'**MAC < ' + str(sh['min_mac']) + '**' if p['low_mac'] else '-'} |")
    if sh["unpaired"]:
        out += ["", f"Unpaired measured modes: {escape(', '.join(map(str, sh['unpaired'])))}."]
    return out + [""]


def _modal(d, j, out, plots, stem) -> list:
    conds = sorted(set(j["electrodes"]))
    lines = [f"### Modal table{'s' if len(j['tables']) > 1 else ''} {', '.join(map(code_span, j['tables']))} "
             f"({escape(j['source'] or 'no source given')}; electrical condition {escape(', '.join(conds))})", "",
             f"**Summary: {escape(j['summary'])}.**", "", *_modes_table(j), "",
             *(_model_form(j["model_form"]) if j.get("model_form") else
               ["Model-form error not estimated: the residuals carry the measurement uncertainty only.", ""]),
             (f"Nominal chi2 {j['nominal_chi2']:.3g} over {j['n_fit']} fitted residuals: "
              + ("beyond" if j["gap_beyond_uncertainty"] else "within") + " the total uncertainty."), "",
             *(_mac_table(j["shapes"]) if "shapes" in j else []),
             "Gap measures (fit and held-out modes):", "", *_measures(j["measures"]), "",
             "Ranking (best BIC first; mean abs frequency error in %):", "",
             *_ranking(j["ranking"], "f error %", 100), "",
             "Forward selection: " + " -> ".join(_join(r["candidate"]) or "nominal" for r in j["path"])
             + (f" (stopped: {escape(j['stopped'])})" if j.get("stopped") else ""), "",
             *_confounded(j.get("confounded", []))]
    if "surrogate_accuracy" in j:
        worst = max(j["surrogate_accuracy"].values())
        lines += [(f"Ranked on surrogates (largest interpolation error {100 * worst:.2f} %); the rows "
                   "marked FEM re-fitted on the FEM, and forward selection run on the FEM among them."), ""]
    if plots:
        from avc.plots.gap import plot_gap_curve, plot_mode_errors
        labels = [e["label"] for e in j["errors_nominal"]]
        names = {"nominal": "nominal", "top": "top-ranked effect", "selected": "forward selection"}
        errs = {label: [100 * e["df"] for e in j[f"errors_{k}"]] for k, label in names.items()}
        name = f"{stem}_modes.png"
        plot_mode_errors(labels, errs, out / name, title=_title(f"{d.prototype}: frequency error per mode"))
        curve = f"{stem}_gap_curve.png"
        plot_gap_curve([" + ".join(c["effects"]) or "nominal" for c in j["curve"]],
                       [c["f_error_pct_fit"] for c in j["curve"]], [c["f_error_pct_hold"] for c in j["curve"]],
                       out / curve, "mean abs f error (%)", _title(f"{d.prototype}: gap as effects are added"))
        lines += [f"![per-mode errors]({name})", "", f"![gap curve]({curve})", ""]
    return lines


def _signature(label, loc) -> list:
    s = loc["signature"]
    scores = ", ".join(f"{k} {v:.2f}" for k, v in s["scores"].items())
    return [f"- {escape(label)}: **{escape(s['label'])}** (scores {scores}; present: "
            f"{escape(', '.join(s['present']) or 'none')})"]


def _frf(d, j, out, plots, stem) -> list:
    lines = [f"### FRF {code_span(j['name'])} ({escape(j['kind'])}, {escape(j['input'])} -> {escape(j['output'])}; "
             f"{escape(j['source'])})", ""]
    if j["polarity"] < 0:
        lines += [("The measured FRF has the opposite sign to the model's (electrode wiring or poling "
                   "convention); compared with the sign inverted."), ""]
    lines += ["Signature of the departure:", "", *_signature("nominal model", j["nominal"]),
              *_signature("poles corrected (" + (" + ".join(j["poles"]["path"][-1]["candidate"]) or "none") + ")",
                          j["aligned"]),
              *_signature("chain effects added", j["corrected"]), "",
              ("| peak | f_r meas (Hz) | f_r model (Hz) | f_a meas (Hz) | f_a model (Hz) | k_eff^2 meas "
               "| k_eff^2 model | zeta meas | zeta model | residue error |"), "|" + "---|" * 10]
    for e in j["nominal"]["errors"]:
        lines.append(f"| {escape(e['label'])} | {e['f_meas']:.1f} | {e['f_model']:.1f} | {_fmt(e['fa_meas'], '.1f')} "
                     f"| {_fmt(e['fa_model'], '.1f')} | {_fmt(e['k2_meas'])} | {_fmt(e['k2_model'])} "
                     f"| {_fmt(e['zeta_meas'])} | {_fmt(e['zeta_model'])} | {_fmt(e['dresidue'], '+.2f')} |")
    lines += ["", "Band residuals, model - measured (nominal / corrected):", "",
              "| band (Hz) | mean dB | RMS dB | mean deg | RMS deg |", "|---|---|---|---|---|"]
    for a, b in zip(j["nominal"]["bands"], j["corrected"]["bands"]):
        lines.append(f"| {a['band_hz'][0]:.0f}-{a['band_hz'][1]:.0f} | {a['mag_db_mean']:+.2f} / "
                     f"{b['mag_db_mean']:+.2f} | {a['mag_db_rms']:.2f} / {b['mag_db_rms']:.2f} | "
                     f"{a['phase_deg_mean']:+.1f} / {b['phase_deg_mean']:+.1f} | {a['phase_deg_rms']:.1f} / "
                     f"{b['phase_deg_rms']:.1f} |")
    lines += ["", "Pole correction on the FRF's resonances:", "", *_ranking(j["poles"]["ranking"][:5], "f error %", 100), "",
              "Chain candidates on the FRF residual (gap = log-spectral distance, Np/rad):", "",
              *_ranking(j["ranking"], "LSD"), "", "Gap curve (log-spectral distance):", "",
              "| effects | fit | held out |", "|---|---|---|"]
    lines += [f"| {_join(c['effects']) or 'nominal'} | {_fmt(c['lsd_fit'], '.3f')} | {_fmt(c['lsd_hold'], '.3f')} |"
              for c in j["curve"]]
    lines.append("")
    if plots:
        from avc.plots.gap import plot_frfs, plot_gap_curve
        H = d.frf["_H"]
        name = f"{stem}_frf.png"
        plot_frfs(j["freq_hz"], {"measured": H["measured"], "nominal": H["nominal"], "corrected": H["corrected"]},
                  out / name, _title(f"{d.prototype}: {j['input']} -> {j['output']}"))
        curve = f"{stem}_frf_gap_curve.png"
        plot_gap_curve([" + ".join(c["effects"]) or "nominal" for c in j["curve"]], [c["lsd_fit"] for c in j["curve"]],
                       [c["lsd_hold"] for c in j["curve"]], out / curve, "log-spectral distance",
                       _title(f"{d.prototype}: FRF gap as effects are added"))
        lines += [f"![FRF]({name})", "", f"![FRF gap curve]({curve})", ""]
    return lines


def _prototype(d, j, out, plots, stem) -> list:
    lines = [f"## Prototype {escape(d.prototype)}", "", f"Held-out modes: {d.holdout or 'none'}.", ""]
    if j["modal"]:
        lines += _modal(d, j["modal"], out, plots, stem)
    if j["frf"]:
        lines += _frf(d, j["frf"], out, plots, stem)
    lines += [f"Note: {escape(n)}" for n in d.notes]
    return lines + [""]
