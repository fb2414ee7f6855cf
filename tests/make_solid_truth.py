"""Generate the independent-truth cases of the gap diagnosis (run by hand; writes tests/data/solid_truth/).

Each case is the piezoelectric 3D solid of ``tests/solid_truth.py`` with zero, one or two effects whose
values are drawn by a seeded generator from the documented ranges (:data:`solid_truth.RANGES`, uniform
or log-uniform), not chosen for the diagnosis.  Two sets are drawn with different seeds: the
*development* set, which the diagnosis was developed against, and the *held-out* set, scored once at
the end (docs/gap-blind.md).  Every case is solved at refinement level :data:`LEVEL` and its
frequencies corrected, mode by mode, by the nominal plate's extrapolated discretisation error
(levels 1, 1.5, 2 and 2.5, Richardson); a few cases are re-solved at level 2 to measure what that
correction leaves (``accuracy`` in the output).

Usage (about four hours on one core; run it with ``nice -n 10``)::

    python tests/make_solid_truth.py --all          # convergence, both sets, the accuracy check
    python tests/make_solid_truth.py --convergence  # only the nominal convergence study
    python tests/make_solid_truth.py --set dev      # one set (needs the convergence study)

Stored: ``cases.json`` (every case: hidden effects and values, per electrical condition the
frequencies, kinds and u_z at the measurement points; the convergence study; the accuracy check) and
``frf/<case>.csv`` (actuator -> sensor FRF as wired, 45-2000 Hz, for the cases listed in ``frf``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import solid_truth as st  # noqa: E402
from solid_reference import richardson  # noqa: E402

OUT = HERE / "data" / "solid_truth"
LEVEL = 1.5
LEVELS = (1.0, 1.5, 2.0, 2.5)
CHECK_LEVEL = 2.0
#: the two sets: seed, single-effect draws per effect, two-effect cases
SETS = {"dev": (2027, 2, 7), "holdout": (9431, 1, 6)}
#: cases re-solved at CHECK_LEVEL to measure the accuracy of the corrected truth (one per kind of
#: singular feature: strips, soft zone, bond layer, tip body)
CHECK = ("partial_clamp", "soft_root", "bond_layer", "tip_mass")
LABELLED = 8                          # modes of each condition kept, labelled by kind


def draw(effect: str, rng) -> dict:
    out = {}
    for name, spec in st.RANGES[effect].items():
        lo, hi = spec[:2]
        u = rng.uniform()
        out[name] = float(lo * (hi / lo) ** u if len(spec) > 2 and spec[2] == "log" else lo + u * (hi - lo))
    return out


def plan(set_name: str) -> list[dict]:
    """The cases of a set: single effects (``per`` draws of each), then pairs of distinct effects."""
    seed, per, n_pairs = SETS[set_name]
    rng = np.random.default_rng(seed)
    names = list(st.RANGES)
    cases = []
    for k in range(per):
        for name in names:
            cases.append({"kind": "single", "effects": {name: draw(name, rng)}})
    pairs = [(a, b) for i, a in enumerate(names) for b in names[i + 1:]]
    for j in rng.permutation(len(pairs))[:n_pairs]:
        a, b = pairs[j]
        cases.append({"kind": "pair", "effects": {a: draw(a, rng), b: draw(b, rng)}})
    for i, c in enumerate(cases):
        c["name"] = f"{set_name}{i:02d}"
        c["set"] = set_name
    return cases


def labelled(entry: dict) -> dict:
    """{label: index} of the first LABELLED modes of one condition."""
    count: dict = {}
    out = {}
    for i, k in enumerate(entry["kinds"][:LABELLED]):
        count[k] = count.get(k, 0) + 1
        out[f"{k} {count[k]}"] = i
    return out


def convergence(log=print) -> dict:
    """Nominal plate at every level of :data:`LEVELS`; Richardson limit of each labelled mode from the
    three finest levels, its error estimate the correction plus the change of the limit one level coarser."""
    runs = []
    for level in LEVELS:
        log(f"nominal, level {level}")
        r = st.solve_case({}, st.Resolution(level), shapes=False, with_frf=False, log=log)
        runs.append({"level": level, "unknowns": r["unknowns"], "total_s": r["total_s"],
                     "conditions": {c: {"f_hz": v["f_hz"], "kinds": v["kinds"]} for c, v in r["conditions"].items()}})
    limits = {}
    h = 1.0 / np.array(LEVELS)
    for cond in st.CONDITIONS:
        labels = labelled(runs[-1]["conditions"][cond])
        out = {}
        for lab in labels:
            f = []
            for r in runs:
                idx = labelled(r["conditions"][cond])
                f.append(r["conditions"][cond]["f_hz"][idx[lab]] if lab in idx else np.nan)
            f = np.array(f)
            if np.any(np.isnan(f)):
                continue
            fine, coarse = richardson(h[-3:], f[-3:]), richardson(h[-4:-1], f[-4:-1])
            err = fine["correction"] + abs(fine["limit"] - coarse["limit"])
            at = LEVELS.index(LEVEL)
            out[lab] = {"limit": fine["limit"], "error": err, "rate": fine["rate"], "by_level": f.tolist(),
                        "factor": fine["limit"] / f[at]}
        limits[cond] = out
    return {"levels": list(LEVELS), "runs": runs, "limits": limits}


def solve(case: dict, level: float, factors: dict | None, log=print, frf=False) -> dict:
    t = time.perf_counter()
    r = st.solve_case(case["effects"], st.Resolution(level), with_frf=frf, log=log)
    out = dict(case, level=level, unknowns=r["unknowns"], solve_s=round(time.perf_counter() - t, 1), conditions={})
    for cond, v in r["conditions"].items():
        labels = labelled(v)
        f_raw = np.array(v["f_hz"])
        f = f_raw.copy()
        if factors is not None:
            for lab, i in labels.items():
                f[i] *= factors[cond].get(lab, {}).get("factor", 1.0)
        out["conditions"][cond] = {"f_hz": _round(f), "f_raw_hz": _round(f_raw), "kinds": v["kinds"],
                                   "uz": [_round(row) for row in v["uz"]]}
        if "frf" in v:
            out["conditions"][cond]["frf"] = v["frf"]
    return out


def _round(a, digits=8):
    return [float(f"{x:.{digits}g}") for x in np.ravel(a)]


def write_frf(case):
    fr = case["conditions"]["as_wired"].pop("frf", None)
    if fr is None:
        return
    (OUT / "frf").mkdir(parents=True, exist_ok=True)
    lines = ["# actuator -> sensor voltage FRF (V/V), as wired, of the solid-truth case " + case["name"],
             "freq_hz,re,im"]
    lines += [f"{f:.10g},{a:.8g},{b:.8g}" for f, a, b in zip(fr["freq_hz"], fr["re"], fr["im"])]
    (OUT / "frf" / f"{case['name']}.csv").write_text("\n".join(lines) + "\n")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--all", action="store_true")
    ap.add_argument("--convergence", action="store_true")
    ap.add_argument("--set", choices=tuple(SETS))
    ap.add_argument("--check", action="store_true", help="re-solve the CHECK cases at CHECK_LEVEL")
    args = ap.parse_args(argv)
    OUT.mkdir(parents=True, exist_ok=True)
    path = OUT / "cases.json"
    data = json.loads(path.read_text()) if path.exists() else {"cases": []}
    data["note"] = ("independent truth: tests/solid_truth.py (piezoelectric 3D solid), generated by "
                    "tests/make_solid_truth.py; frequencies corrected by the nominal's discretisation error")
    data["ranges"] = {k: {p: list(v) for p, v in d.items()} for k, d in st.RANGES.items()}
    data["shape_points_mm"] = st.SHAPE_POINTS_MM
    data["level"] = LEVEL

    def save():
        path.write_text(json.dumps(data, indent=1) + "\n")

    if args.all or args.convergence:
        data["convergence"] = convergence()
        save()
    factors = data["convergence"]["limits"]
    sets = tuple(SETS) if args.all else ((args.set,) if args.set else ())
    for s in sets:
        cases = [{"name": f"{s}_nominal", "set": s, "kind": "nominal", "effects": {}}] + plan(s)
        done = {c["name"] for c in data["cases"]}
        frf_types = set()
        for case in cases:
            if case["name"] in done:
                continue
            kinds = tuple(case["effects"])
            frf = s == "dev" and (case["kind"] == "nominal" or (case["kind"] == "single" and kinds not in frf_types))
            frf_types.add(kinds)
            print(f"{case['name']}: {case['effects']}", flush=True)
            out = solve(case, LEVEL, factors, frf=frf)
            write_frf(out)
            data["cases"].append(out)
            save()
    if args.all or args.check:
        check = data.setdefault("accuracy", [])
        have = {c["name"] for c in check}
        for name in CHECK:
            case = next(c for c in data["cases"] if c["kind"] == "single" and name in c["effects"])
            if case["name"] in have:
                continue
            print(f"accuracy check {case['name']} at level {CHECK_LEVEL}", flush=True)
            fine = solve({k: case[k] for k in ("name", "set", "kind", "effects")}, CHECK_LEVEL, None)
            row = {"name": case["name"], "effects": case["effects"], "rel_diff": {}}
            for cond in st.CONDITIONS:
                lab_c, lab_f = labelled(case["conditions"][cond]), labelled(fine["conditions"][cond])
                for lab in lab_c:
                    if lab in lab_f and lab in factors[cond]:
                        c2 = factors[cond][lab]["limit"] / factors[cond][lab]["by_level"][LEVELS.index(CHECK_LEVEL)]
                        f2 = fine["conditions"][cond]["f_hz"][lab_f[lab]] * c2
                        row["rel_diff"][f"{cond} {lab}"] = case["conditions"][cond]["f_hz"][lab_c[lab]] / f2 - 1
            check.append(row)
            save()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
