"""Closed-loop simulation of the thesis plate (issue 8): full order, modal path, the thesis's dense way.

``models/thesis_plate.toml`` (5733 DOFs; 4602 free displacements and 339 free potentials
after the electrical setup), Rayleigh damping (4.5, 2.25e-6) of Table 11, a unit step on the
actuator (Table 25's disturbance), 10,000 steps of 20 us in closed loop: the sensor read with
its raw polarity, the printed PD law of eq. 3.17 behind the 2 kHz filter of eq. 3.16, with eq.
3.18's designed PD mapped to this model by the static gain ratio of Table 24 (Kp 6.54, Kd
2.80e-4; docs/simulate.md).

Baseline, in the same run: the thesis's way (Section 2.4.2 and eq. 2.14): dense condensed
matrices (K_cond of eq. 2.58, G_sen of eq. 2.59) and, at every step, a dense solve with
M_1 (eq. 2.15), as MATLAB's backslash does; timed on a few steps and scaled to 10,000.
A second dense variant factorises M_1 once and back-substitutes each step.
"""

from __future__ import annotations

import os
import time
import timeit

import numpy as np
import scipy.linalg as sla

from benchmarks._report import best_time, table, write_section
from avc.cuf.structure import load_structure
from avc.simulate import DiscretePD, loop_system, simulate_loop
from avc.simulate.piezo import static_gain
from avc.systems.condensation import ExplicitCondensation
from avc.systems.plant import PiezoPlant

TS, N_STEPS = 20e-6, 10_000
RAYLEIGH = (4.5, 2.25e-6)
TIP_TABLE_24 = -2.62e-7          # m for 1 V, mesh 5 (5733 DOFs)
PD_EQ_3_18 = (29.22, 1.25e-3)


def thesis_dense(part, steps, prefactored=False):
    """Eq. 2.14 with dense condensed matrices: seconds per step (Newmark, alpha = 0)."""
    t0 = time.perf_counter()
    ec = ExplicitCondensation(part)
    t_cond = time.perf_counter() - t0
    M, K = ec.M, ec.K_cond
    D = RAYLEIGH[0] * M + RAYLEIGH[1] * K
    h, beta, gamma = TS, 0.25, 0.5
    M1 = M + h * gamma * D + h * h * beta * K
    M2 = h * (1 - gamma) * D + h * h * (0.5 - beta) * K
    M3 = D + h * K
    F = ec.G_act[:, 0] * 1.0
    n = M.shape[0]
    u, v, a = np.zeros(n), np.zeros(n), np.zeros(n)
    lu = sla.lu_factor(M1) if prefactored else None
    t0 = time.perf_counter()
    for _ in range(steps):
        rhs = -M2 @ a - M3 @ v - K @ u + F
        a_new = sla.lu_solve(lu, rhs) if prefactored else np.linalg.solve(M1, rhs)
        u = u + h * v + h * h * ((0.5 - beta) * a + beta * a_new)
        v = v + h * ((1 - gamma) * a + gamma * a_new)
        a = a_new
        _ = ec.G_sen @ u
    return t_cond, (time.perf_counter() - t0) / steps


def per_step_breakdown(plant):
    """Milliseconds per step in the triangular solves and in the sparse products; factor entries."""
    h = plant.hht
    x = np.random.default_rng(0).standard_normal(h.n)
    solve = min(timeit.repeat(lambda: h.lu.solve(x), number=20, repeat=5)) / 20
    prod = min(timeit.repeat(lambda: (h.K @ x, h.M @ x, h._K_alg @ x), number=20, repeat=5)) / 20
    fill = h.lu.lu.L.nnz + h.lu.lu.U.nnz
    return 1e3 * solve, 1e3 * prod, fill


