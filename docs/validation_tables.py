"""Write ``docs/validation.md``: every reference figure of the thesis beside avc's value.

Run from the repository root as ``python docs/validation_tables.py [OUT.md]``.  Each row of the
page is one figure of ``tests/data/thesis_reference.toml`` (the thesis's reference
figures, docs/references.md): the quantity, its source (thesis table or equation), the
thesis value, avc's value - computed here with avc, nothing typed in -, the difference, the
tolerance of the corresponding test, and a one-line explanation where the two differ by more
than that tolerance or where avc cannot reproduce the figure.

References
----------
.. [1] Thesis (docs/references.md), Sections 2.2.5, 3.1-3.6; the tables and equations
   are named in each row.
"""

from __future__ import annotations

import functools
import sys
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

REFERENCE = ROOT / "tests" / "data" / "thesis_reference.toml"
PLATE = ROOT / "models" / "thesis_plate.toml"
HEADERS = ["quantity", "source", "thesis", "avc", "difference", "tolerance", "explanation"]


@dataclass
class Row:
    """One line of a table; ``within`` is None for rows without a number to compare."""

    quantity: str
    source: str
    thesis: str
    avc: str
    difference: str = ""
    tolerance: str = ""
    note: str = ""
    within: bool | None = None

    def cells(self):
        return [self.quantity, self.source, self.thesis, self.avc, self.difference, self.tolerance, self.note]


def num(quantity, source, thesis, value, fmt, rel=None, absolute=None, note="", unit=""):
    """A numeric row: relative difference (``rel``, a fraction) or absolute (``absolute``)."""
    value = float(np.ravel(value)[0])
    thesis_s = f"{thesis:g}{unit}"
    value_s = f"{value:{fmt}}{unit}"
    if rel is not None:
        d = value / thesis - 1 if thesis else np.inf
        diff, tol, within = f"{100 * d:+.2f} %", f"{100 * rel:g} %", abs(d) <= rel
    else:
        d = value - thesis
        diff, tol, within = f"{d:+.3g}{unit}", f"{absolute:g}{unit}", abs(d) <= absolute
    if not within and not note:
        raise RuntimeError(f"{quantity}: outside the tolerance without an explanation")
    return Row(quantity, source, thesis_s, value_s, diff, tol, note if not within else "", within)


def exact(quantity, source, thesis, value, note=""):
    """A row that must agree exactly (counts, names)."""
    within = thesis == value
    if not within and not note:
        raise RuntimeError(f"{quantity}: differs without an explanation")
    return Row(quantity, source, str(thesis), str(value), "0" if within else "differs", "exact",
               "" if within else note, within)


def _show(value):
    """Reference values as text: ``k = v`` pairs for tables, comma lists for arrays."""
    if isinstance(value, dict):
        return "; ".join(f"{k} = {_show(v)}" for k, v in value.items())
    if isinstance(value, list):
        return ", ".join(_show(v) for v in value)
    return f"{value:g}" if isinstance(value, float) else str(value)


def text(quantity, source, thesis, value, note):
    """A row avc does not compare numerically (measured data, settings, non-comparable times)."""
    return Row(quantity, source, _show(thesis), value, "-", "-", note, None)


def markdown(rows):
    lines = ["| " + " | ".join(HEADERS) + " |", "|" + "---|" * len(HEADERS)]
    for r in rows:
        lines.append("| " + " | ".join(c.replace("|", "\\|") for c in r.cells()) + " |")
    return "\n".join(lines)


def load_reference():
    with open(REFERENCE, "rb") as fh:
        return tomllib.load(fh)



# ---------------------------------------------------------------------------------------------
# [plate] and [materials]: the FEM of Section 3.1
# ---------------------------------------------------------------------------------------------

def _plate_geometry(s, geo):
    xyz = s.dofmap.node_xyz * 1e3
    piezo = xyz[s.dofmap.node_nfields == 4]
    bare = xyz[(s.dofmap.node_nfields == 3) & (xyz[:, 1] < piezo[:, 1].min() - 1e-9)]
    faces = {e.role: e.name for e in s.electrodes.values()}
    src = "Section 3, Figure 47"
    vals = [("length_mm", np.ptp(xyz[:, 1])), ("width_mm", np.ptp(xyz[:, 0])),
            ("substrate_thickness_mm", np.ptp(bare[:, 2])), ("patch_offset_mm", piezo[:, 1].min()),
            ("patch_length_mm", np.ptp(piezo[:, 1])),
            ("patch_thickness_mm", (np.ptp(piezo[:, 2]) - np.ptp(bare[:, 2])) / 2)]
    rows = [num(k, src, geo[k], v, ".2f", absolute=1e-9) for k, v in vals]
    top = piezo[:, 2].max() > 0
    rows += [text("actuator", src, geo["actuator"], f"electrode `{faces['actuator']}`, top face"
                  if top else "?", "model file `models/thesis_plate.toml`"),
             text("sensor", src, geo["sensor"], f"electrode `{faces['sensor']}`, bottom face",
                  "model file `models/thesis_plate.toml`")]
    return rows


def _measured_dims(dims):
    rows = []
    for k, v in dims.items():
        rows.append(text(k, "Table 5", ", ".join(f"{x:g}" for x in v), "input",
                         "measured on the prototypes: avc takes them as inputs (model overrides, "
                         "gap diagnosis), it cannot measure them"))
    return rows


def _section_text(s):
    """``"L9 cells 10 mm wide, N per layer"`` from the section with the patches."""
    sec = max(s.sections.values(), key=lambda q: len(q.cells))
    widths = {round(1e3 * np.ptp(c.coords[:, 0]), 6) for c in sec.cells}
    per_layer = len(sec.cells) // len({c.region for c in sec.cells})
    shown = ", ".join(f"{w:g}" for w in sorted(widths))
    return f"{sec.cells[0].etype.name} cells {shown} mm wide, {per_layer} per layer"


