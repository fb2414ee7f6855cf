"""``avc netlist pd|rlc|loop|ppf|irc|tf`` and ``avc spice``: analog circuits and ngspice runs."""

from __future__ import annotations

import json
import math
from pathlib import Path

from avc.circuits.pd import FILTER_HZ
from avc.commands import deprecated, nonnegative, number, positive, within
from avc.errors import InvalidRequestError, excerpt

#: files ``avc netlist -o`` writes (a SPICE deck); its bill of materials is DECK.bom.csv
DECK_SUFFIXES = (".cir", ".sp", ".spice", ".net", ".ckt")
#: the first line of a bill of materials avc writes (avc.circuits.bom)
BOM_HEADER = "part,kind,value,unit,standard,error"


def _floats(text, key, count=None):
    import math
    try:
        values = tuple(float(v) for v in str(text).split(",") if v.strip())
    except ValueError:
        raise InvalidRequestError(f"expected comma-separated numbers, got {excerpt(text)}",
                                  key=key) from None
    if count is not None and len(values) != count:
        raise InvalidRequestError(f"expected {count} comma-separated numbers, got {excerpt(text)}",
                                  key=key)
    if not all(math.isfinite(v) for v in values):
        raise InvalidRequestError(f"expected finite numbers, got {excerpt(text)}", key=key)
    return values


def _opamp(args):
    from avc.circuits.opamp import IdealOpAmp, VendorOpAmp, tl07x
    if args.vendor_model:
        if not args.vendor_subckt:
            raise InvalidRequestError("--vendor-model needs --vendor-subckt NAME",
                                      key="--vendor-subckt")
        return VendorOpAmp(args.vendor_model, args.vendor_subckt,
                           pins=tuple(args.vendor_pins.split(",")), supply=args.supply)
    if args.opamp == "ideal":
        return IdealOpAmp()
    return tl07x(supply=args.supply)


def _pd_values(args):
    """The PD's parts: the derivative filter given as ``--tau`` (s, as ``avc tune`` and the API
    give it), ``--cf`` (the part itself) or the deprecated ``--filter-hz`` corner."""
    from avc.circuits.pd import pd_values
    given = [name for name, v in (("--tau", args.tau), ("--cf", args.cf), ("--filter-hz", args.filter_hz))
             if v is not None]
    if len(given) > 1:
        raise InvalidRequestError(f"give one of {', '.join(given)}: each sets the derivative filter",
                                  key=given[0])
    if args.tau is not None:
        if not args.kd:
            raise InvalidRequestError("--tau filters the derivative path, which --kd 0 drops", key="--tau")
        return pd_values(args.kp, args.kd, r_in=args.rin, c_d=args.cd,
                         c_f=args.tau / (abs(args.kd) / args.cd))       # tau = R_d C_f
    filter_hz = FILTER_HZ if args.filter_hz is None else (None if args.filter_hz == 0 else args.filter_hz)
    return pd_values(args.kp, args.kd, r_in=args.rin, c_d=args.cd, c_f=args.cf, filter_hz=filter_hz)


def _rlc_design(args):
    from avc.circuits.rlc import rlc_design
    from avc.io.tfjson import read_tf_json
    tf = read_tf_json(args.fit)
    den = [c for c in tf.den[0][0]]
    if len(den) < 3:
        raise InvalidRequestError(f"the transfer function has {len(den) - 1} pole(s): an RLC realisation "
                                  "needs at least one mode (a pair of poles)", file=args.fit, key="den")
    if len(tf.num[0][0]) >= len(den):
        raise InvalidRequestError("the transfer function is not strictly proper (numerator degree "
                                  ">= denominator degree): no RLC realisation", file=args.fit, key="num")
    caps = _floats(args.caps, "--caps") if args.caps else None
    if caps is not None and not all(c > 0 for c in caps):
        raise InvalidRequestError(f"expected positive capacitances, got {excerpt(args.caps)}", key="--caps")
    return rlc_design(tf, caps=caps, r_f=args.rf, numerator=args.numerator)


