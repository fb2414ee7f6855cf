"""The end-to-end run behind ``avc run``: model -> analyses -> report folder."""

from __future__ import annotations

import json
import time
from pathlib import Path

from avc.io.files import atomic_write


def _step(name, progress):
    if progress:
        print(f"[avc run] {name} ...", flush=True)
    return time.perf_counter()


def run_report(model: Path, overrides, out: Path, progress: bool = True) -> str:
    """Run the analyses of ``model`` and write ``report.md``, ``results.json`` and figures into ``out``.

    Returns a one-line summary.
    """
    from avc.commands.fem import modal_summary, static_summary
    from avc.cuf.export import write_mesh
    from avc.cuf.structure import load_structure
    from avc.plots.modes import plot_mode

    t0 = _step(f"building {model.name}", progress)
    s = load_structure(model, overrides)
    t_build = time.perf_counter() - t0
    t0 = _step("modal analysis", progress)
    modal = s.modal()
    t_modal = time.perf_counter() - t0
    drive = {name: 1.0 for name, e in s.electrodes.items() if e.role == "actuator"}
    t0 = _step("static analysis" + (f" ({', '.join(drive)} at 1 V)" if drive else ""), progress)
    static = s.static(drive)
    t_static = time.perf_counter() - t0
    _step("mode-shape pictures and mesh export", progress)
    figures = []
    for i in range(min(3, len(modal.frequencies_hz))):
        name = f"mode{i + 1}.png"
        plot_mode(s, modal.shapes[:, i], out / name,
                  f"mode {i + 1}: {modal.frequencies_hz[i]:.2f} Hz ({modal.kinds[i]})")
        figures.append(name)
    write_mesh(s, out / "modes.vtu", modal.shapes)
    results = {"model": str(model), "overrides": [list(o) for o in overrides],
               "modal": modal_summary(s, modal), "static": static_summary(s, static),
               "timings_s": {"build": t_build, "modal": t_modal, "static": t_static}}
    atomic_write(out / "results.json", json.dumps(results, indent=2) + "\n")
    atomic_write(out / model.name, model.read_text(encoding="utf-8"))
    lines = [f"# avc report: {s.spec['model']['name']}", "",
             f"Model file: `{model.name}` ({s.n_nodes} nodes, {s.n_dofs} DOFs).", "",
             "## Modal analysis", "", "| mode | f (Hz) | kind |", "|---|---|---|"]
    lines += [f"| {i + 1} | {f:.4f} | {k} |" for i, (f, k) in enumerate(zip(modal.frequencies_hz, modal.kinds))]
    lines += ["", "## Static response" + (" to 1 V on " + ", ".join(drive) if drive else "") + " (probes)", "", "| probe | ux (m) | uy (m) | uz (m) |", "|---|---|---|---|"]
    lines += [f"| {n} | {u[0]:.4e} | {u[1]:.4e} | {u[2]:.4e} |" for n, u in static.probes.items()]
    if static.electrodes:
        lines += ["", "| electrode | V (V) | Q (C) |", "|---|---|---|"]
        lines += [f"| {n} | {e['V']:.4e} | {e['Q']:.4e} |" for n, e in static.electrodes.items()]
    lines += ["", "## Mode shapes", ""] + [f"![{f}]({f})" for f in figures]
    lines += ["", "Mesh and mode shapes for ParaView: `modes.vtu`.", ""]
    atomic_write(out / "report.md", "\n".join(lines))
    return f"{len(modal.frequencies_hz)} modes, {len(static.probes)} probes"