def _fem_mesh(s, mesh):
    src = "Section 3.1"
    n_patch = max(len(sec.cells) for sec in s.sections.values())
    n_bare = min(len(sec.cells) for sec in s.sections.values())
    etype = getattr(s.beam.etype, "name", s.beam.etype)
    return [text("beam_elements", src, mesh["beam_elements"], f"{len(s.beam.conn)} {etype}",
                 "beam breaks of `models/thesis_plate.toml`"),
            exact("beam_nodes", src, mesh["beam_nodes"], len(np.unique(np.round(s.dofmap.node_xyz[:, 1], 9)))),
            text("section", src, mesh["section"], _section_text(s), "from the model's section cells"),
            exact("section cells without patch", src, 6, n_bare),
            exact("section cells with patch", src, 18, n_patch),
            text("boundary", src, mesh["boundary"], "`[[bc]]` of the model file", "same conditions"),
            exact("nodes", src, mesh["nodes"], s.n_nodes),
            exact("dofs", src, mesh["dofs"], s.n_dofs)]


def _mesh_convergence(conv):
    from avc.cuf.structure import load_structure
    from benchmarks.bench_piezo import MESHES, breaks
    src = "Table 24"
    rows = []
    for k, (nx, n1, n2, n3) in enumerate(MESHES):
        m = load_structure(PLATE, [("section.nx", nx), ("beam.breaks_mm", breaks(n1, n2, n3))])
        dofs = conv["dofs"][k]
        rows.append(exact(f"DOFs, mesh {k + 1}", src, dofs, m.n_dofs))
        tip = m.static({"actuator": 1.0}).probes["tip"][2]
        rows.append(num(f"tip, 1 V, {dofs} DOFs (m)", src, conv["tip_displacement_1V_m"][k], tip, ".3e",
                        rel=0.03, note="4.4-4.6x on every mesh: the thesis's own (unreadable, Table 3) PZT "
                        "constants; a laminate estimate with `[materials.pzt5h]` gives -1.6e-6 m (cuf.md)"))
        f = m.modal(10, electrodes="thesis").first("bending", 3)
        for i, key in enumerate(("f1_hz", "f2_hz", "f3_hz")):
            rows.append(num(f"{key[:2]}, {dofs} DOFs (Hz)", src, conv[key][k], f[i], ".2f", rel=0.03,
                            note="coarse mesh: avc's reduced-integration B3 and MUL2's (unknown) scheme "
                            "differ most on the coarsest meshes; the difference shrinks with refinement"))
    times = ", ".join(f"{t:g}" for t in conv["matlab_run_400_steps_s"])
    rows.append(text("matlab_run_400_steps_s", src, times, "see `benchmarks.md` (bench_piezo, bench_simulate)",
                     "MATLAB times of another machine; avc's speed figures are ratios measured in one run"))
    rows.append(text("closed_loop_10000_steps_s", "Section 3.6.3", conv["closed_loop_10000_steps_s"],
                     "see `benchmarks.md` (bench_simulate)", "time on another machine: not comparable"))
    return rows


def plate_section(ref):
    from avc.cuf.structure import load_structure
    pl = ref["plate"]
    s = load_structure(PLATE)
    f = s.modal(10, electrodes="thesis").first("bending", 3)
    table6 = [num(f"bending mode {i + 1} (Hz)", "Table 6", pl["modal"]["bending_hz"][i], f[i], ".2f", rel=0.01,
                  note="mode 3 1.6 % low: avc's reduced beam integration and PZT constants; short-circuit avc is "
                  "0.45 % from a converged 3D solid (cuf.md, validation-solid.md)") for i in range(3)]
    return [("plate.geometry", "Measured on the mesh of `models/thesis_plate.toml` (node coordinates).",
             _plate_geometry(s, pl["geometry"])),
            ("plate.measured_dimensions_mm", "", _measured_dims(pl["measured_dimensions_mm"])),
            ("plate.fem_mesh", "", _fem_mesh(s, pl["fem_mesh"])),
            ("plate.modal", ("`Structure.modal(10, electrodes=\"thesis\")`: every potential free but the "
             "grounded planes (the thesis's conditions)."), table6),
            ("plate.mesh_convergence", ("The five meshes of `benchmarks/bench_piezo.py` (same DOF counts as "
             "Table 24); tip: open circuit, sensor floating; frequencies: thesis conditions."),
             _mesh_convergence(pl["mesh_convergence"]))]


def _elastic_constants(C):
    """E (GPa) and nu of an isotropic stiffness matrix (Voigt)."""
    S = np.linalg.inv(C)
    return 1e-9 / S[0, 0], -S[0, 1] / S[0, 0]


def materials_section(ref):
    from avc.cuf.structure import load_structure
    plate = load_structure(PLATE)
    mats = plate.materials
    spec_poling = plate.spec["materials"]["pzt5h"]["poling"]
    al, pzt = mats["aluminium"], mats["pzt5h"]
    E, nu = _elastic_constants(al.C)
    ra = ref["materials"]["aluminium"]
    src_al = "Table 4"
    alu = [num("E_GPa", src_al, ra["E_GPa"], E, ".3f", rel=1e-6), num("nu", src_al, ra["nu"], nu, ".3f", rel=1e-6),
           num("rho_kg_m3", src_al, ra["rho_kg_m3"], al.rho, ".3f", rel=1e-6)]
    rp, src = ref["materials"]["pzt5h"], "literature (MUL2 pzlib)"
    voigt = {"c11": (0, 0), "c12": (0, 1), "c13": (0, 2), "c33": (2, 2), "c44": (3, 3), "c66": (5, 5)}
    lit = [num(f"{k}_GPa", src, rp[f"{k}_GPa"], pzt.C[i, j] / 1e9, ".1f", rel=1e-6) for k, (i, j) in voigt.items()]
    lit += [num("e31_C_m2", src, rp["e31_C_m2"], pzt.e[2, 0], ".2f", rel=1e-6),
            num("e33_C_m2", src, rp["e33_C_m2"], pzt.e[2, 2], ".2f", rel=1e-6),
            num("e15_C_m2", src, rp["e15_C_m2"], pzt.e[0, 4], ".2f", rel=1e-6),
            num("eps11_F_m", src, rp["eps11_F_m"], pzt.eps[0, 0], ".3e", rel=1e-6),
            num("eps33_F_m", src, rp["eps33_F_m"], pzt.eps[2, 2], ".3e", rel=1e-6),
            num("rho_kg_m3", "Table 3", rp["rho_kg_m3"], pzt.rho, ".1f", rel=1e-6),
            text("poling", src, rp["poling"], f"`poling = \"{spec_poling}\"`", "both patches, model file")]
    th = ref["materials"]["pzt5h_thesis"]
    printed = [text("printed_elastic_GPa", "Table 3", th["printed_elastic_GPa"], "not used", th["note"])]
    printed += [text(k, "Table 3", th[k], "not used", "the thesis's own set, in its axes; avc uses the literature "
                     "set [materials.pzt5h] whole, since the elastic part of Table 3 is unreadable")
                for k in ("printed_piezo_C_m2", "printed_permittivity_nF_m")]
    printed.append(num("rho_kg_m3", "Table 3", th["rho_kg_m3"], pzt.rho, ".1f", rel=1e-6))
    intro = "Read back from the materials avc builds from `models/thesis_plate.toml` (stiffness inverted for E, nu)."
    return [("materials.aluminium", intro, alu), ("materials.pzt5h_thesis", "", printed),
            ("materials.pzt5h", intro, lit)]


