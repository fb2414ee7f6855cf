"""The main job as a user runs it: ``avc run`` on the default model, step by step (issues 10 and 14).

Run as ``python -m benchmarks.bench_pipeline`` in a default environment (no thread variables; the
script refuses to run otherwise, since the ``avc`` command sets none).  In the same run, interleaved:

* ``avc run --out DIR`` as a subprocess, every step's time read from its ``results.json``;
* the same job in this process through the API (``avc.api.run``): each step's benchmark;
* one modal analysis of the same model (build + 10 modes), so that "the whole job costs N modal
  analyses" does not depend on the machine's speed or load;
* the command with ``--set run.parallel=0`` (every step in turn, no worker processes): the baseline
  of the workers' gain.

Targets (issue 14): every step of the command within 1.5x of its in-process time (steps under 0.5 s
are compared with 0.25 s added to both, as their times are at the resolution of a loaded machine), and
the whole command within 40 s on a quiet machine.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks._report import best_time, table, write_section

ROOT = Path(__file__).resolve().parent.parent
MODEL = ROOT / "models" / "thesis_plate.toml"
THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "AVC_THREADS")
SLACK_S = 0.25


def _command(out: Path, *extra) -> tuple[float, dict]:
    env = {k: v for k, v in os.environ.items() if k not in THREAD_VARS}
    t0 = time.perf_counter()
    r = subprocess.run(["avc", "run", *extra, "--out", str(out)], env=env, capture_output=True, text=True,
                       timeout=3600)
    wall = time.perf_counter() - t0
    if r.returncode not in (0, 2, 3):
        raise RuntimeError(r.stderr)
    results = json.loads((out / "results.json").read_text())
    return wall, results["timings_s"], results.get("in_workers", [])


def _api(out: Path) -> tuple[float, dict]:
    from avc import api
    t0 = time.perf_counter()
    result = api.run(MODEL, out, progress=False)
    return time.perf_counter() - t0, {s.name: s.seconds for s in result.steps}


def main():
    bad = [v for v in THREAD_VARS if v in os.environ]
    if bad:
        sys.exit(f"bench_pipeline measures the default environment; unset {', '.join(bad)}")
    from avc import api
    t_modal = best_time(lambda: api.modes(api.build(MODEL), 10))
    load0 = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as d:
        _api(Path(d) / "warm")                       # imports and caches out of the in-process timing
        cmd, inproc = [], []
        for k in range(2):
            cmd.append(_command(Path(d) / f"cmd{k}"))
            inproc.append(_api(Path(d) / f"api{k}"))
        wall_seq = _command(Path(d) / "sequential", "--set", "run.parallel=0")[0]
    wall_cmd, steps_cmd, workers = min(cmd, key=lambda r: r[0])
    wall_api, steps_api = min(inproc, key=lambda r: r[0])
    rows, worst = [], 0.0
    for name, t_api in steps_api.items():
        t_cmd = steps_cmd.get(name, float("nan"))
        ratio = (t_cmd + SLACK_S) / (t_api + SLACK_S)
        worst = max(worst, ratio)
        rows.append([name, f"{t_cmd:.2f}", f"{t_api:.2f}", f"{t_cmd / t_api:.2f}" if t_api else "-", f"{ratio:.2f}"])
    rows.append(["**total**", f"{wall_cmd:.1f}", f"{wall_api:.1f}", f"{wall_cmd / wall_api:.2f}", ""])
    load1 = os.getloadavg()[0]
    body = f"""`avc run` on `models/thesis_plate.toml` (5733 DOFs) with the defaults, as the command (a subprocess in
a default environment) and through the API in this process, interleaved, best of 2 each. Load average
{load0:.1f} at the start and {load1:.1f} at the end (2 cores, shared machine). Baseline measured in the
same run: one modal analysis (build + 10 modes), best of 3: {t_modal:.2f} s.

{table(["step", "command (s)", "in-process (s)", "ratio", f"ratio with {SLACK_S} s added to both"], rows)}

Every step of the command within 1.5x of its in-process time: **{"met" if worst <= 1.5 else "not met"}**
(worst {worst:.2f}). The whole command: {wall_cmd:.1f} s ({wall_cmd / t_modal:.0f} modal analyses), including
Python's start-up and the imports; target 40 s on a quiet machine:
**{"met" if wall_cmd <= 40 else "not met"}**{"" if load0 < 0.5 else " (the machine was not quiet)"} (quiet: load average
below 0.5 at the start; the load at the end is the benchmark's own, the run and its worker processes).
The steps marked in `results.json` as run in a worker (`{", ".join(workers) or "none"}`) run beside the
others, so the step times add up to more than the wall time. Baseline in the same run: the command with
`--set run.parallel=0` (every step in turn) took {wall_seq:.1f} s: the workers take the run to
{wall_cmd / wall_seq:.2f} of it.
"""
    write_section("bench_pipeline", "The main job: avc run as a user runs it (issues 10, 14)", body)
    print(body)


if __name__ == "__main__":
    main()
