"""Speed of allmargin, sensitivity_peaks and tune_pd against baselines measured in the same run.

Systems: the thesis ROM (eq. 3.4, 8 states), a 30-mode non-collocated loop
(60 states, zeta 0.5 %), a 200-state synthetic modal model of a clamped
plate (100 modes, zeta 0.3-1 %, sensor and actuator at different points) and
the 200-state modal model of ``thesis_plate`` (100 modes, Rayleigh damping).

Baselines: ``control.stability_margins(returnall=True)`` where it runs, and
a brute-force evaluation of the modal sum on a 10^6-point grid; for
``tune_pd``, a 40 x 40 grid search over (Kp, Kd) with the same Ms grid and
eigenvalue decay rate.

Damping design (issue 17) on ``thesis_plate``'s full model (40 modes + static correction, the
20 us loop): the designed PD against a lattice search of PDs under the same limits (the
acceptance: within 10 %), and every controller type designed for the nominal model and for the
nominal and the three diagnosed prototypes at once, with its time.

Run: ``python -m benchmarks.bench_control``.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np

from benchmarks._report import best_time, table, write_section

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))


def _modal(n, zeta, gain, xa=0.17, xs=0.71, f1=30.0, power=1.5):
    import control
    k = np.arange(1, n + 1)
    wn = 2 * np.pi * f1 * k ** power
    z = zeta if np.ndim(zeta) else np.full(n, zeta)
    A = np.zeros((2 * n, 2 * n))
    B = np.zeros((2 * n, 1))
    C = np.zeros((1, 2 * n))
    for i in range(n):
        A[2 * i:2 * i + 2, 2 * i:2 * i + 2] = [[0, 1], [-wn[i] ** 2, -2 * z[i] * wn[i]]]
        B[2 * i + 1, 0] = np.sin(k[i] * np.pi * xa)
        C[0, 2 * i] = gain * wn[0] ** 2 * np.sin(k[i] * np.pi * xs)
    r = gain * wn[0] ** 2 * np.sin(k * np.pi * xs) * np.sin(k * np.pi * xa)
    return control.ss(A, B, C, 0), (r, wn, z)


def _thesis_plate_modal(n_modes):
    """The actuator -> sensor plant of models/thesis_plate.toml (Rayleigh 4.5, 2.25e-6; Table 11) as a
    modal state space; its sensor voltage has the opposite static sign to the ROM's, hence -G."""
    from avc.cuf.structure import load_structure
    from avc.systems.plant import PiezoPlant
    plant = PiezoPlant(load_structure("models/thesis_plate.toml"), rayleigh=(4.5, 2.25e-6))
    return -plant.select(plant.part.inputs, plant.sensors).to_statespace(n_modes=n_modes)


def _brute(params, w):
    r, wn, z = params
    out = np.zeros(w.size, complex)
    for i in range(0, w.size, 20000):
        s = 1j * w[i:i + 20000, None]
        out[i:i + 20000] = np.sum(r / (s ** 2 + 2 * z * wn * s + wn ** 2), axis=1)
    return out


def _control_margins(L):
    import control
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            t = best_time(lambda: control.stability_margins(L, returnall=True), repeat=3)
            return t, None
        except Exception as exc:              # noqa: BLE001 - the failure is the result
            return None, type(exc).__name__