# ---------------------------------------------------------------------------------------------
# [prototypes], [damping]: Sections 3.2-3.3
# ---------------------------------------------------------------------------------------------

def prototypes_section(ref):
    from avc.cuf.structure import load_structure
    pr = ref["prototypes"]
    adj = load_structure(ROOT / "models" / "thesis_plate_adjusted.toml").modal(10, electrodes="thesis")
    ideal = load_structure(PLATE).modal(10, electrodes="thesis").first("bending", 3)
    fa = adj.first("bending", 3)
    note = ("five-point clamp: f1 is sensitive to how it is modelled, and the thesis names the points, not "
            "the nodes through the thickness it fixed (avc fixes all of them)")
    rows = [num(f"adjusted model f{i + 1} (Hz)", "Table 8", pr["adjusted_model_hz"][i], fa[i], ".2f",
                rel=0.02, note=note) for i in range(3)]
    rows += [num(f"ideal model f{i + 1} (Hz)", "Table 8", pr["ideal_model_hz"][i], ideal[i], ".2f", rel=0.01,
                 note="the same figure as Table 6, mode 3 (plate.modal)") for i in range(3)]
    for key, table in (("estimated_hz", "Table 7"), ("measured_hz", "Table 8")):
        for k, v in enumerate(pr[key]):
            rows.append(text(f"{key}, prototype {k + 1}", table, ", ".join(f"{x:g}" for x in v), "input",
                             "measured (no records available); `docs/gap.md` diagnoses the difference"))
    return [("prototypes", ("`models/thesis_plate_adjusted.toml` (Table 8's boundary) and "
             "`models/thesis_plate.toml`, thesis electrical conditions."), rows)]


PROTS = ("prot1", "prot2", "prot3")


def damping_section(ref):
    from avc.identify import rayleigh_fit
    from avc.identify.damping import zeta_from_q
    from avc.simulate.piezo import RAYLEIGH_TABLE_11
    d = ref["damping"]
    harm = []
    for k, prot in enumerate(PROTS):
        for i, ((f, z), q) in enumerate(zip(d["harmonic"][prot], d["harmonic"]["Q"][k])):
            tol = 0.5 / q ** 2 * 0.05 * 1e3 + 0.005      # the rounding of Q to one decimal
            harm.append(num(f"zeta*1e3 {prot} mode {i + 1} from Q = {q:g}", "Table 9, eq. 2.64", z,
                            1e3 * zeta_from_q(q), ".2f", absolute=round(tol, 3)))
    harm.append(text("f, zeta, Q", "Table 9", "measured", "input",
                     "half-power estimates of measured FRFs (no records available); used below"))
    trans = [text(f"{prot}", "Table 10", "; ".join(f"{f:g} Hz, {z:g}" for f, z in d["transient"][prot]),
                  "input", "decay envelopes of measured records (no records available); used below")
             for prot in PROTS]
    ray, fits = [], []
    for analysis, table in (("harmonic", "Table 9"), ("transient", "Table 10")):
        for k, prot in enumerate(PROTS):
            pairs = np.array(d[analysis][prot])
            a, b = rayleigh_fit(pairs[:, 0], pairs[:, 1] * 1e-3)
            fits.append((a, b))
            want = d["rayleigh"][analysis][k]
            src = f"Table 11 from {table}, eq. 2.61"
            ray += [num(f"alpha_M {analysis} {prot}", src, want[0], a, ".2f", absolute=0.005),
                    num(f"beta_K*1e6 {analysis} {prot}", src, want[1], b * 1e6, ".2f", absolute=0.005)]
    mean = np.mean(fits, axis=0)
    ray += [num("alpha_M mean", "Section 3.3.2", d["rayleigh"]["mean_from_data"][0], mean[0], ".2f", absolute=0.005),
            num("beta_K*1e6 mean", "Section 3.3.2", d["rayleigh"]["mean_from_data"][1], mean[1] * 1e6, ".2f",
                absolute=0.005),
            num("implementation alpha_M", "Section 3.3.2", d["rayleigh"]["implementation"][0],
                RAYLEIGH_TABLE_11[0], ".2f", absolute=1e-9),
            num("implementation beta_K*1e6", "Section 3.3.2", d["rayleigh"]["implementation"][1],
                RAYLEIGH_TABLE_11[1] * 1e6, ".2f", absolute=1e-9),
            text("empirical_correction", "eq. 3.3", d["rayleigh"]["empirical_correction"], "not used",
                 "an empirical amplitude correction fitted to the measurements; avc keeps the model's amplitude")]
    return [("damping.harmonic", ("`avc.identify.damping.zeta_from_q` (zeta = 1/(2Q)); the tolerance is the "
             "rounding of the printed Q."), harm),
            ("damping.transient", "", trans),
            ("damping.rayleigh", ("`avc.identify.rayleigh_fit` on the rows of Tables 9 and 10 (rows weighted "
             "by 1/w, identify.md); implementation: the Rayleigh default of `avc.simulate.piezo`."), ray)]



