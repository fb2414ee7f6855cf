"""The content of the ``avc run`` report: one section per step, its status, numbers and figures.

References
----------
Thesis Chapter 3 (the sections are in the order of the case study); ``docs/pipeline.md``.
"""

from __future__ import annotations

import math

from avc.report.document import Report, code_span, escape
from avc.report.verdict import LoopVerdict, verdict_sentence

#: rad/s to Hz
_HZ = 1 / (2 * math.pi)


def build_report(ctx, records) -> Report:
    """The report of a run: the step table, one section per step, timings and files."""
    model = ctx.values.get("model")
    rep = Report(f"avc report: {model.name if model else 'run'}")
    workers = set(ctx.values.get("in_workers", ()))
    total = ctx.values.get("wall_s", sum(r.seconds for r in records))
    rep.paragraph("Steps and their times (a failed step keeps its message; the steps that need it are skipped"
                  + ("; the steps marked (worker) ran in a worker process beside the others, `run.parallel`, "
                     "so the step times add up to more than the wall time" if workers else "") + "):")
    rep.table(["step", "status", "time (s)", "message"],
              [[r.name + (" (worker)" if r.name in workers else ""),
                f"**{r.status}**" if r.status != "ok" else r.status, f"{r.seconds:.2f}",
                escape(r.message) if r.message else ""] for r in records]
              + [["imports (before the steps)", "", f"{ctx.values.get('imports_s', 0.0):.2f}", ""],
                 ["all steps (wall time)", "", f"{total:.2f}", ""]])
    for i, r in enumerate(records, 1):
        rep.heading(f"{i}. {r.title[0].upper()}{r.title[1:]}")
        if r.status != "ok":
            rep.paragraph(f"**{r.status.upper()}**: {escape(r.message)}")
            continue
        SECTIONS[r.name](rep, r.summary, ctx)
    _verdicts(rep, {r.name: r.summary for r in records if r.status == "ok"}, ctx)
    rep.heading("Files in this folder")
    rep.table(["file", "what"], [[f"[{f}]({f})", _what(f)] for f in ctx.files + ["report.md", "report.html"]])
    return rep


def _verdicts(rep, done, ctx):
    """One sentence per controller: stable or not on the ROM (continuous), on the full model
    (continuous, with the loop delay), in the sampled loop and in the analog loop of the full model,
    each with its margin (step ``designs``: every designed controller and the thesis's PDs); the
    Ziegler-Nichols PD (an ideal derivative, which has no continuous realisation with the full model's
    feedthrough) from the ROM's margins (step ``loop_margins``) and the sampled loop (step
    ``simulate``)."""
    ev = done.get("designs", {}).get("evaluation", {})
    if not ev and "loop_margins" not in done:
        return
    band, ts = (ctx.opt["fmin_hz"], ctx.opt["fmax_hz"]), ctx.opt["dt_s"]
    rep.heading("Verdict per controller")
    rep.paragraph("Each controller on the ROM (continuous), on the full model (continuous, with the loop delay), "
                  "in the sampled loop and in the analog loop of the full model, with its margin; where the loops "
                  "disagree, the sentence says why.")
    for name, checks in ev.items():
        by = {c["name"]: c for c in checks}
        verdicts = []
        if "ROM" in by:
            c = by["ROM"]
            verdicts.append(LoopVerdict("rom", c["stable_continuous"], f"Ms {_g(c['Ms'])}", c.get("abscissa_f_hz")))
        if "full model" in by:
            c = by["full model"]
            verdicts.append(LoopVerdict("full", c["stable_continuous"], f"Ms {_g(c['Ms'])}", c.get("abscissa_f_hz")))
            if c["radius"] is not None:
                verdicts.append(LoopVerdict("sampled", c["stable_sampled"], f"largest |z| {c['radius']:.6g}",
                                            c["radius_f_hz"]))
            if c["analog_abscissa"] is not None:
                verdicts.append(LoopVerdict("analog", c["stable_analog"],
                                            f"rightmost pole {c['analog_abscissa']:.4g} 1/s", c.get("analog_f_hz")))
        if verdicts:
            rep.paragraph(escape(verdict_sentence(name, verdicts, band, ts)))
    sampled = done.get("simulate", {}).get("sampled_stability", {})
    for label, d in done.get("loop_margins", {}).items():
        if label != "Ziegler-Nichols":
            continue
        m, sens = d["margins"], d["sensitivity"]
        verdicts = [LoopVerdict("rom", m["stable"], f"Ms {_g(sens['Ms'])}, PM {_g(m['pm'])} deg")]
        if label in sampled:
            z = sampled[label]
            verdicts.append(LoopVerdict("sampled", z["stable"], f"largest |z| {z['max_abs_z']:.6g}", z["f_hz"]))
        rep.paragraph(escape(verdict_sentence(label, verdicts, band, ts)))


