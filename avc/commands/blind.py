"""``avc blind``: a seeded blind suite of the gap diagnosis, scored; report.md and results.json."""

from __future__ import annotations

import json
import sys

from avc.errors import InvalidRequestError, NumericalError, UserError
from avc.parallel import SweepError

DEFAULT_MODEL = "models/thesis_plate.toml"


def register(subparsers, common):
    p = subparsers.add_parser(
        "blind", parents=[common], help="blind checks of the gap diagnosis (hidden effects, scored)",
        description="Hide one or two candidate effects (or none) in a finer mesh of the model, take its modal "
                    "table with noise, diagnose it on surrogates of a coarser mesh without telling it, and score "
                    "the diagnosis: hidden effect first (one effect), both among the first three (two effects), "
                    "nothing claimed (noise only). Mesh presets are the thesis plate's (avc.gap.blind); "
                    "--set KEY=VALUE changes the model for both meshes. The suite on an independent truth (a "
                    "3D solid) is a test and benchmark of the repository, not a command (docs/gap-blind.md).")
    p.add_argument("model", metavar="MODEL", nargs="?", default=None,
                   help=f"model file (default: {DEFAULT_MODEL})")
    p.add_argument("--model", dest="model_option", metavar="MODEL", help="deprecated: give MODEL as the first "
                   "argument")
    p.add_argument("--cases", type=int, required=True, help="number of cases (about 60 %% single-effect, 35 %% "
                   "two-effect, one noise-only)")
    p.add_argument("--seed", type=int, required=True, help="seed of the suite (each case: [seed, index])")
    p.add_argument("--noise", type=float, default=0.002, help="relative noise of the synthetic frequencies")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder: report.md, results.json (replaced "
                   "whole, and only if avc blind wrote it)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="dask scheduler (default: a local cluster)")
    p.add_argument("--workers", type=int, help="local dask workers (0: in this process)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=run_blind_command)


def split_cases(n: int) -> tuple[int, int, int]:
    """(single, pair, noise) counts for ``n`` cases."""
    noise = 1 if n >= 2 else 0
    pair = round(0.35 * n) if n >= 3 else 0
    return n - pair - noise, pair, noise


def _model(args) -> str:
    """MODEL (positional) or the deprecated ``--model``, not both; the default plate otherwise."""
    if args.model is not None and args.model_option is not None:
        raise InvalidRequestError("give the model once: as the first argument (--model is deprecated)",
                                  key="--model")
    return args.model or args.model_option or DEFAULT_MODEL


def _check(args):
    if args.cases < 1 or args.cases > 1000:
        raise InvalidRequestError(f"--cases must be 1-1000, got {args.cases}", key="--cases")
    if args.seed < 0:
        raise InvalidRequestError(f"--seed must be >= 0, got {args.seed}", key="--seed")
    if not 0 < args.noise < 0.05:
        raise InvalidRequestError(f"--noise must be in (0, 0.05), got {args.noise:g}", key="--noise")
    if args.workers is not None and args.workers < 0:
        raise InvalidRequestError(f"--workers must be >= 0, got {args.workers}", key="--workers")


def run_blind_command(args) -> int:
    from avc.cli import split_overrides
    from avc.errors import one_line
    from avc.gap import blind
    from avc.gap.predict import Predictor
    from avc.gap.surrogate import SurrogatePredictor
    from avc.gap.sweep import mapper, run_blind
    from avc.io.files import Outputs, atomic_write
    from avc.io.model import load_model
    model = _model(args)
    _check(args)
    overrides = split_overrides(args.overrides)
    with Outputs(inputs=[model]) as outputs:
        folder = outputs.folder(args.out, "blind")             # checked before any work
        load_model(model, overrides)                             # a bad model or --set: exit 2 now
        if args.model_option is not None:
            print("avc blind: warning: --model is deprecated; give the model as the first argument "
                  f"(avc blind {one_line(model)} ...)", file=sys.stderr)
        diag = Predictor(model, overrides + list(blind.THESIS_DIAGNOSIS), modes=blind.MODES)
        truth = Predictor(model, overrides + list(blind.THESIS_TRUTH), modes=blind.MODES)
        opts = {"scheduler": args.scheduler, "n_workers": args.workers}
        surrogate = SurrogatePredictor(diag, list(blind.EFFECTS), mapper=mapper(desc="surrogates", **opts))
        specs = blind.plan(*split_cases(args.cases), args.seed, blind.EFFECTS)
        try:
            run = run_blind(surrogate, truth, specs, blind.FIT, blind.HOLD, [(n,) for n in blind.EFFECTS],
                            noise=args.noise, splits=blind.SPLITS, **opts)
        except SweepError as exc:      # a user or numerical error inside a worker: exit 2 or 3, not a traceback
            if isinstance(exc.__cause__, (UserError, NumericalError)):
                raise exc.__cause__ from None
            raise
        result = run.to_dict()
        result["setting"] = {"model": str(model), "overrides": [list(o) for o in overrides], "seed": args.seed,
                             "noise": args.noise, "truth_mesh": [list(o) for o in blind.THESIS_TRUTH],
                             "diagnosis_mesh": [list(o) for o in blind.THESIS_DIAGNOSIS],
                             "modes": surrogate.labels}
        atomic_write(folder.staging / "results.json", json.dumps(result, indent=1, default=float))
        atomic_write(folder.staging / "report.md", report(result))
    if args.json:
        json.dump(result["summary"], sys.stdout, indent=1)
        print()
    else:
        print(f"avc blind: {args.cases} cases -> {one_line(folder.path / 'report.md')}")
    return 0


def _fmt_truth(hidden: dict) -> str:
    return ", ".join(f"{e} (" + ", ".join(f"{k} = {v:.3g}" for k, v in p.items()) + ")" for e, p in hidden.items()) \
        or "none"


def report(result: dict) -> str:
    """The Markdown report of a blind run (summary, then one row per case)."""
    from avc.report.document import code_span, escape
    s = result["setting"]
    head = [f"# Blind suite, seed {s['seed']}", "",
            (f"Truth: {code_span(s['model'])} with {escape(s['truth_mesh'])}; diagnosis: surrogates of "
             f"{escape(s['diagnosis_mesh'])}; modes {escape(', '.join(s['modes']))}; noise {s['noise']:g} (relative)."),
            ""]
    lines = [*head,
             "| kind | cases | hits | hit rate | median held-out shrink |", "|---|---|---|---|---|"]
    for kind, v in result["summary"].items():
        med = f"{v['median_shrink']:.2f}" if "median_shrink" in v else "-"
        lines.append(f"| {kind} | {v['cases']} | {v['hits']} | {v['hit_rate']:.0%} | {med} |")
    lines += ["", "| # | kind | truth | expected | diagnosis (first three) | claimed | hit | shrink |",
              "|---|---|---|---|---|---|---|---|"]
    for c in result["cases"]:
        d, sc = c["diagnosis"], c["score"]
        shrink = "-" if sc["shrink"] is None else f"{sc['shrink']:.2f}"
        expected = ", ".join(" or ".join(r) if isinstance(r, (list, tuple)) else r for r in c.get("expected", []))
        cells = [c.get("name") or c["index"], c["kind"], _fmt_truth(c["truth"]), expected or "-",
                 ", ".join(d["ranking"][:3]), ", ".join(d["claimed"]) or "nothing"]
        lines.append("| " + " | ".join(escape(x) for x in cells) + f" | {'yes' if sc['hit'] else 'no'} | {shrink} |")
    return "\n".join(lines) + "\n"