def _outputs(args, inputs=()):
    """The deck and its bill of materials, declared before any work: the BOM beside the deck is
    replaced only if it is one avc wrote."""
    from avc.io.files import Outputs
    outputs = Outputs(inputs=[*inputs, args.vendor_model])
    if args.output is None:
        raise InvalidRequestError("name the deck to write", key="-o/--out")
    deck = outputs.file(args.output, "-o", DECK_SUFFIXES)
    outputs.file(deck.with_suffix(".bom.csv"), "-o",
                 replace_if=_not_a_bom)
    outputs.file(getattr(args, "schematic", None), "--schematic", (".png",))
    return outputs


def _not_a_bom(path) -> str:
    from avc.io.files import check_regular
    with open(check_regular(path, "bill of materials", InvalidRequestError), "rb") as fh:
        head = fh.read(len(BOM_HEADER) + 1).decode("latin-1")
    return "" if head.rstrip("\n") == BOM_HEADER else "is not a bill of materials avc wrote"


#: values a part can have and still be bought (ohm, farad, henry)
PART_RANGES = {"Resistor": (1e-3, 1e12, "ohm"), "Capacitor": (1e-18, 10.0, "F"), "Inductor": (1e-12, 1e6, "H")}


def _check_parts(netlist, options):
    """Refuse a deck whose passive parts could not be built (e.g. R_p = 1e304 ohm from --kp 1e300)."""
    for el in netlist.elements:
        if type(el).__name__ not in PART_RANGES:
            continue
        low, high, unit = PART_RANGES[type(el).__name__]
        if not low <= el.value <= high:
            raise InvalidRequestError(f"part {el.name} would be {el.value:.3g} {unit}, outside {low:g} to "
                                      f"{high:g} {unit}: check {options}")


def _write(args, netlist, choices=(), extra=None):
    from avc.circuits.bom import bill_of_materials, bom_csv
    from avc.circuits.spice import write_spice
    from avc.io.files import atomic_write
    _check_parts(netlist, "--kp, --kd, --rin, --cd, --cf, --rf, --caps and the fit")
    deck = write_spice(netlist)          # all checks happen here, before any file is written
    rows = bill_of_materials(netlist, choices)
    out = Path(args.output)
    bom_path = out.with_suffix(".bom.csv")
    with args.outputs:
        atomic_write(out, deck)
        atomic_write(bom_path, bom_csv(rows))
        if getattr(args, "schematic", None):
            from avc.plots.circuits import plot_schematic
            plot_schematic(netlist, args.schematic)
    extra = {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
             for k, v in (extra or {}).items()}          # JSON has no infinity
    summary = dict(deck=str(out), bom=str(bom_path), schematic=getattr(args, "schematic", None),
                   implements=netlist.implements,
                   input=netlist.input_source, output=netlist.output_node,
                   parts=len(rows), **extra)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"wrote {out} ({netlist.implements}) and {bom_path}")
        for key, value in extra.items():
            print(f"  {key}: {value}")
    return 0


def run_pd(args):
    from avc.cli import apply_option_overrides
    from avc.circuits.pd import pd_netlist
    from avc.circuits.standard import pd_standard
    apply_option_overrides(args)
    args.outputs = _outputs(args)
    values, choices, extra = _pd_values(args), (), {}
    if args.series:
        ideal, std = values, pd_standard(values, args.series)
        values, choices = std.design, std.parts
        extra = {f"{k}_error": f"{v:+.3%}" for k, v in std.errors.items()}
        extra.update(kp_ideal=ideal.kp, kd_ideal=ideal.kd)
    extra.update(kp=values.kp, kd=values.kd, tau_s=values.tau, filter_hz=values.filter_hz)
    return _write(args, pd_netlist(values, _opamp(args)), choices, extra)