def _g(x, digits=4):
    if x is None:
        return "-"
    if isinstance(x, str):
        return x
    return "inf" if math.isinf(x) else f"{x:.{digits}g}"


def _ms(seconds) -> str:
    return f"{1e3 * seconds:.1f}" if math.isfinite(seconds) else "not settled within the record"


def _build(rep, s, ctx):
    over = ", ".join(code_span(f"{k}={v}") for k, v in s["overrides"]) or "none"
    rep.paragraph(f"Model {code_span(s['model'])} from {code_span(s['file'])} (copied here): {s['nodes']} nodes, "
                  f"{s['dofs']} DOFs. Overrides: {over}.")


#: What each electrical condition of the modal analysis means (avc.cuf.electrodes).
_CONDITIONS = {"open": "sensor electrodes floating (open circuit), actuator electrodes grounded "
                       "(a voltage source at 0 V), as the loop sees the plate",
               "short": "every electrode at 0 V (short-circuited patches)",
               "thesis": "every potential free except the grounded faces (Table 6's conditions)"}


#: Relative difference of the ROM's and the model's static gains above which the report says so.
STATIC_GAIN_TOLERANCE = 0.02


def _modes(rep, s, ctx):
    cond = s.get("electrodes", "open")
    rep.paragraph(f"Electrical condition: **{cond}**, {_CONDITIONS.get(cond, cond)}. The condition moves the "
                  "bending frequencies by about 1 % (`avc modal --electrodes short|open|thesis`; docs/cuf.md).")
    rep.table(["mode", "f (Hz)", "kind"], [[i, f"{m['f_hz']:.3f}", m["kind"]]
                                          for i, m in enumerate(s["modes"], 1)])
    for f in [f for f in ctx.files if f.startswith("mode") and f.endswith(".png")]:
        rep.figure(f, f"Mode shape {f[4:-4]}")
    rep.paragraph("Mesh and mode shapes for ParaView: `modes.vtu`.")


def _frf(rep, s, ctx):
    rep.paragraph(f"{code_span(s['input'])} -> {code_span(s['output'])}, {s['points']} log-spaced points over "
                  f"{s['f_min_hz']:g}-{s['f_max_hz']:g} Hz, Rayleigh damping alpha = "
                  f"{s['rayleigh'][0]:g} 1/s, beta = {s['rayleigh'][1]:g} s (Table 11), "
                  f"{s['method']} method. Static gain (one stiffness solve): {s['static_gain']:.4g} V/V; "
                  f"response at {s['f_min_hz']:g} Hz: {s['response_at_f_min']:.4g} V/V. Peak "
                  f"{s['peak']['magnitude']:.4g} V/V at {s['peak']['f_hz']:.2f} Hz. Data: `frf.csv`.")
    rep.figure("frf.png", "Actuator -> sensor FRF of the model")


