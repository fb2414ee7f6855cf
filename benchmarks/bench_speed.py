"""Speed as a user runs it (issue 14): the command line under load, the full-order step, the fast FRF.

Run as ``python -m benchmarks.bench_speed`` in a default environment (no thread variables: the
script refuses to run if OPENBLAS_NUM_THREADS, OMP_NUM_THREADS, MKL_NUM_THREADS or AVC_THREADS is
set, because the ``avc`` command does not set them).  Every figure is a ratio of two measurements
made in this run, interleaved so that both see the same load:

1. ``avc frf models/thesis_plate.toml --rayleigh 4.5,2.25e-6 -n 2000 --method fast -o F.csv`` as a
   subprocess, against the same work in this process (build, plant, FRF, CSV; imports done), both
   while two busy processes load the two cores; plus one run of the command with the libraries'
   default threads (``--threads default``) to show what the thread control prevents.
2. 10,000 full-order closed-loop steps of thesis_plate (HHT, the tuned PD of ``avc run``): SuperLU
   (the solver before this issue; the step is otherwise unchanged) against PARDISO, and the largest
   difference of the two records relative to their range.
3. The fast FRF (2000 points) with its self-check: before (SuperLU, the check by two direct complex
   solves) against now (PARDISO, the check by GMRES from the modal solution), and SuperLU with the
   new check (what a user without MKL gets).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks._report import table, write_section

ROOT = Path(__file__).resolve().parent.parent
MODEL = ROOT / "models" / "thesis_plate.toml"
THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "AVC_THREADS")
#: The ``avc`` command of this environment (its console script), as a user types it.
AVC = [str(Path(sys.executable).with_name("avc"))] if Path(sys.executable).with_name("avc").exists() \
    else [sys.executable, "-m", "avc"]
FRF_ARGS = ["frf", str(MODEL), "--rayleigh", "4.5,2.25e-6", "-n", "2000", "--method", "fast"]


class Load:
    """Two busy processes (pure-Python spin loops) for the duration of a ``with`` block."""

    def __enter__(self):
        self.procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
        time.sleep(0.5)
        return self

    def __exit__(self, *exc):
        for p in self.procs:
            p.kill()
            p.wait()


def _cli(args, timeout=600):
    env = {k: v for k, v in os.environ.items() if k not in THREAD_VARS}
    t0 = time.perf_counter()
    r = subprocess.run([*AVC, *args], env=env, capture_output=True, text=True,
                       timeout=timeout)
    if r.returncode:
        raise RuntimeError(r.stderr)
    return time.perf_counter() - t0


def _in_process(out):
    from avc.cuf.structure import load_structure
    from avc.io.frf import write_frf
    from avc.systems.plant import PiezoPlant
    t0 = time.perf_counter()
    s = load_structure(MODEL)
    sys_ = PiezoPlant(s, rayleigh=(4.5, 2.25e-6)).select(["actuator"], ["sensor"])
    frd = sys_.frequency_response(2 * np.pi * np.geomspace(45.0, 2000.0, 2000), "fast")
    write_frf(out, frd)
    return time.perf_counter() - t0


def cli_under_load(rounds=3):
    with tempfile.TemporaryDirectory() as d, Load():
        out = Path(d) / "f.csv"
        _in_process(out)                                   # imports and caches out of the timing
        cli, api = [], []
        for _ in range(rounds):
            cli.append(_cli(FRF_ARGS + ["-o", str(out)]))
            api.append(_in_process(out))
        try:
            default = _cli(FRF_ARGS + ["-o", str(out), "--threads", "default"], timeout=900)
        except subprocess.TimeoutExpired:
            default = float("inf")
    return float(np.median(cli)), float(np.median(api)), default


def full_order_steps(n_steps=10_000, rounds=3):
    from avc import api
    from avc.api import discrete_controller
    from avc.simulate import loop_system, simulate_loop
    from avc.simulate.plants import SecondOrderPlant
    from avc.systems.plant import PiezoPlant
    from avc.tuning import PDController
    m = api.build(MODEL)
    ls = loop_system(PiezoPlant(m.structure, rayleigh=(4.5, 2.25e-6)), polarity="positive")
    pd = discrete_controller(PDController(0.0, 1.21e-4, 3.24e-5), 20e-6)
    plants, times, records = {}, {"superlu": [], "pardiso": []}, {}
    for solver in times:
        os.environ["AVC_SOLVER"] = solver
        plants[solver] = SecondOrderPlant(ls.system, 20e-6, [ls.sensor], rayleigh=(4.5, 2.25e-6))
        plants[solver].linear_model()
    os.environ.pop("AVC_SOLVER")
    for _ in range(rounds):
        for solver, plant in plants.items():
            t0 = time.perf_counter()
            records[solver] = simulate_loop(plant, pd, n_steps, 8.0, sensor=ls.sensor, actuator=ls.actuator,
                                            check=False)
            times[solver].append(time.perf_counter() - t0)
    diff = {}
    for name in (ls.sensor, "tip"):
        a, b = records["pardiso"].output(name), records["superlu"].output(name)
        diff[name] = float(np.max(np.abs(a - b)) / np.ptp(b))
    fill = {k: (p.hht.lu.lu.factor_entries if k == "pardiso" else p.hht.lu.lu.L.nnz + p.hht.lu.lu.U.nnz)
            for k, p in plants.items()}
    return {k: min(v) for k, v in times.items()}, diff, fill


def fast_frf(rounds=3):
    from avc.cuf.structure import load_structure
    from avc.systems.plant import PiezoPlant
    sys_ = PiezoPlant(load_structure(MODEL), rayleigh=(4.5, 2.25e-6)).select(["actuator"], ["sensor"])
    w = 2 * np.pi * np.geomspace(45.0, 2000.0, 2000)
    cases = {"before: SuperLU, check by direct solves": ("superlu", "exact"),
             "now: PARDISO, check by GMRES": ("pardiso", True),
             "SuperLU, check by GMRES (no MKL)": ("superlu", True),
             "PARDISO, no check": ("pardiso", False)}
    times = {k: [] for k in cases}
    checks = {}
    sys_.frequency_response(w[:5], "fast", check=False)
    for _ in range(rounds):
        for k, (solver, check) in cases.items():
            os.environ["AVC_SOLVER"] = solver
            t0 = time.perf_counter()
            frd = sys_.frequency_response(w, "fast", check=check)
            times[k].append(time.perf_counter() - t0)
            checks[k] = frd.check
    os.environ.pop("AVC_SOLVER")
    return {k: min(v) for k, v in times.items()}, checks


def main():
    bad = [v for v in THREAD_VARS if v in os.environ]
    if bad:
        sys.exit(f"bench_speed measures the default environment; unset {', '.join(bad)}")
    load0 = os.getloadavg()[0]
    t_cli, t_api, t_default = cli_under_load()
    steps, diff, fill = full_order_steps()
    frf, checks = fast_frf()
    base = frf["before: SuperLU, check by direct solves"]
    frf_rows = [[k, f"{t:.2f}", f"{t / base:.2f}",
                 "-" if checks[k] is None else f"{checks[k].magnitude_error:.1e} / {checks[k].n_modes} modes"]
                for k, t in frf.items()]
    ratio_steps = steps["pardiso"] / steps["superlu"]
    body = f"""Measured as a user runs avc: the `avc` command in a default environment (no thread variables),
