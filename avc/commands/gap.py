"""``avc diagnose``: where a model departs from measured prototypes, which effect, how far the gap shrinks."""

from __future__ import annotations

import json
import sys


def _holdout(text):
    from avc.errors import InvalidRequestError
    if not text:
        return []
    try:
        return [int(x) for x in str(text).split(",")]
    except ValueError:
        raise InvalidRequestError(f"expected mode numbers like 3 or 2,3, got {text!r}", key="--holdout") from None


def run_diagnose(args) -> int:
    from avc.cli import split_overrides
    from avc.errors import one_line
    from avc.gap.diagnose import diagnose_all
    from avc.gap.manifest import load_manifest
    from avc.gap.report import write_report
    from avc.io.files import Outputs
    from avc.io.model import load_model
    inputs = [args.model, args.measured] + ([args.calibration] if args.calibration else [])
    with Outputs(inputs=inputs) as outputs:
        folder = outputs.folder(args.out, "diagnose")          # checked before any work
        manifest = load_manifest(args.measured, allow_outside=args.allow_outside)
        load_model(args.model, split_overrides(args.overrides))      # a bad model or --set fails before any work
        names = [args.prototype] if args.prototype else None
        if names:
            manifest.prototype(args.prototype)
        candidates = args.candidates.split(",") if args.candidates else None
        calibration = load_manifest(args.calibration, allow_outside=args.allow_outside) if args.calibration else None
        tables = args.table.split(",") if args.table and "," in args.table else args.table
        holdout = _holdout(args.holdout)
        progress = (lambda msg: print(f"avc diagnose: {one_line(msg)}", file=sys.stderr, flush=True))
        diagnoses = diagnose_all(args.model, manifest, holdout, names,
                                 overrides=split_overrides(args.overrides), modal_table=tables,
                                 use_zeta=not args.no_zeta, surrogate=args.surrogate, max_effects=args.max_effects,
                                 candidates=candidates, progress=progress, model_form=not args.no_model_form,
                                 calibration=calibration)
        data = write_report(diagnoses, folder.staging, plots=not args.no_plots)
    if args.json:
        json.dump(data, sys.stdout)
        sys.stdout.write("\n")
        return 0
    for d in data["prototypes"]:
        parts = [d["prototype"]]
        if d["modal"]:
            m = d["modal"]["measures"]
            which = "selected" if d["modal"]["claimed"] else "nominal"
            parts.append(f"modes: {d['modal']['summary']}; held-out f error "
                         f"{_pct(m['nominal']['f_error_pct_hold'])} -> {_pct(m[which]['f_error_pct_hold'])}")
        if d["frf"]:
            f = d["frf"]
            parts.append(f"FRF: {f['nominal']['signature']['primary']} signature; gap "
                         f"{f['curve'][0]['lsd_fit']:.3f} -> {f['curve'][-1]['lsd_fit']:.3f} "
                         f"({' + '.join(f['curve'][-1]['effects']) or 'nominal'})")
        print(one_line("; ".join(parts)))
    print(f"report: {one_line(folder.path)}/report.md")
    return 0


def _pct(x):
    return "-" if x is None else f"{x:.2f} %"


def register(sub, common):
    p = sub.add_parser("diagnose", parents=[common], help="sim-to-real gap: localise, attribute, measure",
                       description="Compare a model with measured prototypes (a TOML manifest of modal tables and "
                                   "FRFs): where the model departs, which candidate effect explains it (ranked by "
                                   "BIC, checked on held-out modes), and how far the gap shrinks. --set changes "
                                   "the model (e.g. a coarser mesh).")
    p.add_argument("model", metavar="MODEL", help="model file (TOML)")
    p.add_argument("--measured", required=True, metavar="MANIFEST", help="manifest of the measured data (TOML)")
    p.add_argument("--holdout", metavar="MODES", help="1-based modes held out of every fit, e.g. 3 or 2,3")
    p.add_argument("--prototype", metavar="NAME", help="diagnose this prototype only (default: all)")
    p.add_argument("--table", metavar="NAME[,NAME]", help="modal table(s) to use, stacked when several "
                   "(default: each prototype's first)")
    p.add_argument("--candidates", metavar="A,B", help="structural/damping candidates to consider (default: all)")
    p.add_argument("--max-effects", type=int, default=3, help="largest combination in forward selection")
    p.add_argument("--no-zeta", action="store_true", help="fit frequencies only, not damping ratios")
    p.add_argument("--surrogate", action="store_true",
                   help="rank on Chebyshev surrogates of the FEM (faster; selected effects re-fitted on the FEM)")
    p.add_argument("--calibration", metavar="MANIFEST", help="independent nominal of the structure (a manifest "
                   "whose first prototype holds its modal tables): raises the model-form error where the model "
                   "misses it")
    p.add_argument("--no-model-form", action="store_true",
                   help="residuals with the measurement uncertainty only (no model-form error)")
    p.add_argument("--allow-outside", action="store_true",
                   help="let the manifests name data files outside their own folder (by default a data path "
                        "must be relative and stay in the manifest's folder or below it)")
    p.add_argument("--no-plots", action="store_true", help="write the Markdown and JSON only")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="folder for report.md, report.json and plots (replaced whole, and only if avc diagnose "
                        "wrote it: it is written aside and moved into place when complete)")
    p.add_argument("--json", action="store_true", help="print the JSON report")
    p.set_defaults(func=run_diagnose)