def _fit(rep, s, ctx):
    rep.paragraph(f"{s['n_poles']} poles, {s['n_zeros']} zeros, {s['n_points']} points: fit "
                  f"{s['fit_percent']:.2f} % (eq. 2.76), MSE {_g(s['mse'])}, FPE {_g(s['fpe'])}, "
                  f"AIC {s['aic']:.1f}, BIC {s['bic']:.1f}. Coefficients: `fit.json`.")
    static = ctx.values["frf"].static_gain
    rep.paragraph(f"**Loop polarity.** The model's raw actuator -> sensor static gain is {static:.4g} "
                  f"V/V and the ROM's {s['dc_gain_raw']:.4g} V/V; the thesis's ROM (eq. 3.4) has a "
                  f"positive one. Every loop below is "
                  f"`u = -C(s) y` around G = {s['polarity']:+d} x ROM (static gain "
                  f"{s['dc_gain_loop']:.4g} V/V): margins, tuning, the circuits and the time "
                  "simulation (whose sensor is read with the same sign) use this one polarity.")
    mismatch = s["dc_gain_raw"] / static - 1 if static else 0.0
    if abs(mismatch) > STATIC_GAIN_TOLERANCE:
        rep.paragraph(f"**The ROM's static gain is {mismatch:+.1%} off the model's.** The fit weights the "
                      f"{ctx.opt['fmin_hz']:g}-{ctx.opt['fmax_hz']:g} Hz band and does not hold s = 0: below "
                      f"{ctx.opt['fmin_hz']:g} Hz the ROM is not the model, and a controller's static action "
                      "(Kp, the static deflection of eqs. 2.80-2.84) on the ROM is off by as much. The designs "
                      "below are checked on the full model, which carries the exact static gain.")
    rep.table(["mode", "wn (rad/s)", "f (Hz)", "zeta (1e-3)", "residue r (1e-3)"],
              [[i, f"{m['wn_rad_s']:.5g}", f"{m['f_hz']:.5g}", f"{1e3 * m['zeta']:.4g}",
                f"{1e3 * m['residue']:.4g}"] for i, m in enumerate(s["modes"], 1)])
    rep.figure("fit.png", "FRF data against the ROM")


def _rad_hz(w, digits=5):
    """``w`` (rad/s) and ``w / 2 pi`` (Hz), two cells."""
    if w is None or isinstance(w, str):
        return [_g(w), _g(w)]
    return [_g(w, digits), _g(w * _HZ, digits)]


def _margin_rows(label, d):
    m, s = d["margins"], d["sensitivity"]
    return [escape(label), "yes" if m["stable"] else "**NO**", _g(m["gm"]), _g(m["pm"]),
            *_rad_hz(m.get("pm_frequency")),
            _g(m["dm"] * 1e6 if isinstance(m["dm"], float) else m["dm"]), _g(s["Ms"]),
            *_rad_hz(s["w_ms"])]


_MARGIN_HEAD = ["loop", "stable", "GM", "PM (deg)", "at (rad/s)", "at (Hz)", "DM (us)", "Ms",
                "w at Ms (rad/s)", "at (Hz)"]
_CROSS_HEAD = ["loop", "crossover (rad/s)", "crossover (Hz)", "PM (deg)", "DM (us)"]
_HEADLINE = ("GM, PM and DM are the margins nearest to instability (smallest |log GM|, smallest "
             "|PM|, smallest DM, as MATLAB's `margin`); every crossover is listed below.")


def _crossovers(label, m):
    return [[escape(label), f"{w:.5g}", f"{w * _HZ:.5g}", f"{p:.2f}", f"{d * 1e6:.1f}"]
            for w, p, d in zip(m["pm_frequencies"], m["phase_margins"], m["delay_margins"])]


def _margins(rep, s, ctx):
    rep.table(_MARGIN_HEAD, [_margin_rows("plant alone (C = 1)", s)])
    rep.paragraph(_HEADLINE)
    rep.table(_CROSS_HEAD, _crossovers("plant alone", s["margins"]))
    rep.table(["|S| peak (rad/s)", "(Hz)", "dB", "robustness radius 1/M"],
              [[*_rad_hz(p["w_rad_s"]), f"{p['dB']:.2f}", f"{p['radius']:.3f}"]
               for p in s["sensitivity"]["peaks"]])
    rep.figure("margins_plant.png", "Bode with margins, |S| and |T|, Nyquist with robustness circles")


