"""``avc tolerance``: Monte Carlo over the prototypes' manufacturing tolerance (Tables 5 and 8)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from avc.commands import natural, within, workers
from avc.errors import InvalidRequestError


def register(subparsers, common):
    p = subparsers.add_parser(
        "tolerance", parents=[common], help="spread of the first three bending frequencies over Table 5's tolerances",
        description="Samples the measured dimensions of the three prototypes (Table 5: substrate and patch "
                    "thickness, clamp-to-patch distance; normal laws with their mean and sample std) alone and "
                    "with a clamp stiffness range (log-uniform), predicts the first three bending frequencies "
                    "through dask, and compares their spread with Table 8. Writes DIR/results.json, "
                    "DIR/tolerance.md, DIR/samples.csv and DIR/tolerance.png.")
    p.add_argument("model", metavar="MODEL", help="model file (TOML), e.g. models/thesis_plate.toml")
    p.add_argument("--samples", type=int, default=200, metavar="N", help="samples per scenario (default 200)")
    p.add_argument("--seed", type=natural, default=0, metavar="S", help="random seed (default 0)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--clamp-range", default="8.1e12,3.2e13", metavar="LO,HI",
                   help="clamp stiffness range in N/m^3 (default: the values fitted on prototypes 1 and 3)")
    p.add_argument("--spread-scale", type=within(1e-6, 100.0, "a factor"), default=1.0, metavar="K",
                   help="factor on the dimensions' standard deviations (default 1)")
    p.add_argument("--bond", action="store_true",
                   help="also sample the epoxy thickness (Table 5 D) as a 3 GPa bond layer under each patch")
    p.add_argument("--scenarios", choices=("both", "dimensions", "clamp"), default="both",
                   help="dimensions alone, with the clamp range, or both (default)")
    p.add_argument("--mesh", choices=("coarse", "model"), default="coarse",
                   help="solve the samples on a coarse mesh corrected at the centre (default) or on the model's")
    p.add_argument("--check", type=natural, default=2, metavar="K",
                   help="samples per scenario also solved on the model's mesh to measure the coarse error (default 2)")
    p.add_argument("--workers", type=workers, default=None, metavar="N",
                   help="local dask workers (default: one per core; 0 = in this process)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="dask scheduler address (tcp://host:8786)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=run_tolerance)


def _clamp_range(text):
    import math
    try:
        lo, hi = (float(v) for v in text.split(","))
    except ValueError:
        raise InvalidRequestError(f"expected LO,HI (two numbers in N/m^3), got {text!r}", key="--clamp-range") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi <= 1e20):
        raise InvalidRequestError(f"expected 0 < LO <= HI <= 1e20 N/m^3, got {text!r}", key="--clamp-range")
    return lo, hi


def _check_args(args):
    from avc.io import limits
    if args.samples < 2:
        raise InvalidRequestError(f"expected N >= 2, got {args.samples}", key="--samples")
    limits.check("samples", args.samples, "the Monte Carlo run", key="--samples")
    if args.check > args.samples:
        raise InvalidRequestError(f"expected --check <= --samples ({args.samples}), got {args.check}",
                                  key="--check")


def run_tolerance(args) -> int:
    from avc.cli import split_overrides
    from avc.gap.tolerance import SCENARIOS, Tolerances, monte_carlo, summary, with_bond
    from avc.io.files import Outputs
    from avc.io.model import load_model
    _check_args(args)
    tol = Tolerances(clamp_range=_clamp_range(args.clamp_range), spread_scale=args.spread_scale)
    tol = with_bond(tol) if args.bond else tol
    scenarios = {"both": SCENARIOS, "dimensions": SCENARIOS[:1], "clamp": SCENARIOS[1:]}[args.scenarios]
    with Outputs(inputs=[args.model]) as outputs:
        folder = outputs.folder(args.out, "tolerance")
        load_model(args.model, split_overrides(args.overrides))    # a bad model fails before the samples
        result = monte_carlo(args.model, args.samples, args.seed, split_overrides(args.overrides), tol,
                             scenarios, coarse=args.mesh == "coarse", check=args.check, n_workers=args.workers,
                             scheduler=args.scheduler)
        out = summary(result, tol, args.seed)
        out.update(model=str(args.model), overrides=args.overrides, mesh=args.mesh)
        _write(folder.staging, result, out)
    if args.json:
        json.dump(out, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        print(table_markdown(out))
    return 0


def _write(folder: Path, result, out):
    from avc.io.files import atomic_write
    from avc.plots.tolerance import plot_tolerance
    atomic_write(folder / "samples.csv", samples_csv(result))
    plot_tolerance(result.scenarios, folder / "tolerance.png")
    atomic_write(folder / "tolerance.md", table_markdown(out) + "\n")
    atomic_write(folder / "results.json", json.dumps(out, indent=2) + "\n")


def samples_csv(result) -> str:
    """One line per sample: scenario, the sampled values (SI) and f1, f2, f3 (Hz)."""
    scenarios = result.scenarios.values()
    keys = sorted({(e, p) for sc in scenarios for s in sc.samples for e, v in s.items() for p in v})
    lines = ["scenario," + ",".join(f"{e}.{p}" for e, p in keys) + ",f1_hz,f2_hz,f3_hz"]
    for sc in scenarios:
        for s, f in zip(sc.samples, sc.f_hz):
            vals = [f"{s[e][p]:.6g}" if e in s else "" for e, p in keys]
            lines.append(",".join([sc.name, *vals, *(f"{x:.6g}" for x in f)]))
    return "\n".join(lines) + "\n"


def table_markdown(out: dict) -> str:
    """The spread of each scenario beside Table 8 (value, and its percentile among the samples)."""
    head = ["scenario", "mode", "mean (Hz)", "std (Hz)", "5-95 % (Hz)", "mesh check"]
    rows = []
    labels = None
    for name, sc in out["scenarios"].items():
        s, t8 = sc["stats_hz"], sc["table8"]
        labels = list(t8["rows"])
        check = sc["mesh_check_max_rel_error"]
        for j, mode in enumerate(out["modes"]):
            cells = [name, mode, f"{s['mean'][j]:.1f}", f"{s['std'][j]:.2f}", f"{s['p5'][j]:.1f}-{s['p95'][j]:.1f}",
                     "-" if check is None else f"{check[j] * 100:.2f} %"]
            for label in labels:
                r = t8["rows"][label]
                mark = "in" if r["inside_5_95"][j] else "out"
                cells.append(f"{r['f_hz'][j]:g} ({mark}, {r['percentile'][j]:.0f} %)")
            cells.append(f"{t8['prototype_scatter']['std'][j]:.1f}")
            rows.append(cells)
    head += [f"{label} (Hz)" for label in labels] + ["prototypes' std (Hz)"]
    note = "Each prototype from its own Table 5 dimensions (and its own fitted clamp), on the model's mesh:"
    lines = _md(head, rows) + ["", note, ""]
    rows = []
    for name, sc in out["scenarios"].items():
        for label, f in sc["prototypes_as_measured_hz"].items():
            meas = sc["table8"]["rows"][label]["f_hz"]
            rows.append([name, label, ", ".join(f"{x:.1f}" for x in f), ", ".join(f"{x:g}" for x in meas),
                         ", ".join(f"{(x / m - 1) * 100:+.1f}" for x, m in zip(f, meas))])
    return "\n".join(lines + _md(["scenario", "prototype", "predicted f1, f2, f3 (Hz)", "Table 8 (Hz)",
                                   "difference (%)"], rows))


def _md(head, rows) -> list:
    return ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)] + ["| " + " | ".join(r) + " |" for r in rows]