def _snapped_rlc(args, design):
    """The design with standard parts if ``--series`` was given, and its per-mode report."""
    from avc.circuits.eseries import snap_rlc
    if not args.series:
        return design, {}
    if args.series == "pot":
        raise InvalidRequestError("potentiometers apply to the PD only; use E12, E24 or E96",
                                  key="--series")
    snapped, report = snap_rlc(design, args.series)
    return snapped, {f"mode{r['mode']}": {k: f"{v:+.3%}" for k, v in r.items() if k != "mode"}
                     for r in report}


def run_rlc(args):
    from avc.cli import apply_option_overrides
    from avc.circuits.bom import part_changes
    from avc.circuits.rlc import rlc_netlist
    apply_option_overrides(args)
    args.outputs = _outputs(args, [args.fit])
    ideal = _rlc_design(args)
    design, report = _snapped_rlc(args, ideal)
    opamp, source = _opamp(args), Path(args.fit).name
    net = rlc_netlist(design, opamp, source=source)
    choices = part_changes(rlc_netlist(ideal, opamp, source=source), net, args.series) \
        if args.series else ()
    return _write(args, net, choices,
                  extra=dict(modes=len(design.modes), numerator=design.numerator, **report))


def run_loop(args):
    from avc.cli import apply_option_overrides
    from avc.circuits.bom import part_changes
    from avc.circuits.eseries import snap_pd
    from avc.circuits.loop import loop_netlist
    apply_option_overrides(args)
    args.outputs = _outputs(args, [args.fit])
    ideal, ideal_pd = _rlc_design(args), _pd_values(args)
    design, report = _snapped_rlc(args, ideal)
    values, errors = ideal_pd, {}
    if args.series:
        values, _, errors = snap_pd(ideal_pd, args.series)
    opamp, source = _opamp(args), Path(args.fit).name
    net = loop_netlist(design, values, opamp, source=source)
    choices = part_changes(loop_netlist(ideal, ideal_pd, opamp, source=source), net,
                           args.series) if args.series else ()
    extra = dict(kp=values.kp, kd=values.kd, tau_s=values.tau, filter_hz=values.filter_hz, **report,
                 **{f"{k}_error": f"{v:+.3%}" for k, v in errors.items()})
    return _write(args, net, choices, extra)


def _realisation(args):
    """The op-amp realisation asked for by ``avc netlist ppf|irc|tf``."""
    from avc.circuits.realise import irc, ppf, realise
    gbw = args.gbw_hz or None
    if args.kind == "ppf":
        if not args.filter:
            raise InvalidRequestError("give at least one --filter GAIN,F_HZ,ZETA", key="--filter")
        terms = []
        for text in args.filter:
            g, f_hz, zeta = _floats(text, "--filter", 3)
            terms.append((g, 2 * math.pi * f_hz, zeta))
        return ppf(terms, gbw_hz=gbw)
    if args.kind == "irc":
        return irc(args.gamma, args.beta, args.feedthrough)
    from avc.io.tfjson import read_tf_json
    return realise(read_tf_json(args.system), name=f"C(s) of {Path(args.system).name}",
                   gbw_hz=gbw)


def run_realisation(args):
    """Write the deck of a PPF, IRC or any C(s), standard parts and an optional ngspice check."""
    from avc.cli import apply_option_overrides
    from avc.circuits.standard import standard_parts
    apply_option_overrides(args)
    args.outputs = _outputs(args, [args.system] if args.kind == "tf" else [])
    real = _realisation(args)
    exact, choices, extra = real, (), {}
    if args.series:
        if args.series not in ("E12", "E24", "E96"):
            raise InvalidRequestError("expected E12, E24 or E96", key="--series")
        std = standard_parts(real, args.series)
        real, choices = std.realisation, std.choices
        extra["standard"] = {"series": args.series, "peak_error": f"{std.peak_error:.3%}",
                             **{s["tag"]: _shift(s) for s in std.sections}}
    extra.update(opamps=real.opamps(),
                 sections={row["tag"]: _section_text(row) for row in real.section_table()},
                 cancellation=round(real.cancellation(), 3),
                 out_of_range=[f"{n} = {v:.4g} (outside {lo:g}-{hi:g})"
                               for n, v, (lo, hi) in real.out_of_range()])
    net = real.netlist(_opamp(args))
    if args.check:
        extra["check"] = _check(net, exact, args)
    return _write(args, net, choices, extra)