def _zn(rep, s, ctx):
    u, c = s["ultimate"], s["controller"]
    rep.paragraph(f"Ultimate gain Ku = {u['Ku']:.4g}, Tu = {1e3 * u['Tu']:.4g} ms "
                  f"({u['method']}); Table 2 PD row: Kp = {c['kp']:.4g}, Kd = {c['kd']:.4g} s "
                  "(ideal derivative).")


def _zeta(x):
    return "-" if x is None else f"{1e3 * x:.2f}"


def _hz(x):
    return "-" if x is None else f"{x:.1f}"


def _yes(flag):
    return "yes" if flag else "**NO**"


def _tune(rep, s, ctx):
    st = s["settings"]
    targets = ", ".join(f"{f:.1f}" for f in st["targets_hz"][st["plants"].index("full model")]) \
        if "full model" in st["plants"] else ", ".join(f"{f:.1f}" for f in st["targets_hz"][0])
    rep.paragraph(f"**{s['law']}**, designed for the {s['objective']} of the target modes "
                  f"(modes {', '.join(str(m) for m in st['target_modes'])} among those the actuator-sensor pair "
                  f"sees: {targets} Hz on the full model) on every plant at once: Ms <= {st['ms_max']:g}, "
                  f"closed-loop stability of the continuous loop ({1e6 * st['delay']:g} us delay), of the "
                  f"sampled loop ({1e6 * st['ts']:g} us, Tustin controller, one sample of computation) and of "
                  f"the analog loop (op-amp stages, sensing high-pass), |u + d| <= {st['rails']:g} V for a "
                  f"{st['disturbance']:g} V step on the actuator, gain signs free within "
                  + ", ".join(f"{k} in [{lo:g}, {hi:g}]" for k, (lo, hi) in st["bounds"].items())
                  + f". Sign convention: u = -C(s) y around the loop plant (static gain > 0); Kp < 0 is positive "
                  f"position feedback. Worst target damping {_zeta(s['worst_zeta'])}e-3, worst Ms "
                  f"{s['worst_ms']:.3f}; IPOPT {s['status']} in round {s['rounds']} from {len(s['starts'])} "
                  f"solves; active: {', '.join(s['active']) or 'none'}.")
    _plant_table(rep, s["checks"] + [dict(s["rom_check"], name="ROM (evaluated, not designed for)")])
    rep.table(["plant", "model"], [[escape(k), escape(v)] for k, v in s["sources"].items()])


def _plant_table(rep, checks):
    rep.table(["plant", "Ms", "at (rad/s)", "at (Hz)", "target zeta (1e-3)", "continuous", "sampled max |z|",
               "analog", "peak |u + d| (V)"],
              [[escape(c["name"]), f"{c['Ms']:.3f}", *_rad_hz(c["w_ms"]), ", ".join(_zeta(z) for z in c["target_zeta"]),
                _yes(c["stable_continuous"]), "-" if c["radius"] is None else f"{c['radius']:.6f}",
                "-" if c["analog_abscissa"] is None else _yes(c["stable_analog"]),
                _g(c["peak_actuator"])] for c in checks])


