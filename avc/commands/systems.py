"""``avc frf``: frequency response of a model's plant (thesis Section 3.2.1, Figure 53)."""

from __future__ import annotations

import json
import sys

import numpy as np

from avc.commands import positive, workers
from avc.defaults import BAND_HZ, FRF_POINTS, RAYLEIGH
from avc.errors import InvalidRequestError

#: files ``avc frf -o`` writes: CSV, or UFF 58 (avc.io.frf)
FRF_SUFFIXES = (".csv", ".uff", ".unv")


def parse_rayleigh(text):
    """``"4.5,2.25e-6"`` -> ``(4.5, 2.25e-6)`` (alpha_M in 1/s, beta_K in s, finite, >= 0)."""
    if text is None:
        return None
    parts = str(text).split(",")
    try:
        alpha, beta = (float(p) for p in parts)
    except ValueError:
        raise InvalidRequestError(f"expected ALPHA,BETA (two numbers), got {text!r}", key="--rayleigh") from None
    if not (0 <= alpha < 1e9 and 0 <= beta < 1.0):
        raise InvalidRequestError(f"expected 0 <= ALPHA < 1e9 1/s and 0 <= BETA < 1 s, got {text!r}",
                                  key="--rayleigh")
    return alpha, beta


#: the log-spaced grid of ``avc frf`` without --freqs: fmin, fmax (Hz), points
GRID = (*BAND_HZ, FRF_POINTS)


def parse_freqs(text):
    """``--freqs``: a comma list of numbers (Hz), or else the name of a file
    (:func:`avc.io.frf.read_frequencies`)."""
    from pathlib import Path

    from avc.errors import excerpt
    from avc.io.frf import check_frequency_list, read_frequencies
    cells = [c.strip() for c in str(text).split(",")]
    values = []
    for k, cell in enumerate(cells, 1):
        try:
            values.append(float(cell))
        except ValueError:
            if len(cells) == 1 or Path(text).exists():
                return read_frequencies(text)
            raise InvalidRequestError(f"{excerpt(cell)} is not a frequency (a number, Hz); a value with "
                                      "commas is a list of numbers unless it names a file",
                                      key=f"--freqs (point {k})") from None
    return check_frequency_list(values, "--freqs")


def _frequencies(args):
    from avc.io import limits
    grid = {"--fmin": args.fmin, "--fmax": args.fmax, "-n": args.n}
    if args.freqs is not None:
        given = [k for k, v in grid.items() if v is not None]
        if given:
            raise InvalidRequestError(f"give the frequencies as a list or file, or as a grid "
                                      f"(--fmin/--fmax/-n), not both; {', '.join(given)} given", key="--freqs")
        return parse_freqs(args.freqs)
    fmin, fmax, n = (d if v is None else v for v, d in zip(grid.values(), GRID))
    if not (0 < fmin < fmax <= 1e12) or n < 2:
        raise InvalidRequestError(f"expected 0 < fmin < fmax <= 1e12 and n >= 2, got fmin={fmin}, "
                                  f"fmax={fmax}, n={n}", key="--fmin")
    limits.check("frf_points", n, "the frequency response", key="-n")
    return np.geomspace(fmin, fmax, n)


