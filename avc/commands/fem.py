"""``avc modal`` and ``avc static``: the finite-element commands (``avc run`` is in :mod:`avc.commands.run`)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from avc.commands import count
from avc.errors import InvalidRequestError

DEFAULT_MODEL_CANDIDATES = ("thesis_plate.toml", "box_beam.toml")
MODELS_DIR = Path(__file__).resolve().parents[2] / "models"


def default_model() -> Path:
    """The embedded default model: ``models/thesis_plate.toml`` (the box beam until it exists)."""
    for name in DEFAULT_MODEL_CANDIDATES:
        if (MODELS_DIR / name).exists():
            return MODELS_DIR / name
    raise InvalidRequestError(f"no default model found in {MODELS_DIR}; give a MODEL file")


def _structure(args):
    from avc.cli import split_overrides
    from avc.cuf.structure import load_structure
    return load_structure(args.model, split_overrides(args.overrides))


def modal_summary(structure, result) -> dict:
    return {"model": structure.spec["model"]["name"], "nodes": structure.n_nodes, "dofs": structure.n_dofs,
            "modes": [{"f_hz": float(f), "kind": k} for f, k in zip(result.frequencies_hz, result.kinds)]}


def static_summary(structure, result) -> dict:
    out = {"model": structure.spec["model"]["name"], "nodes": structure.n_nodes, "dofs": structure.n_dofs,
           "probes": result.probes}
    if result.potentials:
        out["potentials"] = result.potentials
    if result.electrodes:
        out["electrodes"] = result.electrodes
    return out


def parse_volts(items) -> dict:
    """``["actuator=1", ...]`` -> ``{"actuator": 1.0}``; clear error otherwise."""
    import math
    volts = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        name = name.strip()
        try:
            v = float(value)
        except ValueError:
            v = math.nan
        if not sep or not name or not (math.isfinite(v) and abs(v) <= 1e9):
            raise InvalidRequestError(f"expected ELECTRODE=VOLTS with a finite voltage up to 1e9 V, "
                                      f"got {item!r}", key="--volts")
        volts[name] = v
    return volts


def _print(summary: dict, as_json: bool, lines):
    if as_json:
        json.dump(summary, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        for line in lines:
            print(line)


#: files ``avc modal --export`` writes (meshio formats)
EXPORT_SUFFIXES = (".vtu", ".vtk", ".msh")


def run_modal(args) -> int:
    from avc.io.files import Outputs
    with Outputs(inputs=[args.model]) as out:
        export = out.file(args.export, "--export", EXPORT_SUFFIXES)
        plot = out.file(args.plot, "--plot", (".png",))
        s = _structure(args)
        r = s.modal(args.modes, electrodes=args.electrodes)
        summary = modal_summary(s, r)
        if export:
            from avc.cuf.export import write_mesh
            write_mesh(s, export, r.shapes)
        if plot:
            from avc.plots.modes import plot_mode
            plot_mode(s, r.shapes[:, 0], plot, f"mode 1: {r.frequencies_hz[0]:.2f} Hz ({r.kinds[0]})")
    _print(summary, args.json, [f"{summary['model']}: {s.n_nodes} nodes, {s.n_dofs} DOFs"] +
           [f"mode {i + 1:3d}  {m['f_hz']:12.4f} Hz  {m['kind']}" for i, m in enumerate(summary["modes"])])
    return 0


def run_static(args) -> int:
    volts = parse_volts(args.volts)
    s = _structure(args)
    r = s.static(volts, electrodes=args.electrodes)
    summary = static_summary(s, r)
    _print(summary, args.json, [f"{summary['model']}: {s.n_nodes} nodes, {s.n_dofs} DOFs"] +
           [f"{name:>16s}  ux {u[0]: .6e}  uy {u[1]: .6e}  uz {u[2]: .6e} m" for name, u in r.probes.items()] +
           [f"{name:>16s}  V {e['V']: .6e} V  Q {e['Q']: .6e} C" for name, e in r.electrodes.items()])
    return 0


def _electrode_option(p):
    p.add_argument("--electrodes", choices=("open", "short", "thesis"), default="open",
                   help="electrical condition: open (sensors floating, undriven actuators grounded; default), "
                        "short (every electrode grounded), thesis (every potential free but the grounded "
                        "planes, sensor read at the centre node of its face)")


def register(sub, common):
    p = sub.add_parser("modal", parents=[common], help="natural frequencies and mode kinds of a model",
                       description="Modal analysis (thesis eq. 2.7) of a model file.")
    p.add_argument("model", metavar="MODEL", help="model file (TOML)")
    p.add_argument("--modes", type=count, default=None, help="number of modes (default: modal.modes)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--export", metavar="FILE", help="write mesh and mode shapes (.vtu, .vtk, .msh)")
    p.add_argument("--plot", metavar="PNG", help="write a picture of the first mode shape")
    _electrode_option(p)
    p.set_defaults(func=run_modal)

    p = sub.add_parser("static", parents=[common], help="static response to the model's loads",
                       description="Static analysis (thesis eq. 2.3): displacements at the probes.")
    p.add_argument("model", metavar="MODEL", help="model file (TOML)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--volts", action="append", metavar="ELECTRODE=V", default=[],
                   help="drive an electrode with a voltage (repeatable), e.g. --volts actuator=1")
    _electrode_option(p)
    p.set_defaults(func=run_static)