the API without any setting. Load average {load0:.1f} at the start, {os.getloadavg()[0]:.1f} at the end
(2 cores, shared machine). Every ratio compares two measurements of this run.

**Command line under load** (two busy processes on the two cores; median of 3 interleaved runs each):

{table(["run", "wall time (s)", "ratio"], [
    ["`avc frf thesis_plate ... -n 2000 --method fast -o F.csv` (subprocess)", f"{t_cli:.2f}", f"{t_cli / t_api:.2f}"],
    ["the same work in this process (build, plant, FRF, CSV; imports done)", f"{t_api:.2f}", "1"],
    ["the command with the libraries' default threads (`--threads default`)", f"{t_default:.1f}",
     f"{t_default / t_api:.1f}"]])}

Target: the command within 1.5x of the in-process call: **{"met" if t_cli <= 1.5 * t_api else "not met"}**
({t_cli / t_api:.2f}x; the command also pays Python's start-up and the imports).

**Full order, 10,000 closed-loop steps** of thesis_plate (HHT-alpha with alpha = 0, 20 us, the tuned PD of
`avc run`, 8 V step; best of 3 interleaved runs, the two solvers in turn):

{table(["solver", "time (s)", "factor entries", "ratio"], [
    ["SuperLU (before)", f"{steps['superlu']:.1f}", f"{fill['superlu'] / 1e6:.2f} M", "1"],
    ["MKL PARDISO, symmetric indefinite, one thread", f"{steps['pardiso']:.1f}", f"{fill['pardiso'] / 1e6:.2f} M",
     f"{ratio_steps:.2f}"]])}

Largest difference of the two records, relative to their range: sensor {diff['sensor']:.1e}, tip
{diff['tip']:.1e} (target 1e-8: **{"met" if max(diff.values()) <= 1e-8 else "not met"}**); speed target
<= 0.5x: **{"met" if ratio_steps <= 0.5 else "not met"}** ({ratio_steps:.2f}x).

**Fast FRF** (thesis_plate, 2000 points, with its self-check; best of 3 interleaved):

{table(["method", "time (s)", "ratio to before", "check: magnitude error / modes"], frf_rows)}

Target: the fast FRF with its check at <= 0.6x of before: **{"met" if frf["now: PARDISO, check by GMRES"] <= 0.6 * base else "not met"}**
({frf["now: PARDISO, check by GMRES"] / base:.2f}x; without MKL {frf["SuperLU, check by GMRES (no MKL)"] / base:.2f}x).
"""
    write_section("bench_speed", "Speed as a user runs it (issue 14)", body)
    print(body)


if __name__ == "__main__":
    main()
