"""``avc fit``: estimate a transfer function from an FRF file (thesis Section 2.3.2)."""

from __future__ import annotations

import json

from avc.commands import count, deprecated, integer

#: most poles (and zeros) of a fit; more are not a reduced-order model
MAX_ORDER = 40


def register(subparsers, common):
    p = subparsers.add_parser(
        "fit", parents=[common], help="fit a transfer function to an FRF file",
        description="Estimate a rational transfer function (vector fitting, then a CasADi/IPOPT "
                    "least-squares refinement of thesis eq. 2.75) from an FRF file: CSV with "
                    "header freq_hz,re,im or UFF dataset 58 (.uff/.unv).")
    p.add_argument("frf", metavar="FRF", help="FRF file (.csv, .uff, .unv)")
    p.add_argument("--poles", type=integer(1, MAX_ORDER), default=None, help="number of poles (required)")
    p.add_argument("--zeros", type=integer(0, MAX_ORDER), default=None, help="number of zeros (default poles - 2)")
    p.add_argument("--weight", choices=("unit", "inverse"), default="unit",
                   help="W of eq. 2.74: unit (eq. 2.75) or inverse magnitude (relative error)")
    p.add_argument("--max-iter", type=count, default=300, help="IPOPT iteration limit")
    p.add_argument("--json", action="store_true", help="print the result as JSON on stdout")
    p.add_argument("-o", "--out", dest="output", metavar="FIT.json",
                   help="write num, den, the signal names, poles, modes and metrics to this JSON file")
    deprecated(p, "--output", "-o/--out", "output")
    p.add_argument("--plot", metavar="PNG", help="write a Bode plot of data against fit")
    p.set_defaults(func=run)


def run(args) -> int:
    from avc.cli import apply_option_overrides
    from avc.errors import InvalidRequestError
    from avc.identify import tfest
    from avc.io.frf import read_frf
    from avc.io.tfjson import signal_names, tf_coefficients, write_tf_json

    import numpy as np

    from avc.errors import NumericalError
    from avc.io.files import Outputs

    apply_option_overrides(args)
    if args.poles is None:
        raise InvalidRequestError("the number of poles is required", key="--poles")
    with Outputs(inputs=[args.frf]) as out:
        output = out.file(args.output, "-o", (".json",))
        plot = out.file(args.plot, "--plot", (".png",))
        frd = read_frf(args.frf)
        _check_points(frd, args)
        try:
            result = tfest(frd, args.poles, args.zeros,
                           weight=None if args.weight == "unit" else "inverse", max_iter=args.max_iter)
        except np.linalg.LinAlgError as exc:
            raise NumericalError(f"the fit of {args.poles} poles to {args.frf} failed ({exc}); try "
                                 "fewer poles (--poles)") from None
        summary = result.to_dict()
        if output:
            write_tf_json(output, result.tf, **summary)
        if plot:
            from avc.plots.identify import plot_fit
            plot_fit(frd, result, plot)
    if args.json:
        num, den = tf_coefficients(result.tf)
        print(json.dumps({"num": num, "den": den, **signal_names(result.tf), **summary}, indent=2))
    else:
        print(_text(result, args.frf))
    return 0


def _check_points(frd, args):
    """A fit of P poles and Z zeros has P + Z + 1 real unknowns: it needs more complex points."""
    from avc.errors import InvalidRequestError
    zeros = args.poles - 2 if args.zeros is None else args.zeros
    unknowns = args.poles + max(zeros, 0) + 1
    if 2 * len(frd.omega) <= unknowns:
        raise InvalidRequestError(f"{len(frd.omega)} frequencies cannot determine {unknowns} coefficients "
                                  f"({args.poles} poles, {zeros} zeros)", file=args.frf)


def _text(result, source) -> str:
    lines = [f"{source}: {result.n_poles} poles, {result.n_zeros} zeros, "
             f"{result.n_points} points",
             f"Fit {result.fit_percent:.2f} %   MSE {result.mse:.4g}   FPE {result.fpe:.4g}   "
             f"AIC {result.aic:.1f}   BIC {result.bic:.1f}",
             f"gain K = {result.gain:.6g}",
             f"{'mode':>4} {'wn (rad/s)':>12} {'f (Hz)':>10} {'zeta (1e-3)':>12} "
             f"{'r (1e-3)':>10}"]
    for i, m in enumerate(result.modes, 1):
        lines.append(f"{i:>4} {m.wn_rad_s:>12.5g} {m.f_hz:>10.5g} {1e3 * m.zeta:>12.4g} "
                     f"{1e3 * m.residue:>10.4g}")
    return "\n".join(lines)