def bench_margins():
    from avc.analysis import LoopResponse, allmargin, sensitivity_peaks
    from conftest import load_reference
    from test_analysis_plants import rom
    rows = []
    G = rom(load_reference())
    cases = [("thesis ROM (eq. 3.4)", G, None)]
    L30, p30 = _modal(30, 0.005, 1.0)
    cases.append(("30-mode non-collocated, zeta 0.5 %", L30, p30))
    zeta = np.linspace(0.003, 0.01, 100)
    L200, p200 = _modal(100, zeta, 0.3, xa=0.13, xs=0.62, f1=20.0, power=1.7)
    cases.append(("200-state synthetic plate modal model", L200, p200))
    cases.append(("thesis_plate, 100-mode modal model (200 states), -G", _thesis_plate_modal(100), None))
    for name, L, params in cases:
        m = allmargin(L)
        s = sensitivity_peaks(L)
        t_am = best_time(lambda: allmargin(L))
        t_sp = best_time(lambda: sensitivity_peaks(L))
        t_ct, err = _control_margins(L)
        if params is not None:
            wmin, wmax = params[1].min() / 20, params[1].max() * 20
            w = np.logspace(np.log10(wmin), np.log10(wmax), 1_000_000)
            t_bf = best_time(lambda: _brute(params, w), repeat=1)
            ms_bf = float(np.max(1 / np.abs(1 + _brute(params, w))))
            bf = f"{t_bf:.2f} s ({t_bf / t_am:.0f}x); Ms {ms_bf:.4g}"
        else:
            bf = "-"
        ctl = f"{t_ct * 1e3:.1f} ms ({t_ct / t_am:.2f}x)" if t_ct else f"fails ({err})"
        rows.append([name, LoopResponse(L).poles.size, m.pm_frequencies.size, m.gm_frequencies.size,
                     f"{s.Ms:.4g}", "yes" if m.stable else "no", f"{t_am * 1e3:.1f} ms",
                     f"{t_sp * 1e3:.1f} ms", ctl, bf])
    return table(["loop", "states", "gain crossovers", "phase crossovers", "Ms", "stable",
                  "allmargin", "sensitivity_peaks", "control.stability_margins (ratio)",
                  "brute force 1e6 points (ratio to allmargin); its Ms"], rows)


def bench_tune():
    from avc.analysis.response import LoopResponse
    from avc.tuning import PDController, band_decay_rate, tune_pd
    from conftest import load_reference
    from test_analysis_plants import rom
    G = rom(load_reference())
    band = (2000.0, 10000.0)
    opts = dict(ms_max=2.0, kp_bounds=(0, 1000), kd_bounds=(0, 0.1), band=band)
    r = tune_pd(G, **opts)
    t_tune = best_time(lambda: tune_pd(G, **opts), repeat=3)
    rt = tune_pd(G, **opts, tau=(1e-6, 1e-3), delay=20e-6)
    t_tau = best_time(lambda: tune_pd(G, **opts, tau=(1e-6, 1e-3), delay=20e-6), repeat=3)
    w = LoopResponse(G).grid(points_per_decade=40, per_resonance=31)
    gw = LoopResponse(G)(w)

    def grid_search():
        best = (0.0, None)
        for kp in np.linspace(0, 1000, 40):
            for kd in np.linspace(0, 0.1, 40):
                pd = PDController(kp, kd)
                if np.max(1 / np.abs(1 + pd.response(w) * gw)) > 2.0:
                    continue
                rate = band_decay_rate(G, pd, band)
                if rate > best[0]:
                    best = (rate, pd)
        return best
    t_grid = best_time(grid_search, repeat=1)
    gbest = grid_search()
    rows = [["tune_pd, ideal PD", f"{t_tune:.2f} s", f"{r.controller.kp:.4g}",
             f"{r.controller.kd:.4g}", "-", f"{r.decay_rate:.1f}", f"{r.checks[0].Ms:.3f}"],
            ["tune_pd, tau tuned, 20 us delay", f"{t_tau:.2f} s", f"{rt.controller.kp:.4g}",
             f"{rt.controller.kd:.4g}", f"{rt.controller.tau:.3g}", f"{rt.decay_rate:.1f}",
             f"{rt.checks[0].Ms:.3f}"],
            [f"baseline: 40 x 40 grid search ({t_grid / t_tune:.1f}x the ideal tune_pd time)",
             f"{t_grid:.2f} s", f"{gbest[1].kp:.4g}", f"{gbest[1].kd:.4g}", "-",
             f"{gbest[0]:.1f}", "-"]]
    return table(["method (thesis ROM, Ms <= 2, band 2000-10000 rad/s)", "time", "Kp", "Kd",
                  "tau (s)", "slowest band decay (1/s)", "dense-grid Ms"], rows)