# ---------------------------------------------------------------------------------------------
# [rom]: Sections 3.4-3.5 (eq. 3.4, Tables 12-14)
# ---------------------------------------------------------------------------------------------

def rom_tf(ref):
    """G_est(s) of eq. 3.4 from the reference's gain, zero and pole quadratics."""
    from avc.gap.control import rom_plant
    return rom_plant(ref["rom"])


def _quadratics(roots):
    """``[2 zeta wn, wn^2]`` of the upper-half-plane roots, sorted by ``wn``."""
    upper = sorted((z for z in np.ravel(roots) if z.imag > 0), key=abs)
    return [(-2 * z.real, abs(z) ** 2) for z in upper]


def _rom_fit(ref, G):
    from avc.identify import tfest
    from avc.identify.synthetic import noisy_frd
    omega = 2 * np.pi * np.logspace(np.log10(45), np.log10(2000), 1000)
    res = tfest(noisy_frd(G, omega, 0.01, seed=0), 8)
    r, src = ref["rom"], "eq. 3.4"
    rows = [num("gain K", src, r["gain"], res.gain, ".4g", rel=0.01)]
    for kind, got in (("zeros", _quadratics(res.zeros)), ("poles", _quadratics(res.poles))):
        for i, (q, (b, c)) in enumerate(zip(r[kind], got)):
            rows += [num(f"{kind[:-1]} pair {i + 1}: s coefficient", src, q[1], b, ".4g", rel=0.05),
                     num(f"{kind[:-1]} pair {i + 1}: constant", src, q[2], c, ".4g", rel=0.002)]
    for np_, fits in r["tfest_fit_percent"].items():
        rows.append(text(f"Fit % with {np_[2:]} poles", "Table 12", ", ".join(f"{v:g}" for v in fits),
                         f"{float(np.ravel(res.fit_percent)[0]):.2f} (8 poles, the synthetic data)",
                         "fits to the measured FRFs of the three prototypes: no records available"))
    return rows


def _rom_modes(ref, G):
    from avc.circuits.modes import modal_decomposition
    modes, _ = modal_decomposition(G)
    rm, src = ref["rom"]["modes"], "Table 13"
    rows = []
    for i, m in enumerate(modes):
        rows += [num(f"mode {i + 1} residue*1e3 (printed)", src, rm["residue_e3"][i], 1e3 * m.residue, ".3f",
                     rel=0.01, note="rows 2 and 3 of the printed table are swapped (derived_residue_e3)"),
                 num(f"mode {i + 1} residue*1e3 (derived order)", "eq. 3.4", rm["derived_residue_e3"][i],
                     1e3 * m.residue, ".3f", rel=0.01),
                 num(f"mode {i + 1} wn (rad/s)", src, rm["wn_rad_s"][i], m.wn, ".1f", rel=2e-4),
                 num(f"mode {i + 1} zeta*1e3", src, rm["zeta_e3"][i], 1e3 * m.zeta, ".3f", absolute=0.005)]
    return rows


def _rom_stability(ref, G):
    from avc.analysis import allmargin, sensitivity_peaks
    st, src = ref["rom"]["stability"], "Section 3.5, Figure 65"
    m = allmargin(G)
    rows = [exact("gain margin", src, st["gain_margin"], "infinite" if np.isinf(m.gm) else f"{m.gm:g}"),
            num("phase margin (deg)", src, st["phase_margin_deg"], m.pm, ".3f", absolute=0.05)]
    dms = (m.delay_margins[:2].min(), m.delay_margins[2:].min())
    rows += [num(f"delay margin, peak {i + 2} (us)", src, st["delay_margin_us"][i], 1e6 * dm, ".2f", rel=0.01)
             for i, dm in enumerate(dms)]
    peaks = [p for p in sensitivity_peaks(G).peaks if p.dB > 0]
    sp = st["sensitivity_peaks"]
    for i, p in enumerate(peaks):
        rows += [num(f"|S| peak {i + 1} (rad/s)", "Table 14", sp["w_rad_s"][i], p.w_rad_s, ".1f", rel=0.01),
                 num(f"|S| peak {i + 1} (dB)", "Table 14", sp["dB"][i], p.dB, ".3f", absolute=0.05),
                 num(f"|S| peak {i + 1} radius 1/M", "Table 14", sp["radius"][i], p.radius, ".3f", absolute=0.01)]
    dg = st["derived_gain_crossovers"]
    for i in range(len(dg["w_rad_s"])):
        src_d = "derived from eq. 3.4"
        rows += [num(f"crossover {i + 1} (rad/s)", src_d, dg["w_rad_s"][i], m.pm_frequencies[i], ".2f", rel=5e-4),
                 num(f"crossover {i + 1} PM (deg)", src_d, dg["pm_deg"][i], m.phase_margins[i], ".2f", absolute=0.2),
                 num(f"crossover {i + 1} DM (us)", src_d, dg["delay_margin_us"][i], 1e6 * m.delay_margins[i], ".1f",
                     rel=5e-3)]
    return rows


