"""Benchmark: avc.identify.tfest against scikit-rf VectorFitting and sdypy-EMA LSCF.

Run as ``python -m benchmarks.bench_identify``; writes its section of
``docs/benchmarks.md``.  Every case is a structural FRF with known modes:
the thesis ROM (eq. 3.4) and modal sums in the residue form of Table 13 with
mixed-sign residues, close modes and damping ratios from 0.1 % to 2 %, on
log-spaced and linear grids, with complex relative noise.  For each tool:
the largest relative error of the natural frequencies and of the damping
ratios over the modes, the Fit percent (eq. 2.76) on the data it was given,
and the best of three wall times, the tools timed in turn in each of the
three rounds (the machine is shared).  The speed figure is avc's time over
scikit-rf's in the same run.

Linear grids are the FFT-analyser grid ``f_k = k f_max / n``, k = 1..n.
LSCF (a z-domain least-squares complex-frequency estimator) builds its
normal equations with inverse FFTs over a uniform grid from 0 Hz (it pads
missing low frequencies with zeros, which ruins a band starting at 30 Hz), so
on log-grid cases it is given the linear-grid twin of the same FRF (same
noise seed); its poles are picked by ``select_closest_poles`` at the true
frequencies - the most favourable selection it can get.  BLAS runs on one
thread for every tool (``avc.threads.limited``, what the ``avc`` command uses).  avc's time is the best of three calls after a first
one (its IPOPT solver is cached by problem structure); the time of a first
call, which also builds the CasADi solver, is listed separately (best of
three with the cache cleared).  A user fitting one FRF pays the first-call
time, so the acceptance judges both ratios against scikit-rf's time.
"""

from __future__ import annotations

import io
import math
import time
import warnings
from contextlib import redirect_stderr

import numpy as np

from avc.identify import tfest
from avc.identify.metrics import fit_percent
from avc.identify.refine import clear_solver_cache
from avc.identify.synthetic import modal_tf, noisy_frd
from benchmarks._report import table, write_section


def _rom():
    import control
    from tests.conftest import load_reference
    rom = load_reference()["rom"]
    num = rom["gain"] * np.polymul(np.polymul(rom["zeros"][0], rom["zeros"][1]), rom["zeros"][2])
    den = np.array([1.0])
    for p in rom["poles"]:
        den = np.polymul(den, p)
    tf = control.tf(num, den)
    wn = [math.sqrt(p[2]) for p in rom["poles"]]
    zeta = [p[1] / (2 * math.sqrt(p[2])) for p in rom["poles"]]
    return tf, np.array(wn) / (2 * math.pi), np.array(zeta)


MODAL_CASES = {
    "3 modes": ([80.0, 500.0, 1300.0], [0.01, 0.005, 0.008], [1.0, -0.5, 0.3]),
    "close (4 %)": ([200.0, 208.0, 600.0, 1500.0], [0.003, 0.004, 0.006, 0.01],
                    [1.0, 0.8, -0.4, 0.2]),
    "6 modes": ([60.0, 150.0, 320.0, 333.0, 900.0, 1800.0],
                [0.003, 0.02, 0.005, 0.003, 0.01, 0.001], [1.0, -1.0, 0.5, -0.3, 0.2, -0.1]),
}


def cases():
    """(name, tf, f_true, zeta_true, band_hz, grid, noise) for every benchmark case."""
    tf, f, z = _rom()
    out = [("thesis ROM eq. 3.4", tf, f, z, (45.0, 2500.0), "log", 0.01)]
    for name, (f, z, r) in MODAL_CASES.items():
        for grid in ("log", "lin"):
            out.append((name, modal_tf(f, z, r), np.array(f), np.array(z), (30.0, 2500.0),
                        grid, 0.005))
    return out


def grid_hz(band, grid, n=1000):
    """Log grid over ``band``, or the FFT grid ``k f_max / n`` (k = 1..n)."""
    return np.geomspace(*band, n) if grid == "log" else band[1] * np.arange(1, n + 1) / n


def mode_errors(f_est, z_est, f_true, z_true):
    """Largest relative frequency and damping errors, each true mode to its nearest estimate."""
    f_est, z_est = np.asarray(f_est, float), np.asarray(z_est, float)
    if f_est.size == 0:
        return math.inf, math.inf
    ef, ez = 0.0, 0.0
    for f, z in zip(f_true, z_true):
        k = int(np.argmin(np.abs(np.log(np.abs(f_est) / f))))
        ef = max(ef, abs(f_est[k] / f - 1))
        ez = max(ez, abs(z_est[k] / z - 1))
    return ef, ez


def run_avc(f_hz, h, n_modes, n_zeros):
    import control
    frd = control.FrequencyResponseData(h, 2 * np.pi * f_hz)
    res = tfest(frd, 2 * n_modes, n_zeros)
    return ([m.f_hz for m in res.modes], [m.zeta for m in res.modes],
            res.fit_percent, lambda: tfest(frd, 2 * n_modes, n_zeros))