def bench_design():
    import time

    from avc import api
    from avc.threads import limited
    from avc.tuning.design import DesignProblem
    from avc.tuning.search import grid_search
    model = api.build("models/thesis_plate.toml")
    G = api.full_plant(model)
    t0 = time.perf_counter()
    pd = api.design([G], names=["full model"], controller="pd")
    t_pd = time.perf_counter() - t0
    axes = [np.linspace(-4, 1, 26), np.geomspace(3e-5, 3e-3, 24), np.geomspace(1e-5, 2e-3, 16)]
    t0 = time.perf_counter()
    with limited():
        best = grid_search(DesignProblem([G], names=["full model"], controller="pd"), axes)
    t_grid = time.perf_counter() - t0
    rows = [["designed PD (CasADi, 4 starts)", f"{t_pd:.1f} s", api.describe_controller(pd.controller),
             f"{1e3 * pd.value:.2f}", f"{pd.worst_ms:.3f}"],
            [f"baseline: lattice search, {best.evaluated} points ({t_grid / t_pd:.1f}x the design's time)",
             f"{t_grid:.1f} s", api.describe_controller(best.controller), f"{1e3 * best.value:.2f}",
             f"{max(c.Ms for c in best.checks):.3f}"]]
    acceptance = table(["PD on the full model (nominal)", "time", "law", "min(zeta2, zeta3) (1e-3)", "Ms"], rows)
    acceptance += (f"\n\nThe design reaches {100 * pd.value / best.value:.1f} % of the lattice's best "
                   "(acceptance: at least 90 %).\n")
    plants = api.design_plants(model)
    # the design of avc run (four plants, the analog loop) with and without the modes the loop cannot see
    import avc.tuning.loops as loops
    t0 = time.perf_counter()
    robust = api.design(plants, controller="pd")
    t_robust = time.perf_counter() - t0
    kept, loops.DECOUPLED = loops.DECOUPLED, -1.0
    try:
        t0 = time.perf_counter()
        full = api.design(plants, controller="pd")
        t_full = time.perf_counter() - t0
    finally:
        loops.DECOUPLED = kept
    n_left = sum(len(loops.ModalPlant(p).decoupled) for p in plants.plants)
    acceptance += "\n" + table(
        ["PD for the full model and the 3 prototypes (avc run's tune)", "time", "law", "worst target zeta (1e-3)"],
        [[f"modes the loop cannot see left out ({n_left} over the four plants)", f"{t_robust:.1f} s",
          api.describe_controller(robust.controller), f"{1e3 * robust.worst_zeta:.2f}"],
         [f"baseline: every mode kept ({t_full / t_robust:.1f}x the time)", f"{t_full:.1f} s",
          api.describe_controller(full.controller), f"{1e3 * full.worst_zeta:.2f}"]]) + "\n"
    rows = []
    for name in ("pd", "d", "ppf", "irc", "h2"):
        for label, ps in (("nominal", [G]), ("nominal + 3 prototypes", plants)):
            names = ["full model"] if label == "nominal" else None
            t0 = time.perf_counter()
            r = api.h2_design(ps, names=names) if name == "h2" else api.design(ps, names=names, controller=name)
            dt = time.perf_counter() - t0
            if r is None:
                rows.append([name.upper(), label, f"{dt:.1f} s", "no design meets the limits", "-", "-"])
                continue
            z = [round(1e3 * min(c.target_zeta[k] for c in r.checks), 2) for k in range(2)]
            rows.append([r.family, label, f"{dt:.1f} s", api.describe_controller(r.controller),
                         f"{z[0]:.2f}, {z[1]:.2f}", f"{r.worst_ms:.3f}"])
    families = table(["controller", "plants", "time", "law", "worst zeta2, zeta3 (1e-3)", "worst Ms"], rows)
    return acceptance, families


def main():
    acceptance, families = bench_design()
    body = ("### allmargin and sensitivity_peaks\n\n" + bench_margins()
            + "\n\nTimes are the best of 3 runs.  `control.stability_margins` converts the state "
              "space to polynomials, which overflows for the lightly damped high-order loops.\n\n"
            + "### tune_pd (CasADi/IPOPT)\n\n" + bench_tune()
            + "\n\nThe grid search only sees gains on its 40 x 40 lattice; tune_pd includes the "
              "independent dense-grid verification in its time.\n"
            + "\n### Damping design on the full model (issue 17)\n\n" + acceptance
            + "\nEvery controller type, designed for the nominal full model alone and for it and the three "
              "diagnosed prototypes at once (Ms <= 2 on each, the 20 us sampled loop, the analog loop for the "
              "robust set, |u + d| <= 12 V for an 8 V step):\n\n" + families
            + "\nTimes include the scan of starts, every solve and the independent verification of each "
              "candidate; one BLAS thread.\n")
    write_section("bench_control", "Control: margins, sensitivity peaks, PD tuning", body)
    print(body)


if __name__ == "__main__":
    main()
