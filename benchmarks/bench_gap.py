"""One prototype against every candidate (issue 9), on dask with 1 and 2 workers.

Prototype 1 of the thesis (Table 8 frequencies, Table 9 half-power damping), bending modes 1-2 fitted and
mode 3 held out, every candidate of :data:`avc.gap.effects.REGISTRY` (the damping model included)
fitted by :func:`avc.gap.sweep.rank_parallel` directly on the FEM (no surrogate) of a 1215-DOF mesh of
``thesis_plate`` (four B4 elements, two L9 per layer); one sweep item per candidate.  The mesh's accuracy
against the 5733-DOF ``thesis_plate`` is measured in the same run: nominal frequencies and the
relative change of each candidate at 3/4 of its box (unit value 0.75 of every parameter).  The baseline is the 1-worker run; the speed-up is
its time over the 2-worker time; each is the best of two interleaved runs.

The section ends with the independent-truth suite of issue 15 (tests/data/solid_truth): its time on the
cached surrogates against one case diagnosed on the FEM, its scores per set and every case
(``python -m benchmarks.bench_gap --solid`` prints those tables alone, for docs/gap-blind.md).
"""

from __future__ import annotations

import os
import time
import tomllib
from pathlib import Path

import numpy as np

from avc.gap.attribution import Measured
from avc.gap.blind import THESIS_DIAGNOSIS
from avc.gap.effects import REGISTRY
from avc.gap.predict import Predictor
from avc.gap.sweep import rank_parallel
from avc.parallel import sweep
from avc.threads import limited
from benchmarks._report import table, write_section

ROOT = Path(__file__).resolve().parent.parent
PLATE = ROOT / "models" / "thesis_plate.toml"
MODES = [("bending", 3)]
REPEAT = 2


def prototype(reference, i=0) -> Measured:
    f = np.array(reference["prototypes"]["measured_hz"][i])
    zeta = np.array([z for _f, z in reference["damping"]["harmonic"][f"prot{i + 1}"]]) * 1e-3
    return Measured(f, zeta)


def accuracy(coarse, fine) -> list:
    """Rows: nominal frequencies, then each structural candidate's relative change at 3/4 of its box."""
    rows = [["nominal (Hz)", *(f"{a:.1f} / {b:.1f}" for a, b in zip(coarse.predict([]).f_hz, fine.predict([]).f_hz))]]
    for name, e in REGISTRY.items():
        if e.kind != "structure":
            continue
        v = {p.name: p.from_unit(0.75) for p in e.params}
        dc = coarse.predict([(e, v)]).f_hz / coarse.predict([]).f_hz - 1
        df = fine.predict([(e, v)]).f_hz / fine.predict([]).f_hz - 1
        rows.append([f"{name} at 3/4 of its box: change (%)", *(f"{a * 100:+.2f} / {b * 100:+.2f}" for a, b in zip(dc, df))])
    return rows


def burn(seconds):
    """CPU-bound reference task: spin for ``seconds`` of process time."""
    t0, x = time.process_time(), 0
    while time.process_time() - t0 < seconds:
        x += 1
    return x


def reference_scaling() -> tuple[float, float]:
    """Wall times of four 3-s CPU-bound items with 1 and 2 workers: the parallelism the machine offers now."""
    times = []
    for workers in (1, 2):
        t0 = time.perf_counter()
        sweep(burn, [3.0] * 4, n_workers=workers, progress=False)
        times.append(time.perf_counter() - t0)
    return tuple(times)


def solid_runs():
    """The independent-truth suite (issue 15) on the cached surrogates: ``(fem, form, surrogate, runs, t_load)``
    with one :class:`~avc.gap.sweep.BlindRun` per set (dev, holdout) and the wall time of each in ``runs[set][1]``."""
    import json

    from avc.gap import blind, modelform
    from avc.gap import surrogate as surrogates
    from avc.gap.sweep import run_cases
    data_dir = ROOT / "tests" / "data" / "solid_truth"
    data = json.loads((data_dir / "cases.json").read_text())
    cond = blind.SOLID_CONDITION
    fem = Predictor(PLATE, modes=blind.SOLID_MODES, electrodes=cond)
    t0 = time.perf_counter()
    form = modelform.cached(fem, data_dir / f"model_form_{cond}.json")
    sur = surrogates.cached(fem, list(blind.SOLID_EFFECTS), data_dir / f"surrogates_{cond}.npz")
    t_load = time.perf_counter() - t0
    runs = {}
    for s in ("dev", "holdout"):
        t0 = time.perf_counter()
        runs[s] = (run_cases(sur, blind.solid_cases(data, sets=[s]), blind.solid_splits(),
                             [(n,) for n in blind.SOLID_EFFECTS], form.sigma, n_workers=0, progress=False),
                   time.perf_counter() - t0)
    return fem, form, sur, runs, t_load