def _designs(rep, s, ctx):
    ev, laws = s["evaluation"], s["laws"]
    rep.paragraph("Every controller on the plants it is designed for (" + ", ".join(map(escape, s["design_plants"]))
                  + "): "
                  "the worst target-mode damping and Ms over them, the worst peak attenuation of the target modes "
                  "(closed over open-loop peak of |y/d| around the mode), stability in each loop on every "
                  "plant, and the peak actuator voltage. The designed ones share the limits of the PD; the "
                  "thesis's PDs (eqs. 3.18, 3.19, mapped by the plant-gain ratio "
                  f"{s['plant_gain_ratio']:.4f}, with their 2 kHz filter) and Ziegler-Nichols are shown for "
                  "reference.")
    rows = []
    for name, every in ev.items():
        checks = [c for c in every if c["name"] in s["design_plants"]]
        rows.append([name, laws[name], _zeta(min(min(c["target_zeta"]) for c in checks)),
                     f"{max(c['Ms'] for c in checks):.3f}",
                     f"{max(c['modes'][i]['peak_dB'] for c in checks for i in c['targets']):.1f}",
                     _yes(all(c["stable_continuous"] for c in checks)), _yes(all(c["stable_sampled"] for c in checks)),
                     _yes(all(c["stable_analog"] for c in checks)),
                     _g(max((c["peak_actuator"] or 0.0) for c in checks)),
                     "yes" if all(c["ok"] for c in checks) else "no"])
    rep.table(["controller", "law", "worst target zeta (1e-3)", "worst Ms", "worst target peak (dB)",
               "continuous", "sampled", "analog", "peak |u + d| (V)", "within the limits"], rows)
    for name, msg in s["failed"].items():
        rep.paragraph(f"**{name}** was not designed: {escape(msg)}")
    _goal(rep, s, ev, ctx)
    rep.paragraph("Per mode, on the ROM and the full model: open-loop frequency and damping, closed-loop "
                  "frequency and damping in the continuous loop (with the delay), in the sampled loop and in the "
                  "analog loop, and the peak of |y/d| around the mode against the open loop's (dB).")
    rows = []
    for name, checks in ev.items():
        for c in checks:
            if c["name"] not in ("ROM", "full model"):
                continue
            for m in c["modes"]:
                rows.append([name, escape(c["name"]), f"{m['f_open']:.1f}", _zeta(m["zeta_open"]), _hz(m["f"]),
                             _zeta(m["zeta"]), _hz(m["f_sampled"]), _zeta(m["zeta_sampled"]), _hz(m["f_analog"]),
                             _zeta(m["zeta_analog"]), f"{m['peak_dB']:.1f}"])
    rep.table(["controller", "plant", "f open (Hz)", "zeta open (1e-3)", "f (Hz)", "zeta (1e-3)",
               "f sampled", "zeta sampled", "f analog", "zeta analog", "peak (dB)"], rows)
    rep.figure("closed_loop_frf.png", "Closed-loop |y/d| of the full model, open loop and each design "
               "(data: closed_loop_frf.csv)")


def _goal(rep, s, ev, ctx):
    """The goal of issue 17 (twice the PD's worst target damping at the same limits) and the H2 sweep
    as the reference of what a linear controller of the modal model's order reaches there."""
    pd, best = s["pd_worst_zeta"], s["best"]
    if best is None:
        rep.paragraph("No controller met every limit on every plant.")
        return
    ratio = s["best_worst_zeta"] / pd
    verdict = "meets" if s["goal_met"] else "does not meet"
    text = (f"Best within the limits: **{best}**, worst target damping {_zeta(s['best_worst_zeta'])}e-3 over the "
            f"plants designed for, {ratio:.2f} x the PD's {_zeta(pd)}e-3: it {verdict} the goal of twice the PD's.")
    if "H2 (LQG)" in ev:
        h2 = min(min(c["target_zeta"]) for c in ev["H2 (LQG)"] if c["name"] in s["design_plants"])
        text += (f" The H2 (LQG) designs of the modal model (its modes in the band, the static remainder and the "
                 f"delay), swept over their weights under the same limits, reach {_zeta(h2)}e-3 ({h2 / pd:.2f} x "
                 "the PD's): what a linear controller of that order reaches here (a sweep, not a proof).")
        if not s["goal_met"]:
            text += (f" Why not twice: what holds every law is Ms <= {ctx.opt['ms_max']:g} against the loop delay "
                     "and the modes above the band, and beyond it the actuator and the analog loop (the trade-off "
                     "below: the PD's damping where Ms may grow).")
    rep.paragraph(text)