def _rom_zn(ref, G):
    import control

    from avc.analysis import allmargin, sensitivity_peaks, settling_time
    from avc.tuning import (
        PDController,
        disturbance_response,
        ultimate_gain,
        ziegler_nichols,
    )
    zn, src = ref["rom"]["ziegler_nichols"], "Section 3.5"
    u = ultimate_gain(G, 3.0)
    rows = [num("Ku (3 deg rule)", src, zn["Ku"], u.Ku, ".3f", rel=0.06,
                note="the smallest PM of 16.52 G is 3.18 deg on a fine grid (control.md)"),
            num("Ku on a fine grid", "derived from eq. 3.4", zn["derived_Ku_at_3deg"], u.Ku, ".3f", rel=1e-3),
            num("Tu (us)", src, zn["Tu_us"], 1e6 * u.Tu, ".1f", rel=0.01,
                note="the thesis read Tu at 2872 Hz, not at the 3 deg crossover (2467 Hz; control.md)")]
    m = allmargin(zn["Ku"] * G)
    rows.append(num("min PM of 16.52 G (deg)", "derived from eq. 3.4", 3.18, m.phase_margins.min(), ".3f",
                    absolute=0.01))
    ku, tu = zn["Ku"], zn["Tu_us"] * 1e-6
    p, pd = ziegler_nichols(ku, tu, "P"), ziegler_nichols(ku, tu, "PD")
    tab2 = "Table 2 with the printed Ku, Tu"
    rows += [num("P: Kp", tab2, zn["P"]["Kp"], p.Kp, ".3f", rel=2e-3),
             num("PD: Kp", tab2, zn["PD"]["Kp"], pd.Kp, ".3f", rel=2e-3),
             num("PD: Td (us)", tab2, zn["PD"]["Td_us"], 1e6 * pd.Td, ".2f", rel=2e-3),
             num("PD: Kd", tab2, zn["PD"]["Kd"], pd.Kd, ".4g", rel=2e-3)]
    hp = zn["hand_tuned_PD"]
    ctrl = PDController(hp["Kp"], hp["Kd"])
    L = control.series(ctrl.transfer_function(), G)
    t = np.linspace(0, 0.01, 20001)
    _, y, _ = disturbance_response(G, ctrl, t)
    ts = settling_time(t, y, percent=2)
    hand = f"{hp['Kp']:g} + {hp['Kd']:g} s"
    rows += [exact(f"{hand}: closed loop stable", src, True, bool(allmargin(L).stable)),
             num(f"{hand}: Ms", src, 1.0, sensitivity_peaks(L).Ms, ".4f", rel=0.01),
             num(f"{hand}: disturbance DC gain", src, 1e-3, y[-1], ".3g", rel=0.5,
                 note="the thesis says 'close to 1e-3'"),
             Row(f"{hand}: 2 % settling time", src, "< 1 ms", f"{1e3 * ts:.2f} ms", "-", "bound", "",
                 ts < 1e-3)]
    return rows


def rom_section(ref):
    G = rom_tf(ref)
    return [("rom", ("`avc.identify.tfest` (8 poles, 6 zeros) on 1000 log-spaced points of eq. 3.4 "
             "(45 Hz - 2 kHz) with 1 % complex relative noise (seed 0): the fit recovers the ROM; "
             "the thesis fitted prototype 3's measured FRF, which is not available."), _rom_fit(ref, G)),
            ("rom.modes", "`avc.circuits.modes.modal_decomposition` of eq. 3.4 (residue r = b / wn^2).",
             _rom_modes(ref, G)),
            ("rom.stability", "`avc.analysis.allmargin` and `sensitivity_peaks` on eq. 3.4 (unit feedback).",
             _rom_stability(ref, G)),
            ("rom.ziegler_nichols", ("`avc.tuning.ultimate_gain`, `ziegler_nichols`, `PDController`, "
             "`disturbance_response` on eq. 3.4."), _rom_zn(ref, G))]


# ---------------------------------------------------------------------------------------------
# [circuits], [simulation], [experiment]: Sections 2.3.5, 2.6, 3.4.2, 3.6
# ---------------------------------------------------------------------------------------------

def circuits_section(ref):
    from avc.circuits.opamp import tl07x
    from avc.circuits.pd import C_D, R_IN, pd_values
    from avc.circuits.rlc import R_F, default_caps
    c = ref["circuits"]
    rows = [exact("rlc_capacitors_F", "Section 3.4.2", c["rlc_capacitors_F"], list(default_caps(4))),
            exact("rlc_feedback_R_ohm", "eq. 3.6", c["rlc_feedback_R_ohm"], R_F),
            exact("pd_Rin_ohm", "Section 3.6.1", c["pd_Rin_ohm"], R_IN),
            exact("pd_Cd_F", "Section 3.6.1", c["pd_Cd_F"], C_D)]
    v = pd_values(13.22, 5.75e-4, c_f=3.3e-9)
    rows.append(num("f_c R_d with C_f = 3.3 nF (Hz ohm)", "Section 3.6.1", 4.82e7, v.filter_hz * v.r_d, ".4g",
                    rel=1e-3))
    op = tl07x()
    rows.append(text("opamp", "Section 3.6.1", c["opamp"],
                     f"`tl07x()`: rails +-{op.v_high:g} V, GBW {op.gbw_hz / 1e6:g} MHz, "
                     f"slew {op.slew_rate / 1e6:g} V/us",
                     "a behavioural model, not the vendor's (circuits.md)"))
    for name in ("table15", "table16"):
        t = c[name]
        for ctrl in ("P", "D", "PD"):
            vals = pd_values(t[ctrl].get("Kp", 0.0), t[ctrl].get("Kd", 0.0))
            if "Rp_kohm" in t[ctrl]:
                rows.append(num(f"{name} {ctrl}: R_p (kohm)", f"Table {name[-2:]}", t[ctrl]["Rp_kohm"],
                                vals.r_p / 1e3, ".2f", absolute=0.05))
            if "Rd_kohm" in t[ctrl]:
                rows.append(num(f"{name} {ctrl}: R_d (kohm)", f"Table {name[-2:]}", t[ctrl]["Rd_kohm"],
                                vals.r_d / 1e3, ".2f", absolute=0.05))
    t16 = c["table16"]
    rows.append(text("table16 Ku, Tu", "Table 16", f"{t16['Ku']:g}, {t16['Tu_us']:g} us", "not computed here",
                     "LTSpice with the vendor's TL074 model; with avc's op-amp model the P loop oscillates "
                     "above Kp ~ 25 (circuits.md): the number depends on the op-amp model"))
    return [("circuits", "Defaults of `avc.circuits` and `pd_values(Kp, Kd)` (R_p = Kp R_in, R_d = Kd / C_d).",
             rows)]


@functools.lru_cache(maxsize=1)
def _plate_modal_plant(ts):
    from avc.cuf.structure import load_structure
    from avc.simulate import loop_system
    from avc.simulate.piezo import RAYLEIGH_TABLE_11
    from avc.systems.plant import PiezoPlant
    plant = PiezoPlant(load_structure(PLATE), rayleigh=RAYLEIGH_TABLE_11)
    return loop_system(plant).modal_plant(ts, n_modes=40)