def run_frf(args) -> int:
    from avc.cli import split_overrides
    from avc.cuf.structure import load_structure
    from avc.io.files import Outputs
    from avc.io.frf import write_frf
    from avc.systems.plant import PiezoPlant
    rayleigh = parse_rayleigh(args.rayleigh)
    with Outputs(inputs=[args.model]) as out:
        f = _frequencies(args)          # first: a --freqs file is an input no output may replace
        output = out.file(args.out, "-o", FRF_SUFFIXES)
        plot = out.file(args.plot, "--plot", (".png",))
        structure = load_structure(args.model, split_overrides(args.overrides))
        plant = PiezoPlant(structure, inputs=[args.input] if args.input in structure.electrodes else None,
                           base=args.base, electrodes=args.electrodes, rayleigh=rayleigh,
                           stiffness=args.stiffness)
        sys_ = plant.select([args.input], [args.output])
        if sys_.shape != (1, 1):
            raise InvalidRequestError(f"{args.output!r} names {sys_.shape[0]} outputs; give one (e.g. tip_uz)",
                                      key="--output")
        kw = {"workers": args.workers} if args.method == "exact" and args.workers else {}
        from avc.systems.frequency import response_data
        frd = response_data(sys_, 2 * np.pi * f, args.method, **kw)     # no python-control import needed
        if output:
            write_frf(output, frd)
        if plot:
            from avc.plots.systems import plot_bode
            plot_bode(frd, plot, f"{args.input} -> {args.output} ({args.method})")
    H = np.asarray(frd.frdata)[0, 0]
    k = int(np.argmax(np.abs(H)))
    summary = {"model": structure.spec["model"]["name"], "input": args.input, "output": args.output,
               "method": args.method, "damping": sys_.damping_name, "points": len(f),
               "peak": {"f_hz": float(f[k]), "magnitude": float(abs(H[k]))}}
    if frd.check is not None:
        summary["check"] = {"f_hz": [float(x) for x in frd.check.omega / (2 * np.pi)],
                            "magnitude_error": frd.check.magnitude_error,
                            "phase_error_deg": frd.check.phase_error_deg, "modes": frd.check.n_modes}
    if args.json:
        summary["freq_hz"] = f.tolist()
        summary["re"], summary["im"] = H.real.tolist(), H.imag.tolist()
        json.dump(summary, sys.stdout)
        sys.stdout.write("\n")
    else:
        print(f"{summary['model']}: {args.input} -> {args.output}, {len(f)} points, {args.method}, "
              f"{summary['damping']}; peak {abs(H[k]):.4g} at {f[k]:.2f} Hz"
              + (f" -> {args.out}" if args.out else ""))
    return 0


def register(sub, common):
    p = sub.add_parser("frf", parents=[common], help="frequency response of a model's plant (Figure 53)",
                       description="Frequency response from an electrode voltage (or base acceleration) to a "
                                   "sensor voltage or probe output of a model (thesis eq. 2.72), exact or fast.")
    p.add_argument("model", metavar="MODEL", help="model file (TOML)")
    p.add_argument("--input", default="actuator", help="driven electrode, or base_a<x|y|z> with --base")
    p.add_argument("--output", default="sensor", help="sensor electrode, or <probe>_u<x|y|z> / _v<x|y|z>")
    p.add_argument("--base", choices=("x", "y", "z"), help="add the base acceleration along this axis as input")
    p.add_argument("--fmin", type=positive, help=f"lowest frequency (Hz; default {GRID[0]:g})")
    p.add_argument("--fmax", type=positive, help=f"highest frequency (Hz; default {GRID[1]:g})")
    p.add_argument("-n", type=int, help=f"number of log-spaced frequencies (default {GRID[2]})")
    p.add_argument("--freqs", metavar="FILE|LIST",
                   help="evaluate at these frequencies (Hz) instead of the grid: a comma list (45,100,250) "
                        "or a file of one frequency per line or a CSV whose first column is the frequency "
                        "(e.g. a measured FRF file, freq_hz,re,im; .uff/.unv too); finite, >= 0, strictly "
                        "increasing; not with --fmin/--fmax/-n")
    p.add_argument("--rayleigh", metavar="A,B", default=",".join(f"{c:g}" for c in RAYLEIGH),
                   help="Rayleigh damping alpha_M,beta_K (eq. 2.60; default Table 11: %(default)s, as avc run, "
                        "avc.api.frf, avc margins and avc tune; 0,0 for the undamped response)")
    p.add_argument("--stiffness", choices=("K_uu", "K_cond"), default="K_uu",
                   help="Rayleigh stiffness term: K_uu (eq. 2.60, default) or K_cond")
    p.add_argument("--method", choices=("fast", "exact"), default="fast",
                   help="fast: modal with residual correction, self-checked; exact: sparse solve per frequency")
    p.add_argument("--workers", type=workers, default=0,
                   help="exact method: solve the frequencies in this many parallel processes (dask)")
    p.add_argument("--electrodes", choices=("open", "short", "thesis"), default="open",
                   help="electrical condition of the other electrodes")
    p.add_argument("-o", "--out", metavar="CSV", help="write the FRF (freq_hz,re,im; .uff for UFF 58)")
    p.add_argument("--plot", metavar="PNG", help="write a Bode diagram")
    p.add_argument("--json", action="store_true", help="print JSON (summary and the response)")
    p.set_defaults(func=run_frf)
