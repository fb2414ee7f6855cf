"""``avc run``: the main job, from a model file to a report folder (``docs/pipeline.md``)."""

from __future__ import annotations

import sys
from pathlib import Path


def register(subparsers, common):
    p = subparsers.add_parser(
        "run", parents=[common], help="the main job: model -> ROM -> tuned PD -> circuits, a report folder",
        description="Build the model (default models/thesis_plate.toml), modal analysis, the actuator -> "
                    "sensor FRF with Rayleigh damping, an 8-pole ROM, margins, Ziegler-Nichols, the PD, D, PPF, "
                    "IRC and H2 controllers designed for damping on the full model and the prototypes, the "
                    "PD trade-off, the closed-loop step response (ROM and full model), PD and RLC netlists run in "
                    "ngspice; writes report.md, report.html, results.json and every data file into DIR. "
                    "DIR is replaced only when the report is complete, and only if avc wrote it as a run "
                    "report and it holds nothing else; a failed run leaves a good report in place and "
                    "writes DIR-failed instead (unless --replace-failed). --set KEY=VALUE overrides a model "
                    "key; --set run.NAME=VALUE a run option (poles, zeros, fmin_hz, fmax_hz, points, "
                    "ms_max, starts, scan, prototypes, controllers, tradeoff_points, dt_s, steps, sim_modes, "
                    "full_steps, step_volts, mode_pictures, parallel, settling_max). Exit status 2 or 3 when a step failed (the report says which).")
    p.add_argument("model", metavar="MODEL", nargs="?", default=None,
                   help="model file (default: models/thesis_plate.toml)")
    p.add_argument("--out", metavar="DIR", default="report", help="report folder (default: report)")
    p.add_argument("--quick", action="store_true",
                   help="fewer FRF points (400), shorter simulations (2500 and 200 steps), fewer design starts "
                        "(2, a 64-point scan) and trade-off points (5)")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr (as AVC_QUIET=1)")
    p.add_argument("--json", action="store_true", help="print results.json on stdout")
    p.add_argument("--replace-failed", action="store_true",
                   help="let a failed run replace a good report in DIR (default: it goes to DIR-failed)")
    p.set_defaults(func=run_main)


def run_main(args) -> int:
    from avc.cli import split_overrides
    from avc.pipeline import run_pipeline
    result = run_pipeline(args.model, Path(args.out), split_overrides(args.overrides), quick=args.quick,
                          progress=not args.quiet, replace_failed=args.replace_failed)
    out = result.out
    if out != Path(args.out):
        print(f"avc run: the run failed, so the good report in {args.out} is kept; this run's report is "
              f"in {out} (--replace-failed replaces the good one)", file=sys.stderr)
    if args.json:
        sys.stdout.write((out / "results.json").read_text(encoding="utf-8"))
    else:
        failed = [s for s in result.steps if s.status == "failed"]
        print(f"report written to {out}/report.md and report.html"
              + (f"; failed: {', '.join(s.name for s in failed)}" if failed else ""))
    for s in result.steps:
        if s.status == "failed":
            print(f"avc run: step {s.name} failed: {s.message}", file=sys.stderr)
    return result.exit_status