def _truth(hidden: dict) -> str:
    units = {"offset": (1e3, "mm"), "length": (1e3, "mm"), "half_width": (1e3, "mm"), "mass": (1e3, "g"),
             "E": (1e-9, "GPa"), "scale": (1.0, "")}
    parts = []
    for e, values in hidden.items():
        def fmt(p, v):
            k, u = units.get(p, (1e6, "um") if v < 3e-4 else (1e3, "mm"))
            return f"{p} {v * k:.4g}" + (f" {u}" if u else "")
        vals = ", ".join(fmt(p, v) for p, v in values.items())
        parts.append(f"{e} ({vals})")
    return "; ".join(parts) or "none"


def solid_tables(runs) -> str:
    """Markdown: the scores per set and together, then one row per case (docs/gap-blind.md)."""
    def rows_of(sets):
        return [x for s in sets for x in zip(runs[s][0].cases, runs[s][0].diagnoses, runs[s][0].scores)]

    def frac(rows, kind, key="hit"):
        s = [sc for c, _d, sc in rows if c.kind == kind]
        return f"{sum(bool(x.get(key, x['hit'])) for x in s)} / {len(s)}" if s else "-"

    out = ["| set | single: first | (own-named candidate first) | (in the first group) | median held-out shrink "
           "| pairs: both in top 3 | (own-named) | (in the first three groups) | nominal + noise: nothing claimed "
           "| wrong claims |", "|" + "---|" * 10]
    for label, sets in (("development", ["dev"]), ("held out", ["holdout"]), ("together", ["dev", "holdout"])):
        rows = rows_of(sets)
        shrink = np.median([sc["shrink"] for c, _d, sc in rows if c.kind == "single"])
        quiet = [sc for c, _d, sc in rows if c.kind in ("nominal", "noise")]
        wrong = sum(sc["claim"] == "wrong" for _c, _d, sc in rows)
        out.append(f"| {label} | {frac(rows, 'single')} | {frac(rows, 'single', 'exact')} | "
                   f"{frac(rows, 'single', 'first_or_confounded')} | {shrink:.2f} | {frac(rows, 'pair')} | "
                   f"{frac(rows, 'pair', 'exact')} | {frac(rows, 'pair', 'top3_groups')} | "
                   f"{sum(x['hit'] for x in quiet)} / {len(quiet)} | {wrong} |")
    out += ["", "| case | kind | hidden (truth) | visibility | diagnosis: first three | claimed | hit | shrink |",
            "|" + "---|" * 8]
    for c, d, sc in rows_of(["dev", "holdout"]):
        shrink = "-" if sc["shrink"] is None or c.kind == "pair" else f"{sc['shrink']:.2f}"
        hit = "**no**" if not sc["hit"] else ("yes" if sc.get("exact", True) else "yes (the other clamp)")
        out.append(f"| {c.name} | {c.kind} | {_truth(c.hidden)} | {c.visibility:.1f} | {', '.join(d.ranking[:3])} | "
                   f"{', '.join(d.claimed) or 'nothing'} ({sc['claim']}) | {hit} | {shrink} |")
    return "\n".join(out)


def solid_suite() -> str:
    """The independent-truth suite (issue 15): its diagnoses on cached surrogates against one case on the FEM."""
    from avc.gap import blind
    fem, form, sur, runs, t_load = solid_runs()
    cases = runs["dev"][0].cases + runs["holdout"][0].cases
    t_suite = runs["dev"][1] + runs["holdout"][1]
    one = next(c for c in cases if c.kind == "single")
    fit, hold = blind.solid_splits()["single"]
    names = [(n,) for n in blind.SOLID_EFFECTS]
    t0 = time.perf_counter()
    fem_diag = blind.diagnose(fem, one.measured, fit, hold, names)
    t_fem = time.perf_counter() - t0
    sur_diag = runs["dev"][0].diagnoses[runs["dev"][0].cases.index(one)]
    per_case = t_suite / len(cases)
    return ("Independent-truth suite (tests/data/solid_truth, both sets): "
            f"{len(cases)} cases diagnosed on the cached surrogates of `thesis_plate` in {t_suite:.1f} s "
            f"({per_case:.2f} s per case; cache load {t_load:.1f} s). Baseline in the same run: case "
            f"{one.name} diagnosed on the FEM itself in {t_fem:.1f} s ({fem.evaluations} FEM solves): the "
            f"surrogates are {t_fem / per_case:.0f} x faster per case; same first candidate on both: "
            f"{'yes' if fem_diag.ranking[0] == sur_diag.ranking[0] else 'NO'} ({fem_diag.ranking[0]}).\n\n"
            + solid_tables(runs))