def _tradeoff(rep, s, ctx):
    if "curves" not in s:
        rep.paragraph(s.get("skipped", "no point of the curve could be designed"))
        return
    rep.paragraph("The PD designed on the full model alone at each Ms limit: with every limit of the design "
                  "(sampled and analog loops, actuator), and with the Ms limit and closed-loop stability only. "
                  "The gap between the two curves is what the actuator and the analog loop cost. Marked: the PD "
                  "chosen for all plants and the thesis's PDs mapped by the plant-gain ratio "
                  f"{s['plant_gain_ratio']:.4f} (with their 2 kHz filter), evaluated on the same loop.")
    for label, curve in s["curves"].items():
        rep.table([f"Ms limit ({label})", "Ms", "worst target zeta (1e-3)", "law"],
                  [[f"{p['ms_limit']:.3g}", f"{p['ms']:.3f}", _zeta(p["worst_zeta"]), _law(p["controller"])]
                   for p in curve["points"]])
        for f in curve.get("notes", []):
            rep.paragraph(f"{label}, Ms limit {f['ms_limit']:.3g}: {escape(f['message'])}")
    rep.table(["marked", "law", "Ms", "worst target zeta (1e-3)", "stable in every loop", "peak |u + d| (V)"],
              [[escape(m["label"]), m["law"], f"{m['Ms']:.3f}", _zeta(m["worst_zeta"]), _yes(m["stable"]),
                _g(m["peak_actuator"])] for m in s["marks"]])
    rep.figure("tradeoff.png", "Worst target-mode damping against Ms for the PD, with the marked designs")


def _law(c):
    if c is None:
        return "-"
    if "kp" in c:
        return f"Kp = {c['kp']:.4g}, Kd = {c['kd']:.4g} s, tau = {_g(c['tau'])} s"
    return c.get("family", "")


def _loop_margins(rep, s, ctx):
    rep.table(_MARGIN_HEAD, [_margin_rows(label, d) for label, d in s.items()])
    rep.paragraph(_HEADLINE)
    rep.table(_CROSS_HEAD, [row for label, d in s.items() for row in _crossovers(label, d["margins"])])
    if "margins_tuned.png" in ctx.files:
        rep.figure("margins_tuned.png", "The tuned loop: margins, sensitivity, Nyquist with circles")


def _step_reduced(rep, s, ctx):
    rep.paragraph(f"Step of {ctx.opt['step_volts']:g} V on the actuator, the ROM in the loop "
                  "(python-control `step_response`, delay as Pade). Settling into +-70 mV of "
                  "the final value (Table 22). Data: `step_reduced.csv`.")
    rep.table(["loop", "settling (ms)", "peak sensor (V)", "MSE (V^2)", "peak controller (V)"],
              [[k, _ms(m["settling_time_s"]), f"{m['peak_output']:.4g}",
                f"{m['mse']:.4g}", f"{m.get('peak_actuator', 0.0):.4g}"] for k, m in s.items()])
    rep.figure("step_reduced.png", "Closed-loop step response of the reduced model")


def _simulate(rep, s, ctx):
    rep.paragraph(f"The full model's modal path ({ctx.opt['sim_modes']} modes + static "
                  f"correction, ZOH), {s['steps']} steps of {1e6 * s['dt_s']:g} us, the designed PD "
                  f"sampled (C(s) by Tustin's rule, the command from the samples up to the previous one, as "
                  f"the design's sampled loop), +-12 V rails. Peak actuator "
                  f"{s['peak_actuator_V']:.4g} V. Data: `simulation.csv`.")
    rep.paragraph("Stability of the linear sampled loop (ZOH modal plant, the controller by Tustin's rule; "
                  "an ideal PD by the backward difference) under each controller: largest closed-loop |z|.")
    rep.table(["controller", "max |z|", "near (Hz)", "stable"],
              [[k, f"{v['max_abs_z']:.6f}", f"{v['f_hz']:.0f}", "yes" if v["stable"] else "**NO**"]
               for k, v in s["sampled_stability"].items()])
    if s["signals"]:
        rep.table(["signal", "settling of the 200 Hz high-passed signal (ms)", "MSE"],
                  [[code_span(k), _ms(v["settling_s"]), _g(v["mse"])] for k, v in s["signals"].items()])
    rep.figure("simulation.png", "Step disturbance on the full model in the sampled loop")