def _largest_pole(plant, kp, kd, ts, law="thesis"):
    from avc.simulate import DiscretePD
    from avc.simulate.loop import closed_loop_poles
    return float(np.abs(closed_loop_poles(plant, DiscretePD(kp, kd, ts, law))).max())


def _analog_p_limit():
    """Smallest gain margin of the full model's analog P loop: 60 modes + the static part of the rest,
    the sensor read with the ROM's (positive) static-gain sign, as avc.gap.control does."""
    from avc import api
    from avc.analysis import allmargin
    from avc.cuf.structure import load_structure
    from avc.systems.plant import PiezoPlant
    plant = PiezoPlant(load_structure(PLATE), rayleigh=api.RAYLEIGH)
    G = plant.select(plant.part.inputs, plant.sensors).to_statespace(n_modes=60, static_correction=True)
    m = allmargin(api.loop_plant(G))
    return m.gm, m.gm_frequencies[np.argmin(m.gain_margins)] / (2 * np.pi)


def simulation_section(ref):
    import inspect

    from avc.signals import highpass
    from avc.simulate import simulate_loop
    from avc.simulate.discrete import lowpass_zoh
    from avc.simulate.post import loop_metrics
    sim, src = ref["simulation"], "Section 3.6.3"
    ts = sim["time_step_s"]
    plant = _plate_modal_plant(ts)
    a, b = lowpass_zoh(2000.0, ts)
    rows = [text("time_step_s", src, ts, "any (`simulate_loop` takes the plant's)", "a setting"),
            num("filter pole a (y_f(k-1) weight)", "eqs. 3.15-3.16", 0.78, a, ".5f", absolute=0.005),
            num("filter weight 1 - a (y(k-1))", "eqs. 3.15-3.16", 0.22, b, ".5f", absolute=0.005),
            text("duration_s", src, sim["duration_s"], "the open-loop record below", "a setting"),
            text("pd_law", "eq. 3.17", sim["pd_law"], "`DiscretePD(law=\"thesis\")`",
                 "as printed; its difference has the opposite sign of a derivative (simulate.md)")]
    for group in ("designed", "experimental"):
        for name, (kp, kd) in sim[group].items():
            z = _largest_pole(plant, kp, kd, ts)
            rows.append(Row(f"{group} {name} (Kp {kp:g}, Kd {kd:g}): largest closed-loop abs(z)",
                            "eqs. 3.18-3.19", "stable (< 1)", f"{z:.4f}", f"{z - 1:+.4f}", "< 1",
                            "" if z < 1 else "this model's plant gain is 4.5x the thesis's (Table 24 tip): the "
                            "gains exceed its limits (P: 1/abs(G(0)), D: modes of 2.8-3.5 kHz); scaled by the "
                            "gain ratio they are stable but the designed D (simulate.md)", z < 1))
    sig = inspect.signature(simulate_loop).parameters
    rows.append(exact("disturbance_step_V", src, sim["disturbance_step_V"], sig["disturbance"].default))
    rows.append(exact("high-pass corner (Hz)", "Section 3.6.2.2", 200.0,
                      inspect.signature(loop_metrics).parameters["cutoff_hz"].default))
    rows.append(exact("high-pass order", "Section 3.6.2.2", 6, inspect.signature(highpass).parameters["order"].default))
    rows += _table25_rows(ref, plant)
    return [("simulation", ("The thesis plate (`models/thesis_plate.toml`, open-circuit sensor read with its raw "
             "polarity, Rayleigh 4.5, 2.25e-6), 40 modes + static correction sampled at 20 us (ZOH), eq. 3.17 law "
             "with the "
             "2 kHz filter. Table 25: 0.2 s after a 1 V step on the actuator (the thesis's first wave), "
             "`loop_metrics` FFT peaks of the sensor voltage, open loop and with eq. 3.18's PD scaled by the "
             "plant-gain ratio (Table 24's static tip over avc's, as simulate.md)."), rows)]


def _sensor_peaks(plant, controller, n_steps):
    """FFT peaks (modes 2 and 3) of the sensor voltage after a 1 V actuator step."""
    from avc.simulate import simulate_loop
    from avc.simulate.post import loop_metrics
    return loop_metrics(simulate_loop(plant, controller, n_steps, disturbance=1.0), signals=("sensor",))[
        "sensor"]["peaks"]


def _table25_rows(ref, plant):
    """Table 25: open loop, and eq. 3.18's PD with its gains scaled to this model's plant gain."""
    from avc.cuf.structure import load_structure
    from avc.identify import rayleigh_zeta
    from avc.simulate import DiscretePD
    from avc.simulate.piezo import RAYLEIGH_TABLE_11
    sim = ref["simulation"]
    ts = sim["time_step_s"]
    n = round(sim["duration_s"] / ts)
    tip = load_structure(PLATE).static({"actuator": 1.0}).probes["tip"][2]
    scale = ref["plate"]["mesh_convergence"]["tip_displacement_1V_m"][-1] / tip
    kp, kd = sim["designed"]["PD"]
    open_loop = _sensor_peaks(plant, None, n)
    closed = _sensor_peaks(plant, DiscretePD(scale * kp, scale * kd, ts, "thesis"), n)
    rows = [text("plant-gain ratio", "Table 24", "-", f"{scale:.4f}",
                 f"eq. 3.18's PD becomes Kp {scale * kp:.3g}, Kd {scale * kd:.3g} s on this model")]
    for i, mode in enumerate((2, 3)):
        key = f"sensor_mode{mode}"
        db_o, zeta_o, f_o = sim["table25_open_loop"][key]
        db_c, zeta_c, f_c = sim["table25_PD"][key]
        o, c = open_loop[i], closed[i]
        bins = 2e-3 * zeta_o * f_o * sim["duration_s"]       # half-power width in FFT bins of the record
        model = 1e3 * rayleigh_zeta(*RAYLEIGH_TABLE_11, f_o)
        bin_note = (f"the thesis's half-power width is {bins:.1f} FFT bins of its 0.2 s record"
                    + (" (the resolution limit)" if bins < 2.5 else " (a coarse estimate)")
                    + f"; Rayleigh (4.5, 2.25e-6) gives {model:.2f}e-3 at {f_o:g} Hz (simulate.md)")
        rows += [num(f"open loop, mode {mode} f (Hz)", "Table 25", f_o, o["f_hz"], ".1f", rel=0.02),
                 num(f"open loop, mode {mode} zeta*1e3", "Table 25", zeta_o, 1e3 * o["zeta"], ".2f", rel=0.1,
                     note=bin_note),
                 text(f"open loop, mode {mode} abs(H) (dB)", "Table 25", db_o, f"{o['magnitude_db']:.1f}",
                      "normalisation of the thesis's FFT unknown: compare the change below"),
                 num(f"PD, mode {mode} f (Hz)", "Table 25", f_c, c["f_hz"], ".1f", rel=0.02,
                     note="mode 3 rises with this PD, falls in the thesis: the sign of the shift hangs on the "
                     "loop's phase at 1.36 kHz, where the models differ (not explained; simulate.md)"),
                 num(f"PD, mode {mode} zeta*1e3", "Table 25", zeta_c, 1e3 * c["zeta"], ".2f", rel=0.1,
                     note="the scaled PD adds more damping on this model than the thesis reports (simulate.md)"),
                 num(f"PD, mode {mode} peak change (dB)", "Table 25", round(db_c - db_o, 2),
                     c["magnitude_db"] - o["magnitude_db"], ".1f", absolute=3.0,
                     note="the thesis's peak heights are read from one-bin-wide peaks")]
    return rows


