"""Closed-loop simulation of the thesis plate (issue 8): full order, modal path, the thesis's dense way.

``models/thesis_plate.toml`` (5733 DOFs; 4602 free displacements and 339 free potentials
after the electrical setup), Rayleigh damping (4.5, 2.25e-6) of Table 11, 8 V step on the
actuator, 10,000 steps of 20 us in closed loop with a sampled backward-difference D
controller (Kd 1e-4, behind the 2 kHz filter of eq. 3.16; the thesis's own gains make this
model's sampled loop unstable, see docs/simulate.md).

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
from avc.simulate import DiscretePD, simulate_loop
from avc.simulate.piezo import piezo_matrices
from avc.systems.condensation import ExplicitCondensation, partition

TS, N_STEPS = 20e-6, 10_000
RAYLEIGH = (4.5, 2.25e-6)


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
    F = ec.G_act[:, 0] * 8.0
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
    """Milliseconds per step in the triangular solves and in the sparse products."""
    h = plant.hht
    x = np.random.default_rng(0).standard_normal(h.n)
    solve = timeit.timeit(lambda: h.lu.solve(x), number=50) / 50
    prod = timeit.timeit(lambda: (h.K @ x, h.M @ x, h._K_alg @ x), number=50) / 50
    fill = h.lu.lu.L.nnz + h.lu.lu.U.nnz
    return 1e3 * solve, 1e3 * prod, fill


def nrmse(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(b ** 2)))


def main():
    t0 = time.perf_counter()
    structure = load_structure("models/thesis_plate.toml")
    part = partition(structure, electrodes="open")
    sm = piezo_matrices(structure, part, rayleigh=RAYLEIGH)
    t_model = time.perf_counter() - t0
    pd = DiscretePD(0.0, 1e-4, TS, "backward")

    t0 = time.perf_counter()
    modal = sm.modal_plant(TS, n_modes=40)
    t_reduce = time.perf_counter() - t0
    res_modal = simulate_loop(modal, pd, N_STEPS)
    t_modal = best_time(lambda: simulate_loop(modal, pd, N_STEPS, check=False))
    t_check = best_time(lambda: simulate_loop(modal, pd, 0), repeat=1)

    t0 = time.perf_counter()
    full = sm.plant(TS, check_modes=40)
    t_factor = time.perf_counter() - t0
    t0 = time.perf_counter()
    res_full = simulate_loop(full, pd, N_STEPS, check=modal)     # the same 40-mode check model
    t_full = time.perf_counter() - t0
    load_full = os.getloadavg()[0]
    solve_ms, prod_ms, fill = per_step_breakdown(full)
    loop_ms = 1e3 * best_time(lambda: simulate_loop(full, pd, 200, check=False)) / 200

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
        [f"full order (HHT, sparse, {sm.K.shape[0]} unknowns): {N_STEPS} closed-loop steps",
         f"{t_full:.1f} s", f"{dense_total / (t_factor + t_full):.0f}x"],
        ["modal path: reduction (40 modes + static correction, ZOH)", f"{t_reduce:.2f} s", ""],
        ["modal path: stability check of the sampled loop", f"{t_check:.3f} s", ""],
        [f"modal path: {N_STEPS} closed-loop steps", f"{t_modal:.2f} s",
         f"{dense_total / (t_reduce + t_modal):.0f}x (with reduction)"],
    ]
    load = os.getloadavg()[0]
    body = f"""`thesis_plate` ({n_dofs} DOFs), 8 V actuator step, {N_STEPS} steps of 20 us in closed loop
(backward-difference D, Kd 1e-4, 2 kHz filter), Rayleigh (4.5, 2.25e-6). Ratios: time of the thesis's way over
the time of each method, all measured in this run (the thesis's way timed on 3 steps and scaled).
Load average at the end of the run: {load:.1f} on {os.cpu_count()} cores (the machine is shared).

{table(["step", "time", "speed-up"], rows)}

Targets (issue 8): full order under 60 s: **{"met" if t_factor + t_full < 60 else "not met"}**
({t_factor + t_full:.0f} s); modal path under 2 s: the loop **{"met" if t_modal < 2 else "not met"}**
({t_modal:.2f} s), the reduction and the loop together **{"met" if t_reduce + t_modal < 2 else "not met"}**
({t_reduce + t_modal:.2f} s; the reduction is done once per model and reused for every controller).
For scale: the thesis reports about 1 h 15 min for one such run in MATLAB (Section 3.6.3), on
another machine.

Where the full-order time goes, measured together after the run: a 200-step loop takes
{loop_ms:.1f} ms per step, of which {solve_ms:.1f} ms are the two sparse triangular solves (SuperLU,
{fill / 1e6:.2f} M factor entries) and {prod_ms:.1f} ms the sparse products (K, M and the potential
rows); vector updates and Python take the rest. The 10,000-step run averaged
{1e3 * t_full / N_STEPS:.1f} ms per step (load average {load_full:.1f} when it ended: other
engineers' jobs share the 2 cores). The solve is bounded by reading the factor once per step: the
LE cross-section couples every DOF of a beam node section, so the factor of this 1-D chain of dense
node blocks cannot be much sparser than its band; one factorisation is already reused, so the
full-order cost is one pair of triangular solves per sample.

Agreement of the two paths on this run (NRMSE): sensor voltage
{100 * nrmse(res_modal.output("sensor"), res_full.output("sensor")):.2f} %, tip displacement
{100 * nrmse(res_modal.output("tip"), res_full.output("tip")):.2f} %. The sensor's difference is the
full-order HHT's period error at 20 us on the sensor's strong modes above 2 kHz (omega h > 0.3);
with 4 sub-steps of 5 us it falls below 1 % (tests/test_simulate_piezo.py).
"""
    write_section("bench_simulate", "Closed-loop simulation (issue 8)", body)
    print(body)


if __name__ == "__main__":
    main()
