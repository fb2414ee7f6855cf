"""Frequency response of the thesis plate (issue 4): fast (modal) and exact against plain spsolve.

``thesis_plate`` (5733 DOFs), actuator -> sensor, Rayleigh damping of Table 11
(K_uu reading), 2000 log-spaced frequencies 45 Hz - 2 kHz (Figure 53).

* fast: :func:`avc.systems.frequency.frequency_response` with ``method="fast"``, timed
  whole (modal solve, residual solves, 2000 modal evaluations and the self-check
  against two exact solves), best of 3;
* exact: one scaled sparse complex factorisation per frequency: MKL PARDISO (complex symmetric,
  the analysis done once, a numerical factorisation per frequency; the default when MKL is
  installed) and SuperLU (the fill-reducing ordering reused); timed on a sample of frequencies
  and extrapolated to 2000;
* exact in parallel: the same split over 2 dask worker processes (``avc.parallel.sweep``);
* baseline: ``scipy.sparse.linalg.spsolve`` of the unscaled matrix per frequency
  (SuperLU with its default COLAMD ordering and partial pivoting), on the same sample.

Nothing sets thread variables: avc limits BLAS to one thread inside its factorisations and solves
itself (avc.threads), as the command does; the baselines run under the same limit.
"""

from __future__ import annotations

import os
import time
import warnings

import numpy as np
import scipy.sparse.linalg as sla

from benchmarks._report import table, write_section
from avc.cuf.structure import load_structure
from avc.systems.frequency import SweepSolver, exact_response
from avc.systems.plant import PiezoPlant
from avc.threads import limited

N_FREQ, SAMPLE = 2000, 12


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def spsolve_response(sys, w):
    """The baseline: plain spsolve of (K - w^2 M + i w D) x = B per frequency."""
    out = []
    with limited():
        for x in w:
            A = sys.dynamic_matrix(1j * x)
            out.append((sys.C_d @ sla.spsolve(A, sys.B[:, 0].astype(complex)))[0])
    return np.array(out)


def no_reuse_response(sys, w):
    """Exact SuperLU solves with a fresh ordering at every frequency (what reusing the ordering saves)."""
    out = []
    for x in w:
        solver = SweepSolver(sys, "superlu")
        out.append(solver.response(1j * x)[0, 0])
    return np.array(out)


def with_solver(name, fn):
    old = os.environ.get("AVC_SOLVER")
    os.environ["AVC_SOLVER"] = name
    try:
        return fn()
    finally:
        if old is None:
            os.environ.pop("AVC_SOLVER")
        else:
            os.environ["AVC_SOLVER"] = old


def errors(H, ref):
    return (float(np.max(np.abs(np.abs(H) - np.abs(ref)) / np.abs(ref))),
            float(np.max(np.abs(np.angle(H / ref, deg=True)))))