def _shift(row):
    text = f"w_n {row['wn_error']:+.3%}"
    return text if row["zeta_error"] is None else text + f", zeta {row['zeta_error']:+.3%}"


def _section_text(row):
    f = row["wn_rad_s"] / (2 * math.pi)
    what = f"{row['kind']}, {row['opamps']} op-amp(s), "
    return what + (f"f_n {f:.5g} Hz, zeta {row['zeta']:.4g}" if row["zeta"] is not None
                   else f"pole {f:.5g} Hz")


def _check(net, exact, args):
    """ngspice AC of the deck against the exact C(s) (python-control), peak relative error."""
    import numpy as np

    from avc.circuits.compare import peak_relative_error
    from avc.circuits.ngspice import AC, simulate
    f_lo, f_hi = _floats(args.band, "--band", 2)
    f, v = simulate(net, [AC(f_lo, f_hi, 100)]).ac("out")
    ref = exact.response(2j * np.pi * f) if exact.target is None else \
        np.asarray(exact.target(2j * np.pi * f), complex).ravel()
    return {"band_hz": [f_lo, f_hi], "ac_peak_relative_error": f"{peak_relative_error(ref, v):.3e}",
            "opamp": net.opamp.describe()}


def run_spice(args):
    from avc.cli import apply_option_overrides
    from avc.circuits.decks import prepare_user_deck
    from avc.circuits.ngspice import AC, Tran, run_text
    apply_option_overrides(args)
    analyses = []
    if args.tran:
        analyses.append(Tran(*_floats(args.tran, "--tran", 2)))
    if args.ac:
        analyses.append(AC(*_floats(args.ac, "--ac", 2)))
    from avc.io.files import Outputs, read_bytes
    path = Path(args.deck)
    with Outputs(inputs=[path]) as outputs:
        args.output = outputs.file(args.output, "-o", (".csv",))
        args.plot = outputs.file(args.plot, "--plot", (".png",))
        text = read_bytes(path, "deck", InvalidRequestError, limit="text_bytes")
        deck = prepare_user_deck(text, path, analyses)
        node = args.node or _output_node(text.decode("latin-1"), path)
        result = run_text(deck, ascii=args.ascii)
        summary = _summarise(result, node, args)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        for plot in summary["plots"]:
            print(f"{plot['name']}: {plot['points']} points; "
                  + ", ".join(f"{k} = {v:.6g}" for k, v in plot["stats"].items()))
    return 0


def _output_node(text, path):
    for line in text.splitlines():
        if line.lower().startswith("* output:"):
            return line.split(":", 1)[1].strip()
    raise InvalidRequestError("the deck has no '* output: NODE' line; give --node", file=path)