def experiment_section(ref):
    import inspect

    from avc.signals import bandpass
    from avc.signals.steppedsine import extract_point
    from avc.simulate.post import BANDS
    ex = ref["experiment"]
    par = inspect.signature(extract_point).parameters
    src = "Sections 2.6.2, 3.2.2"
    rows = [text("frf_band_hz", src, ex["frf_band_hz"], "any (data)", "a measurement setting"),
            text("frequencies_per_prototype", src, ex["frequencies_per_prototype"], "any", "a measurement setting"),
            text("cycles_per_frequency", src, ex["cycles_per_frequency"], "any", "a measurement setting"),
            exact("cut: first fraction of the record", src, 0.25, par["cut_fraction"].default),
            exact("cut: last cycles", src, 50, par["tail_cycles"].default),
            exact("band-pass half width (fraction of f)", src, 0.025, par["rel_half_width"].default),
            text("bandpass", src, ex["bandpass"], "`avc.signals.bandpass` (zero phase, filtfilt)", "as described"),
            exact("band-pass order", src, 10, inspect.signature(bandpass).parameters["order"].default),
            text("sample_period_s", src, ex["sample_period_s"], "the records'", "a measurement setting"),
            text("velocity_to_displacement", src, ex["velocity_to_displacement"], "`integrate_trapezoid`", "same"),
            exact("settling band, sensor (V)", "Section 3.6.2.2", ex["settling_bands"]["sensor_V"], BANDS["sensor"]),
            exact("settling band, filtered tip (m)", "Section 3.6.2.2", ex["settling_bands"]["filtered_tip_m"],
                  BANDS["tip"]),
            text("actuator_amplitude_V", src, ex["actuator_amplitude_V"], "any", "a measurement setting")]
    limit, f_limit = _analog_p_limit()
    for k, kp in enumerate(ex["real_stability_limit_Kp"]):
        rows.append(num(f"P stability limit, prototype {k + 1}", "Section 3.6.2.2", kp, limit, ".2f", rel=0.1,
                        note=f"the full model's analog loop crosses -1 at {f_limit:.0f} Hz (modes above the ROM's "
                        "band); the factor left is not explained by the candidates of gap-blind.md"))
    for prot, cases in ex["transient_control"].items():
        rows.append(text(f"transient_control {prot}", "Table 22",
                         "; ".join(f"{c}: {v[0]:g} ms, {v[1]:g}e-4 V^2" for c, v in cases.items()), "-",
                         "measured on the prototypes (no records available)"))
    return [("experiment", ("Defaults of `avc.signals` and `avc.simulate.post`; the P stability limit of the "
             "analog loop (`allmargin` on the full model: 60 modes + static correction, Rayleigh 4.5, 2.25e-6, "
             "the sensor sign of the ROM) against the limits found on the prototypes."), rows)]


# ---------------------------------------------------------------------------------------------
# [box_beam], [bimorph]: Table 1 and the literature cases
# ---------------------------------------------------------------------------------------------

BOX_CASES = {"TE4": [("section.expansion", "TE4")], "TE8": [("section.expansion", "TE8")],
             "TE11": [("section.expansion", "TE11")], "LE_8L9": [],
             "LE_9L9": [("section.regions.1.nx", 2)], "LE_11L9": [("section.regions.1.nx", 4)]}


def box_beam_section(ref):
    from avc.cuf import classical
    from avc.cuf.structure import load_structure
    bb, src = ref["box_beam"], "Table 1"
    rows = []
    for name, overrides in BOX_CASES.items():
        s = load_structure(ROOT / "models" / "box_beam.toml", overrides)
        uz = -s.static().probes["load_point"][2]
        rows += [exact(f"{name} DOFs", src, bb["dofs"][name], s.n_dofs),
                 num(f"{name} u_z*1e8 (m)", src, bb["uz_e8_m"][name], uz * 1e8, ".4f", rel=0.03,
                     note="the book's beam mesh and integration are unknown; see the table in cuf.md")]
    s = load_structure(ROOT / "models" / "box_beam.toml")
    props = classical.section_properties(next(iter(s.sections.values())), s.materials)
    u = classical.clamped_clamped_center_deflection(1.0, bb["length_m"], props.EI_x)
    E, nu = _elastic_constants(next(iter(s.materials.values())).C)
    cells, load = next(iter(s.sections.values())).cells, s.spec["loads"][0]
    corners = np.vstack([c.coords for c in cells])
    wall = min(min(np.ptp(c.coords[:, 0]), np.ptp(c.coords[:, 1])) for c in cells)
    rows += [num("EBBT u_z*1e8 (m), P L^3/(192 E I)", src, bb["uz_e8_m"]["EBBT"], u * 1e8, ".4f", rel=1e-3),
             text("EBBT DOFs", src, bb["dofs"]["EBBT"], "-", "a closed form, no DOFs"),
             text("solid", src, f"{bb['uz_e8_m']['solid']:g} ({bb['dofs']['solid']} DOFs)", "-",
                  "the book's 3D solid model; avc's LE results approach it from below (cuf.md)"),
             num("E_GPa", "literature", bb["E_GPa"], E, ".2f", rel=1e-6),
             num("nu", "literature", bb["nu"], nu, ".3f", rel=1e-6),
             num("length_m", src, bb["length_m"], np.ptp(s.dofmap.node_xyz[:, 1]), ".2f", rel=1e-6),
             num("side_m", src, bb["side_m"], np.ptp(corners[:, 0]), ".2f", rel=1e-6),
             num("wall_thickness_m", src, bb["wall_thickness_m"], wall, ".3f", rel=1e-6),
             text("load", src, bb["load"], f"`[[loads]]`: {load['force']} N at {load['at']} m",
                  "model file")]
    return [("box_beam", ("`models/box_beam.toml` (10 B4, full integration), static 1 N; 9 and 11 L9: the "
             "bottom side split in 2 and 4."), rows)]