def main():
    load0 = os.getloadavg()[0]
    reference = tomllib.loads((ROOT / "tests" / "data" / "thesis_reference.toml").read_text())
    meas = prototype(reference)
    coarse = Predictor(PLATE, THESIS_DIAGNOSIS, modes=MODES)
    runs = {}
    for _repeat in range(REPEAT):          # interleaved, best of REPEAT: the machine is shared
        for workers in (1, 2):
            t0 = time.perf_counter()
            base, ranked = rank_parallel(Predictor(PLATE, THESIS_DIAGNOSIS, modes=MODES), meas, fit_idx=[0, 1],
                                         hold_idx=[2], n_workers=workers, progress=True)
            t = time.perf_counter() - t0
            print(f"{workers} worker(s): {t:.1f} s")
            if workers not in runs or t < runs[workers][0]:
                runs[workers] = (t, base, ranked)
    t1, base, ranked = runs[1]
    t2 = runs[2][0]
    r1, r2 = reference_scaling()
    load1 = os.getloadavg()[0]
    same = [r.candidate for r in ranked] == [r.candidate for r in runs[2][2]]
    fine = Predictor(PLATE, (), modes=MODES)
    rows = [[", ".join(r.candidate), f"{r.bic:.1f}", "yes" if r.significant else "no",
             f"{r.f_error_fit * 100:.2f}", f"{r.f_error_hold * 100:.2f}",
             "; ".join(f"{p} = {v:.3g}" for e in r.values.values() for p, v in e.items())] for r in ranked]
    body = (
        f"Prototype 1 (Table 8: {', '.join(f'{f:g}' for f in meas.f_hz)} Hz; Table 9 damping), bending 1-2 "
        f"fitted, bending 3 held out; {len(ranked)} candidates fitted on the FEM of the 1215-DOF mesh, one dask "
        "sweep item each.\n\n"
        + f"Wall times: best of {REPEAT} interleaved runs (cluster start included).\n\n"
        + table(["dask workers", "wall time (s)", "speed-up vs 1 worker"],
                [["1 (baseline)", f"{t1:.1f}", "1.00"], ["2", f"{t2:.1f}", f"{t1 / t2:.2f}"]])
        + f"\n\nReference in the same run: four 3-s CPU-bound items take {r1:.1f} s on 1 worker and {r2:.1f} s "
        f"on 2 (speed-up {r1 / r2:.2f}, cluster start included); load average {load0:.1f} at the start, "
        f"{load1:.1f} at the end (the 2-core machine is shared with other jobs)."
        + f"\n\nSame ranking with 1 and 2 workers: {'yes' if same else 'NO'}. Nominal: BIC {base.bic:.1f}, "
        f"fit error {base.f_error_fit * 100:.2f} %, held-out (bending 3) error {base.f_error_hold * 100:.2f} %.\n\n"
        + table(["candidate", "BIC", "significant", "fit error (%)", "held-out error (%)", "fitted values"], rows)
        + "\n\nAccuracy of the 1215-DOF mesh against the 5733-DOF `thesis_plate` (coarse / fine, bending 1-3):\n\n"
        + table(["quantity", "bending 1", "bending 2", "bending 3"], accuracy(coarse, fine))
        + "\n\n" + solid_suite())
    write_section("bench_gap", "Gap diagnosis: one prototype against every candidate", body)
    print(body)


if __name__ == "__main__":
    import sys
    with limited():             # avc's thread count (one by default) in this process; dask workers wear it too
        if sys.argv[1:] == ["--solid"]:          # only the independent-truth suite's tables, printed
            print(solid_tables(solid_runs()[3]))
        else:
            main()