def _full_check(rep, s, ctx):
    e = s["nrmse_modal_vs_full"]
    rep.paragraph(f"{s['steps']} steps of the full-order model (HHT, Newmark) against the modal "
                  f"path: NRMSE {100 * e['sensor_V']:.2f} % (sensor), {100 * e['tip_m']:.2f} % "
                  f"(tip). Data: `simulation_full.csv`.")
    rep.figure("simulation_full.png", "Full order against the modal path")


def _pd_words(p):
    """The PD's stages in words: a missing path is said, not printed as a blank value."""
    parts = [f"R_in = {_si(p['r_in'], 'ohm')}"]
    if p["r_p"] is None:
        parts.append("no proportional stage (K_P = 0)")
    else:
        parts.append(f"R_p = {_si(p['r_p'], 'ohm')} (K_P = {_g(p['kp'])}"
                     + (", inverted by U1b)" if p["kp"] < 0 else ")"))
    if p["r_d"] is None:
        parts.append("no derivative stage (K_D = 0)")
    else:
        corner = "no filter capacitor" if p["c_f"] is None else \
            f"C_f = {_si(p['c_f'], 'F')} (corner {_g(p['filter_hz'])} Hz)"
        parts.append(f"C_d = {_si(p['c_d'], 'F')}, R_d = {_si(p['r_d'], 'ohm')} (K_D = "
                     f"{_g(p['kd'])} s" + (", inverted by U2b" if p["kd"] < 0 else "")
                     + f"), {corner}")
    return "; ".join(parts)


_PREFIXES = ((1e6, "M"), (1e3, "k"), (1.0, ""), (1e-3, "m"), (1e-6, "u"), (1e-9, "n"),
             (1e-12, "p"))


def _si(value, unit, digits=4):
    """``37.88 kohm``: ``digits`` significant digits and an SI prefix."""
    for factor, prefix in _PREFIXES:
        if abs(value) >= factor * (1 - 1e-9):
            return f"{value / factor:.{digits}g} {prefix}{unit}"
    return f"{value:.{digits}g} {unit}"


def _part_table(rep, std, series):
    unit = {"R": "ohm", "C": "F", "L": "H"}
    rep.table(["part", "exact", series, "error"],
              [[p["part"], _si(p["value"], unit[p["part"][0]], 5),
                f"{_si(p['standard'], unit[p['part'][0]], 3)} ({p['series']})",
                f"{p['error']:+.2%}"] for p in std["parts"]])