def main():
    warnings.simplefilter("ignore", FutureWarning)
    import control  # noqa: F401  (imported before timing)
    structure = load_structure("models/thesis_plate.toml")
    t_plant, plant = _timed(lambda: PiezoPlant(structure, rayleigh=(4.5, 2.25e-6)))
    sys = plant.select(["actuator"], ["sensor"])
    w = 2 * np.pi * np.geomspace(45.0, 2000.0, N_FREQ)
    idx = np.unique(np.linspace(0, N_FREQ - 1, SAMPLE).astype(int))
    ws = w[idx]

    t_fast, frd = min((_timed(lambda: sys.frequency_response(w, "fast")) for _ in range(3)), key=lambda r: r[0])
    t_fast_nc, _ = min((_timed(lambda: sys.frequency_response(w, "fast", check=False)) for _ in range(3)),
                       key=lambda r: r[0])
    t_exact, H_exact = _timed(lambda: with_solver("pardiso", lambda: exact_response(sys, ws)[0, 0]))
    t_slu, H_slu = _timed(lambda: with_solver("superlu", lambda: exact_response(sys, ws)[0, 0]))
    t_fresh, H_fresh = _timed(lambda: no_reuse_response(sys, ws))
    ws_par = w[np.unique(np.linspace(0, N_FREQ - 1, 4 * SAMPLE).astype(int))]
    t_par, _ = _timed(lambda: exact_response(sys, ws_par, workers=2))
    t_base, H_base = _timed(lambda: spsolve_response(sys, ws))
    per = {k: v / len(ws) for k, v in (("exact", t_exact), ("slu", t_slu), ("fresh", t_fresh), ("base", t_base))}
    per["par"] = t_par / len(ws_par)
    full = {k: v * N_FREQ for k, v in per.items()}
    e_fast = errors(frd.frdata[0, 0][idx], H_exact)
    e_base = errors(H_base, H_exact)
    e_fresh = errors(H_fresh, H_exact)
    e_slu = errors(H_slu, H_exact)

    rows = [
        ["fast (modal + residual, self-checked)", f"{t_fast:.2f}", "measured",
         f"{full['base'] / t_fast:.0f}x", f"{e_fast[0]:.1e} / {e_fast[1]:.3f}"],
        ["fast, without the self-check", f"{t_fast_nc:.2f}", "measured", f"{full['base'] / t_fast_nc:.0f}x", "same"],
        ["exact, PARDISO (one analysis, a factorisation per frequency)", f"{full['exact']:.0f}",
         f"{per['exact']:.3f} s x {N_FREQ}", f"{full['base'] / full['exact']:.2f}x", "reference"],
        ["exact, SuperLU (ordering reused)", f"{full['slu']:.0f}", f"{per['slu']:.3f} s x {N_FREQ}",
         f"{full['base'] / full['slu']:.2f}x", f"{e_slu[0]:.1e} / {e_slu[1]:.3f}"],
        ["exact, 2 dask workers (avc.parallel)", f"{full['par']:.0f}", f"{per['par']:.3f} s x {N_FREQ}",
         f"{full['base'] / full['par']:.2f}x", "same solver"],
        ["exact, SuperLU, fresh ordering per frequency", f"{full['fresh']:.0f}", f"{per['fresh']:.3f} s x {N_FREQ}",
         f"{full['base'] / full['fresh']:.2f}x", f"{e_fresh[0]:.1e} / {e_fresh[1]:.3f}"],
        ["baseline: spsolve per frequency", f"{full['base']:.0f}", f"{per['base']:.3f} s x {N_FREQ}", "1x",
         f"{e_base[0]:.1e} / {e_base[1]:.3f}"],
    ]
    body = (f"`thesis_plate` ({structure.n_dofs} DOFs; the plant keeps {sys.n} unknowns, {len(sys.algebraic)} of "
            f"them potentials), actuator -> sensor, Rayleigh alpha = 4.5, beta = 2.25e-6 (Table 11, K_uu reading), "
            f"{N_FREQ} log-spaced frequencies 45 Hz - 2 kHz. Exact and baseline timed on {len(ws)} frequencies "
            f"of the grid and extrapolated (the parallel run on {len(ws_par)}, cluster start-up included). Plant set-up {t_plant:.2f} s (not included). The fast method kept "
            f"{frd.check.n_modes} modes (up to {frd.check.n_modes and sys.modal(frd.check.n_modes).frequencies_hz[-1]:.0f}"
            f" Hz); its self-check at {', '.join(f'{x:.0f}' for x in frd.check.omega / (2 * np.pi))} Hz: "
            f"{frd.check.magnitude_error:.1e} magnitude, {frd.check.phase_error_deg:.3f} deg.\n\n"
            + table(["method", "time for 2000 frequencies (s)", "how", "speed-up vs spsolve",
                     "max error vs exact on the sample (magnitude rel. / phase deg)"], rows)
            + "\n\nPARDISO keeps its analysis (ordering and symbolic factorisation) between frequencies "
              "and repeats only the numerical factorisation; SuperLU cannot reuse a symbolic factorisation, so "
              "the fill-reducing ordering (minimum degree on A + A^T, diagonal pivots) is all it reuses. "
              "The fast method's time is the default (PARDISO, the check by GMRES from the modal solution); "
              "docs/benchmarks.md's bench_speed section compares it with the method before. "
              "The baseline's error is that of an unscaled solve of a matrix whose displacement and potential "
              "blocks differ by ~1e20 in scale.")
    write_section("bench_systems", "Frequency response of the thesis plate (systems)", body)
    print(body)


if __name__ == "__main__":
    main()