def _summarise(result, node, args):
    import numpy as np
    from avc.io.files import atomic_write
    plots = []
    for plot in result.plots:
        if f"v({node.lower()})" not in plot.variables:
            raise InvalidRequestError(f"node {node!r} not in the results; vectors: "
                                      f"{plot.variables}", key="--node")
        vec = plot[f"v({node})"]
        if plot.complex:
            mag = np.abs(vec)
            k = int(np.argmax(mag))
            stats = dict(peak_magnitude=float(mag[k]), peak_hz=float(plot.scale[k]))
        else:
            stats = dict(final=float(vec[-1]), min=float(vec.min()), max=float(vec.max()))
        plots.append(dict(name=plot.name, points=len(vec), stats=stats))
    if args.output and args.tran:
        step = _floats(args.tran, "--tran", 2)[0]
        t, v = result.tran(node, step)
        lines = ["time_s,v_" + node] + [f"{a:.9g},{b:.9g}" for a, b in zip(t, v)]
        atomic_write(args.output, "\n".join(lines) + "\n")
    if args.plot:
        from avc.plots.circuits import plot_spice_result
        plot_spice_result(result, node, args.plot)
    return dict(deck=str(args.deck), node=node, plots=plots, csv=args.output and str(args.output),
                plot=args.plot and str(args.plot))


def _opamp_options(p):
    p.add_argument("--opamp", choices=("tl07x", "ideal"), default="tl07x",
                   help="op-amp model: behavioural TL07x-like (default) or ideal-ish")
    p.add_argument("--supply", type=within(0.1, 1e3, "a supply voltage (V)"), default=12.0,
                   help="symmetric supply (V)")
    p.add_argument("--vendor-model", metavar="PATH", help="include a vendor op-amp model file")
    p.add_argument("--vendor-subckt", metavar="NAME", help="subcircuit name in that file")
    p.add_argument("--vendor-pins", default="inp,inn,vcc,vee,out",
                   help="pin order of the vendor subcircuit")
    p.add_argument("-o", "--out", dest="output", metavar="DECK.cir", help="deck to write (.cir; required)")
    deprecated(p, "--output", "-o/--out", "output")
    p.add_argument("--schematic", metavar="PNG", help="also draw the circuit's schematic")
    p.add_argument("--json", action="store_true", help="print a JSON summary")


def _pd_options(p):
    p.add_argument("--kp", type=number, default=0.0,
                   help="proportional gain K_P (V/V); 0 drops U1, < 0 adds the inverter U1b")
    p.add_argument("--kd", type=number, default=0.0,
                   help="derivative gain K_D (s); 0 drops U2, < 0 adds the inverter U2b")
    p.add_argument("--rin", type=positive, default=10e3, help="R_in of U1 (ohm)")
    p.add_argument("--cd", type=positive, default=3.3e-9, help="C_d of U2 (F)")
    p.add_argument("--tau", type=within(1e-12, 1.0, "a time constant (s)"), default=None,
                   help="derivative filter time constant (s), as avc tune prints it: C_f = tau / R_d "
                        f"(default: a corner of {FILTER_HZ:g} Hz)")
    p.add_argument("--cf", type=positive, default=None,
                   help="C_f of U2 (F) instead of --tau; the thesis used C_f = C_d = 3.3e-9")
    deprecated(p, "--filter-hz", "--tau (s), tau = 1 / (2 pi f)", "filter_hz", type=nonnegative)
    p.set_defaults(filter_hz=None)


def _fit_options(p):
    p.add_argument("fit", help="transfer-function JSON written by 'avc fit'")
    p.add_argument("--caps", help="capacitor per mode, lowest mode first (F), "
                                  "default 5e-6 then 1e-6 (thesis)")
    p.add_argument("--rf", type=positive, default=1e3, help="adder feedback R_F (ohm)")
    p.add_argument("--numerator", choices=("full", "constant"), default="full",
                   help="realise a_i s + b_i (exact, default) or b_i only (thesis)")
    p.add_argument("--series", choices=("E12", "E24", "E96"),
                   help="standard resistors (capacitors, inductors E12); report the errors")


def _realisation_options(p):
    p.add_argument("--gbw-hz", type=float, default=None,
                   help="compensate the biquads for op-amps of this gain-bandwidth "
                        "(3e6 for the TL07x model); default: designed for ideal op-amps")
    p.add_argument("--series", choices=("E12", "E24", "E96"),
                   help="standard resistors (capacitors E12), section by section; report the "
                        "errors and the response's peak error")
    p.add_argument("--check", action="store_true",
                   help="run the deck in ngspice (AC) and report its peak error against C(s)")
    p.add_argument("--band", default="45,2000", metavar="FMIN,FMAX",
                   help="band of --check (Hz, default 45,2000)")
    _opamp_options(p)
    p.set_defaults(func=run_realisation)