def bimorph_section(ref):
    from avc.cuf.structure import load_structure
    bm = ref["bimorph"]
    s = load_structure(ROOT / "models" / "pvdf_bimorph.toml")
    tip = s.static({"top": 1.0}).probes["tip"][2]
    xyz = s.dofmap.node_xyz
    rows = [num("tip_deflection_1V_m", "(3/2) d31 V (L/h)^2", bm["tip_deflection_1V_m"], tip, ".4g", rel=0.08),
            num("length_mm", "literature", bm["length_mm"], 1e3 * np.ptp(xyz[:, 1]), ".1f", rel=1e-6),
            num("width_mm", "literature", bm["width_mm"], 1e3 * np.ptp(xyz[:, 0]), ".1f", rel=1e-6)]
    for key in ("layers", "E_GPa", "d31_m_V", "nu", "eps_r"):
        rows.append(text(key, "literature", bm[key], "input", "material of `models/pvdf_bimorph.toml`"))
    return [("bimorph", "`models/pvdf_bimorph.toml`, 1 V across the two layers.", rows)]


SECTIONS = [
    ("plate", "The thesis plate (Sections 3, 3.1; Tables 5, 6, 24)", plate_section),
    ("materials", "Materials (Tables 3, 4)", materials_section),
    ("prototypes", "Prototypes (Tables 7, 8)", prototypes_section),
    ("damping", "Damping (Tables 9-11)", damping_section),
    ("rom", "Reduced-order model and its stability (eq. 3.4, Tables 12-14)", rom_section),
    ("circuits", "Circuits (Sections 2.3.5, 3.4.2, 3.6.1; Tables 15, 16)", circuits_section),
    ("simulation", "Sampled closed loop (Section 3.6.3, eqs. 3.15-3.19, Table 25)", simulation_section),
    ("experiment", "Experiment settings and results (Sections 2.6, 3.2.2, 3.6.2; Table 22)",
     experiment_section),
    ("box_beam", "Box beam (Table 1)", box_beam_section),
    ("bimorph", "PVDF bimorph (literature)", bimorph_section),
]


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    out = Path(argv[0]) if argv else ROOT / "docs" / "validation.md"
    ref = load_reference()
    parts, counts, t_start = [], {True: 0, False: 0, None: 0}, time.perf_counter()
    outside = {}
    for key, title, build in SECTIONS:
        t0 = time.perf_counter()
        blocks = build(ref)
        body = []
        for sub, intro, rows in blocks:
            for r in rows:
                counts[r.within] += 1
                if r.within is False:
                    outside.setdefault(r.note, []).append(f"{r.quantity} ({sub})")
            body.append(f"### `[{sub}]`\n\n" + (intro + "\n\n" if intro else "") + markdown(rows))
        parts.append(f"## `[{key}]` {title}\n\n" + "\n\n".join(body))
        print(f"[{key}] {time.perf_counter() - t0:.1f} s", flush=True)
    from avc.io.files import atomic_write
    sys.path.insert(0, str(ROOT / "docs"))
    from check_references import linked           # thesis citations as links to references.md
    atomic_write(out, linked(_page(parts, counts, outside, time.perf_counter() - t_start)))
    return 0


def _summary(outside):
    """One bullet per explanation of the rows outside their tolerance."""
    lines = ["## Where avc and the thesis differ by more than the tolerance", ""]
    for note, where in outside.items():
        shown = ", ".join(where[:3]) + (f" and {len(where) - 3} more" if len(where) > 3 else "")
        lines.append(f"* {note[0].upper()}{note[1:]}. Rows: {shown}.")
    return "\n".join(lines)


def _page(parts, counts, outside, seconds):
    head = (
        "# Validation tables: the thesis's figures and avc's\n\n"
        "_Generated by `python docs/validation_tables.py` (do not edit by hand); "
        f"{counts[True]} rows within their tolerance, {counts[False]} outside it (each explained), "
        f"{counts[None]} not compared (measured data, settings, times of another machine). "
        f"The run took about {5 * round(seconds / 5):.0f} s._\n\n"
        "Every figure of `tests/data/thesis_reference.toml` (the thesis's reference figures, described in "
        "[references.md](references.md)) "
        "has a row. **thesis** is the reference value as printed (or derived, where the reference says so), "
        "**avc** is computed by the generator with avc's public functions and the model files in `models/`, "
        "**difference** is relative (%) unless a unit is shown, **tolerance** is that of the test that "
        "checks the same figure where there is one (tests/), otherwise the accuracy the method claims in its "
        "module page. Rows outside their tolerance, and rows avc cannot reproduce, carry the "
        "reason; the longer stories are in the module pages named there (`cuf.md`, `identify.md`, "
        "`control.md`, `circuits.md`, `simulate.md`).\n\n")
    return head + _summary(outside) + "\n\n" + "\n\n".join(parts) + "\n"


if __name__ == "__main__":
    sys.exit(main())
