"""The main job (issue 10): ``avc run`` on ``models/thesis_plate.toml`` with the defaults.

Times every step of :func:`avc.api.run` (2000-point FRF, 10,000 simulated steps, 1000 full-order
steps) and the whole run (wall and CPU time), against a baseline measured in the same run: one
modal analysis of the same model (build + 10 modes), so that the figure "the whole job costs N
modal analyses" does not depend on the machine's speed or load.
"""

from __future__ import annotations

import os
import resource
import tempfile
import time
from pathlib import Path

from benchmarks._report import best_time, table, write_section
from avc import api

MODEL = Path(__file__).resolve().parent.parent / "models" / "thesis_plate.toml"


def _cpu() -> float:
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def main():
    t_modal = best_time(lambda: api.modes(api.build(MODEL), 10))
    load0 = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as d:
        cpu0, t0 = _cpu(), time.perf_counter()
        result = api.run(MODEL, Path(d) / "report", progress=False)
        wall, cpu = time.perf_counter() - t0, _cpu() - cpu0
    rows = [[s.name, s.status, f"{s.seconds:.1f}", f"{100 * s.seconds / wall:.0f} %"] for s in result.steps]
    rows.append(["**total**", f"exit {result.exit_status}", f"{wall:.1f}", "100 %"])
    body = f"""`avc run` on `models/thesis_plate.toml` (5733 DOFs) with the defaults: 2000-point FRF,
8-pole ROM, 10,000 simulated steps of 20 us on the modal path, 1000 full-order steps, ngspice runs.
Baseline measured in the same run: one modal analysis (build + 10 modes), best of 3: {t_modal:.2f} s.
Load average {load0:.1f} at the start and {os.getloadavg()[0]:.1f} at the end (2 cores, shared machine).

{table(["step", "status", "wall time (s)", "share"], rows)}

The whole job: {wall:.0f} s of wall time ({wall / t_modal:.0f} modal analyses), {cpu:.0f} s of CPU time
(this process and its children: dask workers, ngspice). Target (issue 10): a few minutes.
"""
    write_section("bench_pipeline", "The main job: avc run (issue 10)", body)
    print(body)


if __name__ == "__main__":
    main()