def orderings(plant):
    """Factor entries and solve time of the step matrix under other fill-reducing orderings."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as sla
    from scipy.sparse.csgraph import reverse_cuthill_mckee
    h = plant.hht
    A = h.M / (h.beta * h.h ** 2) + (1 - h.alpha) * h.gamma / (h.beta * h.h) * h.D + (1 - h.alpha) * h.K
    d = sp.diags(1.0 / np.sqrt(abs(A.diagonal())))
    A = sp.csc_matrix(d @ A @ d)
    p = reverse_cuthill_mckee(sp.csr_matrix(A), symmetric_mode=True)
    sym = {"diag_pivot_thresh": 0.0, "options": {"SymmetricMode": True}}
    cases = {"minimum degree on A^T + A, diagonal pivots (used)": (A, dict(permc_spec="MMD_AT_PLUS_A", **sym)),
             "COLAMD, diagonal pivots": (A, dict(permc_spec="COLAMD", **sym)),
             "COLAMD, partial pivoting (SuperLU default)": (A, {"permc_spec": "COLAMD"}),
             "reverse Cuthill-McKee, then natural": (sp.csc_matrix(A[p][:, p]), dict(permc_spec="NATURAL", **sym))}
    x = np.random.default_rng(1).standard_normal(h.n)
    rows = []
    for name, (B, kw) in cases.items():
        lu = sla.splu(B, **kw)
        t = min(timeit.repeat(lambda lu=lu: lu.solve(x), number=10, repeat=3)) / 10
        rows.append([name, f"{(lu.L.nnz + lu.U.nnz) / 1e6:.2f} M", f"{1e3 * t:.1f} ms"])
    return rows


def stream_bandwidth():
    """Bytes per second of a large array sum (read only, one pass): the memory bound of a solve."""
    a = np.ones(25_000_000)
    return a.nbytes / min(timeit.repeat(a.sum, number=1, repeat=5))


def nrmse(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(b ** 2)))


def main():
    t0 = time.perf_counter()
    structure = load_structure("models/thesis_plate.toml")
    piezo = PiezoPlant(structure, rayleigh=RAYLEIGH)
    ls = loop_system(piezo)
    t_model = time.perf_counter() - t0
    scale = TIP_TABLE_24 / static_gain(ls.system, 1)
    pd = DiscretePD(scale * PD_EQ_3_18[0], scale * PD_EQ_3_18[1], TS)
    part = piezo.part

    t0 = time.perf_counter()
    modal = ls.modal_plant(TS, n_modes=40)
    t_reduce = time.perf_counter() - t0
    res_modal = simulate_loop(modal, pd, N_STEPS, disturbance=1.0)
    t_modal = best_time(lambda: simulate_loop(modal, pd, N_STEPS, disturbance=1.0, check=False))
    t_check = best_time(lambda: simulate_loop(modal, pd, 0), repeat=1)
    t0 = time.perf_counter()
    modal20 = ls.modal_plant(TS, n_modes=20)
    t_reduce20 = time.perf_counter() - t0
    res_modal20 = simulate_loop(modal20, pd, N_STEPS, disturbance=1.0)
    t_modal20 = best_time(lambda: simulate_loop(modal20, pd, N_STEPS, disturbance=1.0, check=False))

    t0 = time.perf_counter()
    full = ls.plant(TS, check_modes=40)
    t_factor = time.perf_counter() - t0
    t0 = time.perf_counter()
    res_full = simulate_loop(full, pd, N_STEPS, disturbance=1.0, check=modal)     # the same 40-mode check model
    t_full = time.perf_counter() - t0
    load_full = os.getloadavg()[0]
    solve_ms, prod_ms, fill = per_step_breakdown(full)
    loop_ms = 1e3 * best_time(lambda: simulate_loop(full, pd, 200, check=False)) / 200
    order_rows = orderings(full)
    bandwidth = stream_bandwidth()
    factor_bytes = 12 * fill           # a double and a 32-bit row index per entry, read once per step

    t_cond, t_dense = thesis_dense(part, 3)
    _, t_dense_lu = thesis_dense(part, 20, prefactored=True)
    dense_total = t_cond + N_STEPS * t_dense
    dense_lu_total = t_cond + N_STEPS * t_dense_lu

    n_dofs = structure.K.shape[0]
    rows = [
        ["model: load, partition, matrices", f"{t_model:.2f} s", ""],
        ["thesis's way: dense condensation (eqs. 2.58-2.59)", f"{t_cond:.1f} s", ""],
        ["thesis's way: one step (dense solve with M_1, eq. 2.14)", f"{t_dense:.2f} s", ""],
        [f"thesis's way: {N_STEPS} steps (scaled)", f"{dense_total:.0f} s", "1 (baseline)"],
        [f"dense, M_1 factorised once: {N_STEPS} steps (scaled)", f"{dense_lu_total:.0f} s",
         f"{dense_total / dense_lu_total:.0f}x"],
        ["full order: factorisation + output maps", f"{t_factor:.2f} s", ""],
        [f"full order (HHT, sparse, {ls.system.n} unknowns): {N_STEPS} closed-loop steps",
         f"{t_full:.1f} s", f"{dense_total / (t_factor + t_full):.0f}x"],
        ["modal path: reduction (40 modes + static correction, ZOH)", f"{t_reduce:.2f} s", ""],
        ["modal path: stability check of the sampled loop", f"{t_check:.3f} s", ""],
        [f"modal path: {N_STEPS} closed-loop steps", f"{t_modal:.2f} s",
         f"{dense_total / (t_reduce + t_modal):.0f}x (with reduction)"],
        ["modal path, 20 modes + static correction: reduction", f"{t_reduce20:.2f} s", ""],
        [f"modal path, 20 modes: {N_STEPS} closed-loop steps", f"{t_modal20:.2f} s",
         f"{dense_total / (t_reduce20 + t_modal20):.0f}x (with reduction)"],
    ]
    load = os.getloadavg()[0]
    body = f"""`thesis_plate` ({n_dofs} DOFs), 1 V actuator step, {N_STEPS} steps of 20 us in closed loop