def register(subparsers, common):
    net = subparsers.add_parser(
        "netlist", parents=[common],
        help="write SPICE decks of the PD, the RLC plant, the loop, PPF, IRC or any C(s)",
        description="Write a SPICE deck and a bill of materials (DECK.bom.csv).")
    kinds = net.add_subparsers(dest="kind", metavar="KIND", help="pd, rlc, loop, ppf, irc or tf (avc netlist KIND --help)")
    kinds.required = True
    pd = kinds.add_parser("pd", parents=[common], help="op-amp PD controller (Figure 73)")
    _pd_options(pd)
    pd.add_argument("--series", choices=("E12", "E24", "E96", "pot"),
                    help="snap to standard values and report the errors")
    _opamp_options(pd)
    pd.set_defaults(func=run_pd)
    rlc = kinds.add_parser("rlc", parents=[common], help="RLC equivalent of a fit (Fig. 63)")
    _fit_options(rlc)
    _opamp_options(rlc)
    rlc.set_defaults(func=run_rlc)
    loop = kinds.add_parser("loop", parents=[common], help="RLC plant + PD + disturbance")
    _fit_options(loop)
    _pd_options(loop)
    _opamp_options(loop)
    loop.set_defaults(func=run_loop)

    ppf = kinds.add_parser("ppf", parents=[common],
                           help="positive position feedback: one Tow-Thomas low-pass per filter")
    ppf.add_argument("--filter", action="append", metavar="GAIN,F_HZ,ZETA",
                     help="one filter g w^2/(s^2 + 2 zeta w s + w^2), w = 2 pi F_HZ (repeat)")
    _realisation_options(ppf)
    irc = kinds.add_parser("irc", parents=[common],
                           help="integral resonant control Gamma/(s + beta) + D")
    irc.add_argument("--gamma", type=float, required=True, help="integrator gain Gamma (1/s)")
    irc.add_argument("--beta", type=float, required=True, help="integrator pole beta > 0 (rad/s)")
    irc.add_argument("--feedthrough", type=float, default=0.0, help="feedthrough D (V/V)")
    _realisation_options(irc)
    tf = kinds.add_parser("tf", parents=[common],
                          help="any stable proper C(s) from a transfer-function JSON (num, den)")
    tf.add_argument("system", metavar="SYSTEM", help="JSON with 'num' and 'den' (as avc fit writes)")
    _realisation_options(tf)

    sp = subparsers.add_parser(
        "spice", parents=[common], help="run a deck in ngspice (batch mode)",
        description="Run DECK in ngspice -b -n; refuse .control blocks; fail on any "
                    "error or warning in ngspice's log.")
    sp.add_argument("deck", metavar="DECK", help="SPICE deck (.cir/.sp/.net) to run; only the allowed cards "
                    "and analyses are accepted (docs/limits.md), includes inlined")
    sp.add_argument("--tran", metavar="STEP,STOP", help="transient analysis")
    sp.add_argument("--ac", metavar="FSTART,FSTOP", help="AC analysis, 100 points per decade")
    sp.add_argument("--node", help="node to report (default: the deck's '* output:' line)")
    sp.add_argument("--ascii", action="store_true", help="ASCII raw file")
    sp.add_argument("-o", "--out", dest="output", metavar="CSV", help="CSV of the transient on a uniform STEP grid")
    deprecated(sp, "--output", "-o/--out", "output")
    sp.add_argument("--plot", metavar="PNG", help="figure of the results")
    sp.add_argument("--json", action="store_true", help="print a JSON summary")
    sp.set_defaults(func=run_spice)