def _netlists(rep, s, ctx):
    p, std = s["pd"], s["standard"]
    rep.paragraph(f"PD (Figure 73, {p['opamps']} op-amps): {_pd_words(p)}. RLC plant "
                  f"(Section 3.4.2): {s['rlc_modes']} modes, {s['rlc_opamps']} op-amps. Decks: "
                  + ", ".join(code_span(d) for d in s["decks"]) + "; bills of materials with the "
                  "E24 parts " + ", ".join(code_span(d[:-4] + ".bom.csv") for d in s["decks"]) + ".")
    pd, band = std["pd"], "-".join(f"{f:g}" for f in std["pd"]["band_hz"])
    errs = ", ".join(f"{_PD_QUANTITY[k]} {v:+.2%}" for k, v in pd["errors"].items())
    rep.paragraph(f"**Standard parts (E24 resistors, E12 capacitors).** PD: {errs}; the realised "
                  f"C(j w) departs from the exact one by {pd['peak_error']:.2%} of its peak over "
                  f"{band} Hz (ideal op-amps).")
    _part_table(rep, pd, "E24")
    rlc = std["rlc"]
    rep.paragraph(f"RLC plant: the realised G(j w) departs from the exact one by "
                  f"{rlc['peak_error']:.2%} of its peak over {band} Hz. A resonance moves by "
                  "its own width when its w_n error reaches its damping ratio (last column "
                  "near 1 or more): standard inductors and capacitors cannot place lightly damped "
                  "modes, which need trimming (or an active realisation).")
    rep.table(["mode", "zeta", "w_n error", "zeta error", "residue error", "|w_n error| / zeta"],
              [[m["mode"], f"{m['zeta']:.4g}", f"{m['wn_error']:+.2%}", f"{m['zeta_error']:+.2%}",
                f"{m['residue_error']:+.2%}", f"{abs(m['wn_error']) / m['zeta']:.3g}"
                if m["zeta"] else "-"] for m in rlc["errors"]])
    _part_table(rep, rlc, "E24 / E12")
    for key, what in (("pd", "PD controller (Figure 73)"), ("rlc", "RLC equivalent of the ROM")):
        if f"{key}_schematic.png" in ctx.files:
            rep.figure(f"{key}_schematic.png", f"Schematic of the {what}, exact values")
    circuits = s.get("controllers", {})
    if circuits:
        rep.paragraph("**The other designs as op-amp circuits** (avc.circuits.realise, realising +C(s) without the "
                      "loop delay; the biquads compensated for the TL07x's bandwidth): PPF by one Tow-Thomas "
                      "low-pass per filter, D by a differentiator with its filter, IRC by a lossy integrator, the "
                      "H2 controller by partial fractions; standard parts (E24 resistors, E12 capacitors) and the "
                      "peak error of the realised C(j w) they give (ideal op-amps), the parts outside 1 kohm-1 "
                      "Mohm or 100 pF-10 uF.")
        rep.table(["controller", "circuit", "deck", "op-amps", "E24 peak error", "parts out of range"],
                  [[name, escape(c["implements"]), code_span(c["deck"]), c["opamps"],
                    f"{c['standard']['peak_error']:.2%}",
                    ", ".join(f"{p[0]} = {float(p[1]):.4g}" for p in c["out_of_range"]) or "none"]
                   for name, c in circuits.items()])
        for name, c in circuits.items():
            stem = c["deck"][:-4]
            if f"{stem}_schematic.png" in ctx.files:
                rep.figure(f"{stem}_schematic.png", f"Schematic of the {name} controller, exact values")


_PD_QUANTITY = {"kp": "K_P", "kd": "K_D", "filter_hz": "filter corner"}


def _spice(rep, s, ctx):
    rep.paragraph("Every deck in ngspice with the TL07x op-amp model: the AC response against python-control's "
                  "C(j w) (the controller without its loop delay) or G(j w) (peak relative error over the band), "
                  "and the RLC plant's unit step.")
    rows = [] if s["pd"] is None else [["PD", f"{s['pd']['ac_peak_relative_error']:.3g}", "-"]]
    rows += [[name, f"{c['ac_peak_relative_error']:.3g}", "-"] for name, c in s.get("controllers", {}).items()]
    rep.table(["circuit", "AC peak relative error", "step NRMSE"],
              rows + [["RLC", f"{s['rlc']['ac_peak_relative_error']:.3g}", f"{s['rlc']['step_nrmse']:.3g}"]])
    rep.figure("spice.png", "ngspice against python-control")


SECTIONS = {"build": _build, "modes": _modes, "frf": _frf, "fit": _fit, "margins": _margins,
            "ziegler_nichols": _zn, "tune": _tune, "designs": _designs, "tradeoff": _tradeoff,
            "loop_margins": _loop_margins,
            "step_reduced": _step_reduced, "simulate": _simulate, "full_check": _full_check,
            "netlists": _netlists, "spice": _spice}

_WHAT = {".png": "figure", ".csv": "data (CSV)", ".json": "data (JSON)", ".cir": "SPICE deck",
         ".vtu": "mesh and mode shapes", ".toml": "the model file used", ".md": "this report",
         ".html": "this report, self-contained"}


def _what(name) -> str:
    if name.endswith(".bom.csv"):
        return "bill of materials"
    return _WHAT.get(name[name.rfind("."):], "")