(raw sensor polarity, eq. 3.17 as printed, eq. 3.18's PD mapped to this model: Kp {pd.kp:.2f}, Kd {pd.kd:.3g}
s, 2 kHz filter), Rayleigh (4.5, 2.25e-6). Ratios: time of the thesis's way over the time of each method,
all measured in this run (the thesis's way timed on 3 steps and scaled). Load average at the end of the
run: {load:.1f} on {os.cpu_count()} cores (the machine is shared: every time below stretches with the load).

{table(["step", "time", "speed-up"], rows)}

Targets (issue 8): full order under 60 s: **{"met" if t_factor + t_full < 60 else "not met"}**
({t_factor + t_full:.0f} s); modal path under 2 s: the loop **{"met" if t_modal < 2 else "not met"}**
({t_modal:.2f} s), the reduction and the loop together **{"met" if t_reduce + t_modal < 2 else "not met"}**
with 40 modes ({t_reduce + t_modal:.2f} s) and **{"met" if t_reduce20 + t_modal20 < 2 else "not met"}** with
20 modes ({t_reduce20 + t_modal20:.2f} s; agreement with the full order below); the reduction is done
once per model and reused for every controller.
For scale: the thesis reports about 1 h 15 min for one such run in MATLAB (Section 3.6.3), on
another machine.

Where the full-order time goes, measured together after the run: a 200-step loop takes
{loop_ms:.1f} ms per step, of which {solve_ms:.1f} ms are the two sparse triangular solves (SuperLU,
{fill / 1e6:.2f} M factor entries) and {prod_ms:.1f} ms the sparse products (K, M and the potential
rows); vector updates and Python take the rest. The 10,000-step run averaged
{1e3 * t_full / N_STEPS:.1f} ms per step (load average {load_full:.1f} when it ended).

What bounds the solve: each step reads the whole factor once, {factor_bytes / 1e6:.0f} MB (a double and
a 32-bit index per entry), i.e. {factor_bytes / (solve_ms * 1e-3) / 1e9:.1f} GB/s at the measured solve
time, against {bandwidth / 1e9:.1f} GB/s for a one-pass sum of a 200 MB array in this run: the solve
runs at {100 * factor_bytes / (solve_ms * 1e-3) / bandwidth:.0f} % of the memory bandwidth. A solve at
full bandwidth would take {1e3 * factor_bytes / bandwidth:.1f} ms per step ({N_STEPS * factor_bytes /
bandwidth:.0f} s for the run): the rest is presumably SuperLU's triangular-solve kernel (it keeps
U by columns outside the supernodes), so a faster kernel (a supernodal symmetric-indefinite solver
such as PARDISO or MUMPS, not among avc's dependencies) or fewer factor entries are the ways down. The orderings tried (same
step matrix, scaled, measured in this run):

{table(["ordering", "factor entries", "solve"], order_rows)}

SuperLU's solve holds the GIL (two solves in two threads take twice one), so the two cores cannot
share a step; SuperLU's `relax` (1, 2, 8 tried separately) leaves the factor at 2.19 M entries and
the solve time unchanged, and `relax` combined with `panel_size` crashed scipy 1.17's SuperLU (heap
corruption). One factorisation is already reused, so the full-order cost is one pair of triangular solves
per sample.

Agreement of the two paths on this run (NRMSE): sensor voltage
{100 * nrmse(res_modal.output("sensor"), res_full.output("sensor")):.2f} %, tip displacement
{100 * nrmse(res_modal.output("tip"), res_full.output("tip")):.2f} % with 40 modes,
{100 * nrmse(res_modal20.output("sensor"), res_full.output("sensor")):.2f} % and
{100 * nrmse(res_modal20.output("tip"), res_full.output("tip")):.2f} % with 20 modes: under the
1 % of issue 8 without sub-steps (tests/test_simulate_thesis.py asserts it for 40 modes on the same
loop). The modal loop's time is Python's per-sample overhead, not the model's size (20 and 40 modes take
about the same).
"""
    write_section("bench_simulate", "Closed-loop simulation (issue 8)", body)
    print(body)


if __name__ == "__main__":
    main()