def run_skrf(f_hz, h, n_modes, grid):
    import skrf
    from skrf.vectorFitting import VectorFitting
    net = skrf.Network(frequency=skrf.Frequency.from_f(f_hz, unit="hz"), s=h.reshape(-1, 1, 1))

    def fit():
        vf = VectorFitting(net)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            vf.vector_fit(n_poles_real=0, n_poles_cmplx=n_modes, init_pole_spacing=grid,
                          fit_constant=True, fit_proportional=False)
        return vf

    vf = fit()
    p = vf.poles[vf.poles.imag > 0]
    model = vf.get_model_response(0, 0, freqs=f_hz)
    return (np.abs(p) / (2 * np.pi), -p.real / np.abs(p), float(fit_percent(h, model)[0]), fit)


def run_lscf(f_hz, h, f_true, order=30):
    from sdypy import EMA

    def fit():
        with warnings.catch_warnings(), redirect_stderr(io.StringIO()):
            warnings.simplefilter("ignore")
            m = EMA.Model(frf=h[None, :], freq=f_hz, lower=f_hz[0], upper=1.001 * f_hz[-1],
                          pol_order_high=order, frf_type="receptance")
            m.get_poles(method="lscf", show_progress=False)
            m.select_closest_poles(list(f_true))
            h_rec, _ = m.get_constants(whose_poles="own", FRF_ind="all")
        return m, h_rec[0]

    m, h_rec = fit()
    keep = np.asarray(m.freq) >= f_hz[0]                      # drop LSCF's 0 Hz padding
    fit_l = float(fit_percent(np.asarray(m.frf)[0, keep], h_rec[keep])[0])
    return np.asarray(m.nat_freq), np.asarray(m.nat_xi), fit_l, fit


def interleaved_best(fns, repeat=3):
    """Best of ``repeat`` wall times of each function, all timed in turn in every round.

    The machine is shared: timing the tools in turn, round after round, lets a
    burst of load from other work hit every tool alike.
    """
    best = [math.inf] * len(fns)
    for _ in range(repeat):
        for k, fn in enumerate(fns):
            t0 = time.perf_counter()
            fn()
            best[k] = min(best[k], time.perf_counter() - t0)
    return best


def _fmt(x):
    return "fail" if not np.isfinite(x) else f"{x:.2e}"


def main():
    rows, verdicts = [], []
    for name, tf, f_true, z_true, band, grid, noise in cases():
        f = grid_hz(band, grid)
        h = noisy_frd(tf, 2 * np.pi * f, noise, seed=7).frdata[0, 0]
        n_modes = len(f_true)
        n_zeros = 2 * n_modes - 2
        fa, za, fit_a, call_a = run_avc(f, h, n_modes, n_zeros)
        fs, zs, fit_s, call_s = run_skrf(f, h, n_modes, grid)
        f_uni = grid_hz(band, "lin")                                  # LSCF's grid
        h_uni = h if grid == "lin" else noisy_frd(tf, 2 * np.pi * f_uni, noise, seed=7).frdata[0, 0]
        fl, zl, fit_l, call_l = run_lscf(f_uni, h_uni, f_true)
        t_first, t_a, t_s, t_l = interleaved_best(
            [lambda: (clear_solver_cache(), call_a()), call_a, call_s, call_l])
        results = {"avc": (*mode_errors(fa, za, f_true, z_true), fit_a, t_a),
                   "scikit-rf VF": (*mode_errors(fs, zs, f_true, z_true), fit_s, t_s),
                   "sdypy LSCF": (*mode_errors(fl, zl, f_true, z_true), fit_l, t_l)}
        t_ref = results["scikit-rf VF"][3]
        for tool, (ef, ez, fit, t) in results.items():
            first = f"{1e3 * t_first:.0f}" if tool == "avc" else ""
            rows.append([f"{name}, {grid}, {100 * noise:g} % noise", tool, _fmt(ef), _fmt(ez),
                         f"{fit:.2f}", f"{1e3 * t:.0f}", first, f"{t / t_ref:.2f}"])
        verdicts.append(_verdict(name, grid, results, t_first / t_ref))
        print(rows[-3:], verdicts[-1], flush=True)
    body = (__doc__.split("\n\n", 1)[1].strip() + "\n\n" +
            table(["case", "tool", "max wn error", "max zeta error", "Fit %", "time (ms)",
                   "first call (ms)", "time / scikit-rf"], rows) +
            "\n\nAcceptance (issue 5): avc's errors at most the best peer's plus the larger of "
            "10 % of it and 1e-4 (in brackets: avc's error over the best peer's); avc's time at "
            "most 2x scikit-rf's, both for a first call in a process (which includes building "
            "the CasADi solver) and for a repeated call (in brackets: the ratios).\n\n" +
            table(["case", "wn ok", "zeta ok", "first call ok", "repeated call ok"], verdicts))
    write_section("bench_identify", "Transfer-function estimation (avc.identify.tfest)", body)


def _verdict(name, grid, results, first_ratio):
    peers = [v for k, v in results.items() if k != "avc"]
    ok = []
    for i in (0, 1):
        best = min(p[i] for p in peers)
        ok.append(f"{'yes' if results['avc'][i] <= best + max(0.1 * best, 1e-4) else 'NO'} "
                  f"({results['avc'][i] / best:.2f}x)")
    ratio = results["avc"][3] / results["scikit-rf VF"][3]
    for r in (first_ratio, ratio):
        ok.append(f"{'yes' if r <= 2 else 'NO'} ({r:.2f}x)")
    return [f"{name}, {grid}", *ok]


if __name__ == "__main__":
    from avc.threads import limited
    with limited():
        main()
