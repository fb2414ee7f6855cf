"""``avc blind``: a seeded blind suite of the gap diagnosis, scored; report.md and results.json."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from avc.errors import InvalidRequestError, NumericalError, UserError
from avc.parallel import SweepError


def register(subparsers, common):
    p = subparsers.add_parser(
        "blind", parents=[common], help="blind checks of the gap diagnosis (hidden effects, scored)",
        description="Hide one or two candidate effects (or none) in a finer mesh of the model, take its modal "
                    "table with noise, diagnose it on surrogates of a coarser mesh without telling it, and score "
                    "the diagnosis: hidden effect first (one effect), both among the first three (two effects), "
                    "nothing claimed (noise only). Mesh presets are the thesis plate's (avc.gap.blind); "
                    "--set KEY=VALUE changes the model for both meshes. With --truth FILE the cases are an "
                    "independent truth's stored cases (a 3D solid, tests/data/solid_truth/cases.json), "
                    "diagnosed on surrogates of the model itself with its model-form error.")
    p.add_argument("--model", default="models/thesis_plate.toml", help="model file (default: %(default)s)")
    p.add_argument("--cases", type=int, help="number of cases (about 60 %% single-effect, 35 %% "
                   "two-effect, one noise-only); not with --truth")
    p.add_argument("--seed", type=int, help="seed of the suite (each case: [seed, index]); not with --truth")
    p.add_argument("--truth", metavar="FILE", help="stored independent-truth cases (JSON) instead of drawn ones")
    p.add_argument("--sets", metavar="A,B", help="with --truth: the case sets to run (default: all)")
    p.add_argument("--condition", default="as_wired", choices=("short", "open", "as_wired"),
                   help="with --truth: the electrical condition of the measured modes (default: %(default)s)")
    p.add_argument("--cache", metavar="DIR", help="with --truth: keep the surrogates and the model-form estimate "
                   "in DIR (rebuilt when the model, modes, condition or candidates change)")
    p.add_argument("--noise", type=float, default=0.002, help="relative noise of the synthetic frequencies")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder: report.md, results.json")
    p.add_argument("--scheduler", metavar="ADDRESS", help="dask scheduler (default: a local cluster)")
    p.add_argument("--workers", type=int, help="local dask workers (0: in this process)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=run_blind_command)


def split_cases(n: int) -> tuple[int, int, int]:
    """(single, pair, noise) counts for ``n`` cases."""
    noise = 1 if n >= 2 else 0
    pair = round(0.35 * n) if n >= 3 else 0
    return n - pair - noise, pair, noise


def _check(args):
    if args.truth is not None:
        if args.cases is not None or args.seed is not None:
            raise InvalidRequestError("--truth runs the stored cases: give neither --cases nor --seed", key="--truth")
        if not Path(args.truth).is_file():
            raise InvalidRequestError(f"truth file {args.truth} not found", key="--truth")
    else:
        for key in ("cases", "seed"):
            if getattr(args, key) is None:
                raise InvalidRequestError(f"--{key} is required (or --truth FILE)", key=f"--{key}")
        if args.cases < 1 or args.cases > 1000:
            raise InvalidRequestError(f"--cases must be 1-1000, got {args.cases}", key="--cases")
        if args.seed < 0:
            raise InvalidRequestError(f"--seed must be >= 0, got {args.seed}", key="--seed")
    if not 0 < args.noise < 0.05:
        raise InvalidRequestError(f"--noise must be in (0, 0.05), got {args.noise:g}", key="--noise")
    if args.workers is not None and args.workers < 0:
        raise InvalidRequestError(f"--workers must be >= 0, got {args.workers}", key="--workers")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InvalidRequestError(f"{out} exists and is not a folder", key="--out")
    if not Path(args.model).is_file():
        raise InvalidRequestError(f"model file {args.model} not found", key="--model")


def run_blind_command(args) -> int:
    from avc.cli import split_overrides
    from avc.gap import blind
    from avc.gap.predict import Predictor
    from avc.gap.surrogate import SurrogatePredictor
    from avc.gap.sweep import mapper, run_blind
    from avc.io.files import atomic_write
    _check(args)
    overrides = split_overrides(args.overrides)
    if args.truth is not None:
        return _run_truth(args, overrides)
    diag = Predictor(args.model, overrides + list(blind.THESIS_DIAGNOSIS), modes=blind.MODES)
    truth = Predictor(args.model, overrides + list(blind.THESIS_TRUTH), modes=blind.MODES)
    opts = {"scheduler": args.scheduler, "n_workers": args.workers}
    surrogate = SurrogatePredictor(diag, list(blind.EFFECTS), mapper=mapper(desc="surrogates", **opts))
    specs = blind.plan(*split_cases(args.cases), args.seed, blind.EFFECTS)
    try:
        run = run_blind(surrogate, truth, specs, blind.FIT, blind.HOLD, [(n,) for n in blind.EFFECTS],
                        noise=args.noise, splits=blind.SPLITS, **opts)
    except SweepError as exc:          # a user or numerical error inside a worker: exit 2 or 3, not a traceback
        if isinstance(exc.__cause__, (UserError, NumericalError)):
            raise exc.__cause__ from None
        raise
    result = run.to_dict()
    result["setting"] = {"model": str(args.model), "overrides": [list(o) for o in overrides], "seed": args.seed,
                         "noise": args.noise, "truth_mesh": [list(o) for o in blind.THESIS_TRUTH],
                         "diagnosis_mesh": [list(o) for o in blind.THESIS_DIAGNOSIS], "modes": surrogate.labels}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write(out / "results.json", json.dumps(result, indent=1, default=float))
    atomic_write(out / "report.md", report(result))
    if args.json:
        json.dump(result["summary"], sys.stdout, indent=1)
        print()
    else:
        print(f"avc blind: {args.cases} cases -> {out / 'report.md'}")
    return 0


def _run_truth(args, overrides) -> int:
    """The stored independent-truth suite: surrogates of the model itself, its model-form error."""
    from avc.errors import DataFileError
    from avc.gap import blind, modelform
    from avc.gap import surrogate as surrogates
    from avc.gap.predict import Predictor
    from avc.gap.sweep import mapper, run_cases
    from avc.io.files import atomic_write
    try:
        data = json.loads(Path(args.truth).read_text(encoding="utf-8"))
        sets = args.sets.split(",") if args.sets else None
        cases = blind.solid_cases(data, sets=sets, condition=args.condition)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise DataFileError(f"not a truth-case file: {exc}", file=args.truth) from None
    if not cases:
        raise InvalidRequestError(f"no case in the sets {args.sets}", key="--sets")
    opts = {"scheduler": args.scheduler, "n_workers": args.workers}
    fem = Predictor(args.model, overrides, modes=blind.SOLID_MODES, electrodes=args.condition)
    names = list(blind.SOLID_EFFECTS)
    if args.cache:
        cache = Path(args.cache)
        form = modelform.cached(fem, cache / f"model_form_{args.condition}.json")
        surrogate = surrogates.cached(fem, names, cache / f"surrogates_{args.condition}.npz",
                                      mapper=mapper(desc="surrogates", **opts))
    else:
        form = modelform.estimate(fem)
        surrogate = surrogates.SurrogatePredictor(fem, names, mapper=mapper(desc="surrogates", **opts))
    try:
        run = run_cases(surrogate, cases, blind.solid_splits(), [(n,) for n in blind.SOLID_EFFECTS], form.sigma,
                        **opts)
    except SweepError as exc:
        if isinstance(exc.__cause__, (UserError, NumericalError)):
            raise exc.__cause__ from None
        raise
    result = run.to_dict()
    result["setting"] = {"model": str(args.model), "overrides": [list(o) for o in overrides], "truth": str(args.truth),
                         "sets": sets or sorted({c["set"] for c in data["cases"]}), "condition": args.condition,
                         "noise": blind.SOLID_NOISE, "sigma": blind.SOLID_SIGMA, "modes": list(blind.SOLID_MODES),
                         "held_out": [blind.SOLID_MODES[i] for i in blind.SOLID_HOLD], "model_form": form.to_dict(),
                         "surrogate_accuracy": surrogate.accuracy()}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write(out / "results.json", json.dumps(result, indent=1, default=float))
    atomic_write(out / "report.md", report(result))
    if args.json:
        json.dump(result["summary"], sys.stdout, indent=1)
        print()
    else:
        print(f"avc blind: {len(cases)} cases -> {out / 'report.md'}")
    return 0


def _fmt_truth(hidden: dict) -> str:
    return ", ".join(f"{e} (" + ", ".join(f"{k} = {v:.3g}" for k, v in p.items()) + ")" for e, p in hidden.items()) \
        or "none"


def report(result: dict) -> str:
    """The Markdown report of a blind run (summary, then one row per case)."""
    s = result["setting"]
    if "truth" in s:
        head = [f"# Blind suite on the independent truth `{s['truth']}` (sets {', '.join(s['sets'])})", "",
                (f"Diagnosis: surrogates of `{s['model']}` with its model-form error; modes {', '.join(s['modes'])} "
                 f"({s['condition']}), held out {', '.join(s['held_out'])} (single-effect and noise cases); "
                 f"noise {s['noise']:g}, stated uncertainty {s['sigma']:g} (relative)."), ""]
    else:
        head = [f"# Blind suite, seed {s['seed']}", "",
                (f"Truth: `{s['model']}` with {s['truth_mesh']}; diagnosis: surrogates of {s['diagnosis_mesh']}; "
                 f"modes {', '.join(s['modes'])}; noise {s['noise']:g} (relative)."), ""]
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
        lines.append(f"| {c.get('name') or c['index']} | {c['kind']} | {_fmt_truth(c['truth'])} | "
                     f"{', '.join(c.get('expected', [])) or '-'} | "
                     f"{', '.join(d['ranking'][:3])} | {', '.join(d['claimed']) or 'nothing'} | "
                     f"{'yes' if sc['hit'] else 'no'} | {shrink} |")
    return "\n".join(lines) + "\n"
