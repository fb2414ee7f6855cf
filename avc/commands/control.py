"""``avc margins`` and ``avc tune``: stability analysis and PD design (thesis Section 3.5)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from avc.commands import count, deprecated, frequency_band, natural, rad_s_to_hz, within
from avc.defaults import RAYLEIGH
from avc.errors import InvalidRequestError
from avc.tuning.defaults import BOUNDS, DESIGN, FAMILIES, FULL_MODEL_MODES, SETTLING_TUNING

#: fewest frequencies of an FRF used as a loop (margins between two points are guesses)
MIN_FRF_POINTS = 8
#: the values the loop's options may take (beyond them every response overflows or vanishes)
GAIN = within(-1e9, 1e9, "a gain")
KP = within(-1e9, 1e9, "a gain (V/V)")
KD = within(-1e3, 1e3, "a derivative gain (s)")
TAU = within(1e-12, 1.0, "a time constant (s)")
DELAY = within(0.0, 1.0, "a delay (s)")
RATE = within(1e-6, 1e12, "a frequency (rad/s)")
HZ = within(1e-6, 1e12, "a frequency (Hz)")
BAND = frequency_band()


def register(subparsers, common):
    p = subparsers.add_parser(
        "margins", parents=[common], help="all stability margins and sensitivity peaks of a loop",
        description="Every gain, phase and delay margin, the sensitivity peaks (Table 14) and "
                    "closed-loop stability of the unit-feedback loop K*C*G, where G is SYSTEM "
                    "(a fit JSON from 'avc fit' or an FRF CSV freq_hz,re,im) and C an optional "
                    "PD controller.")
    p.add_argument("system", metavar="SYSTEM", help="fit JSON (.json), FRF CSV (.csv) or model file (.toml)")
    p.add_argument("--gain", type=GAIN, default=1.0, help="loop gain K (default 1)")
    _model_options(p)
    _pd_options(p)
    p.add_argument("--open-loop-unstable-poles", type=natural, default=None,
                   help="right-half-plane open-loop poles of an FRF (default assumed 0)")
    p.add_argument("--json", action="store_true", help="print the result as JSON on stdout")
    p.add_argument("--plot", metavar="PNG", help="write Bode, sensitivity and Nyquist plots")
    p.set_defaults(func=run_margins)

    pd_b, d_b = BOUNDS["pd"], BOUNDS["d"]
    t = subparsers.add_parser(
        "tune", parents=[common], help="design a controller for damping under an Ms limit (as avc run)",
        description="The controller design of avc run (docs/control.md): a PD (or --controller d, ppf, "
                    "irc) for the damping of the target modes, with Ms <= --ms-max on every plant, the "
                    f"{DESIGN['delay'] * 1e6:g} us loop delay, the sampled loop, the "
                    f"{DESIGN['disturbance']:g} V step against the {DESIGN['rails']:g} V rails, signed "
                    "gains and the loop polarity (the plant times the sign of its static gain), verified "
                    "on an independent grid; the defaults are those of avc.tuning.defaults.DESIGN, as "
                    "avc.api.tune and avc run use them. SYSTEM is a fit JSON (avc fit), a model file "
                    "(the plants avc run designs for: the full model, and for thesis_plate the three "
                    "diagnosed prototypes, with the analog loop) or an FRF CSV. Frequency data, or "
                    "--band/--wc-max-hz/--v-max, select the PD settling tuning instead "
                    "(tune_pd: the decay of the band's modes, Nyquist stability on data).")
    t.add_argument("system", metavar="SYSTEM", help="fit JSON (.json), FRF CSV (.csv) or model file (.toml)")
    _model_options(t)
    t.add_argument("--gain", type=GAIN, default=1.0,
                   help="multiply the plant by K (default 1); the design then takes the loop polarity "
                        "(its static gain made positive), so --gain -1 on a plant of negative static gain "
                        "designs the same controller as without it")
    t.add_argument("--controller", choices=(*FAMILIES, "h2"), default=None,
                   help=f"the law designed (default {DESIGN['controller']}; h2: the H2/LQG sweep on the modal "
                        "model under the same limits, as avc run's; docs/control.md states each law and its sign "
                        "convention)")
    t.add_argument("--tradeoff", type=count, default=None, metavar="N",
                   help="the PD trade-off curve of avc run instead of one design: the PD on the full model at N "
                        "Ms limits from 1.2 to 12 and --ms-max, with every limit and with Ms and stability "
                        "only (run.tradeoff_points; default: no curve)")
    t.add_argument("--target-modes", default=None, metavar="2,3",
                   help="target modes, numbered among the modes the actuator-sensor pair sees (default "
                        f"{','.join(map(str, DESIGN['target_modes']))})")
    t.add_argument("--ts", type=within(0.0, 1.0, "a time step (s)"), default=DESIGN["ts"],
                   help=f"sampled-loop time step (s, default {DESIGN['ts']:g}; 0: no sampled loop)")
    t.add_argument("--objective", choices=("damping", "peak", "decay", "settling"), default=None,
                   help="damping of the target modes (default), their peak attenuation, their decay rate, or "
                        "the shortest settling time of --settling-signal (a bisection of damping designs "
                        "under a settling limit); the settling tuning: decay (default; frequency data: the "
                        "band's peak of y/d) or peak")
    t.add_argument("--ms-max", type=within(1.0, 100.0, "an Ms limit"), default=DESIGN["ms_max"],
                   help=f"sensitivity limit on every plant (default {DESIGN['ms_max']:g})")
    t.add_argument("--kp-min", type=KP, default=None,
                   help=f"lowest Kp (default {pd_b['kp'][0]:g}; the settling tuning: {SETTLING_TUNING['kp_bounds'][0]:g})")
    t.add_argument("--kp-max", type=KP, default=None,
                   help=f"highest Kp (default {pd_b['kp'][1]:g}; the settling tuning: {SETTLING_TUNING['kp_bounds'][1]:g})")
    t.add_argument("--kd-min", type=KD, default=None,
                   help=f"lowest Kd in s (default {d_b['kd'][0]:g}; the settling tuning: {SETTLING_TUNING['kd_bounds'][0]:g})")
    t.add_argument("--kd-max", type=KD, default=None,
                   help=f"highest Kd in s (default {d_b['kd'][1]:g}; the settling tuning: {SETTLING_TUNING['kd_bounds'][1]:g})")
    t.add_argument("--tau", type=TAU, default=None,
                   help="a fixed derivative filter time constant (s) instead of a designed one")
    t.add_argument("--tau-min", type=TAU, default=None,
                   help=f"design tau from this (s; default {pd_b['tau'][0]:g}; the settling tuning: "
                        f"{SETTLING_TUNING['tau'][0]:g})")
    t.add_argument("--tau-max", type=TAU, default=None,
                   help=f"design tau up to this (s; default {pd_b['tau'][1]:g}; the settling tuning: "
                        f"{SETTLING_TUNING['tau'][1]:g})")
    t.add_argument("--delay", type=DELAY, default=None,
                   help=f"loop delay (s; default {DESIGN['delay']:g}, as a Pade approximant of order "
                        f"{DESIGN['pade_order']} in the eigenvalues; the same in the settling tuning)")
    t.add_argument("--disturbance", type=within(-1e6, 1e6, "a voltage (V)"), default=None,
                   help=f"step disturbance on the actuator (V; default {DESIGN['disturbance']:g}, the peak "
                        f"|u + d| held within the {DESIGN['rails']:g} V rails; in the settling tuning within "
                        "--v-max)")
    t.add_argument("--starts", type=count, default=DESIGN["starts"],
                   help=f"local solves (default {DESIGN['starts']}, as avc run's run.starts)")
    t.add_argument("--scan", type=natural, default=DESIGN["scan"],
                   help=f"points of the scan the starts come from (default {DESIGN['scan']}, run.scan)")
    t.add_argument("--no-prototypes", action="store_true",
                   help="a model file as SYSTEM: design for the full model alone, not also for the diagnosed "
                        "prototypes (avc run's run.prototypes=0)")
    st = t.add_argument_group("settling time after the step disturbance, in the sampled loop (docs/control.md)")
    st.add_argument("--settling-max", type=within(1e-6, 1e3, "a settling time (s)"), default=None,
                    help="the designed loop settles within this time (s; default: no limit)")
    st.add_argument("--settling-signal", default=None, metavar="NAME",
                    help=f"the signal that settles (default {DESIGN['settling_signal']}): sensor, command or "
                         "actuator (V), a probe output of a model file such as tip_uz (m), or modal (ln 50 "
                         "over the target modes' slowest decay)")
    st.add_argument("--settling-band", type=within(0.0, 1e6, "a band"), default=None,
                    help="half-width of the band, in the signal's unit (default 70 mV for the sensor, 2 %% of "
                         "the open loop's largest deviation for a probe output)")
    g = t.add_argument_group("the PD settling tuning (selected by frequency data or by one of these; "
                             "avc.api.tune_settling with avc.tuning.defaults.SETTLING_TUNING: a tuned derivative "
                             "filter, the loop delay, |W T| < 1 with avc.api.uncertainty_weight)")
    g.add_argument("--v-max", type=within(1e-6, 1e6, "a voltage (V)"), default=None,
                   help="peak actuator voltage (V) for the step disturbance (default: no limit)")
    g.add_argument("--wc-max-hz", type=HZ, default=None, metavar="F",
                   help="gain crossover limit (Hz; default: none): |L| < 1 above it")
    g.add_argument("--band", type=BAND, default=None, metavar="FMIN,FMAX",
                   help="frequency band of the modes whose decay is maximised (Hz; default: 0.8 x mode 2 "
                        "to 1.2 x mode 3 of the plant, its oscillatory poles or the peaks of frequency data "
                        "(avc.api.settling_band); every mode when it has fewer)")
    deprecated(g, "--wc-max", "--wc-max-hz (Hz)", "wc_max_hz", rad_s_to_hz, type=RATE)
    deprecated(g, "--band-min", "--band FMIN,FMAX (Hz)", "band_min_hz", rad_s_to_hz, type=RATE)
    deprecated(g, "--band-max", "--band FMIN,FMAX (Hz)", "band_max_hz", rad_s_to_hz, type=RATE)
    t.set_defaults(band_min_hz=None, band_max_hz=None)
    t.add_argument("--json", action="store_true", help="print the result as JSON on stdout")
    t.add_argument("--plot", metavar="PNG", help="write the closed-loop response plot")
    t.set_defaults(func=run_tune)


def _model_options(p):
    g = p.add_argument_group("model file as SYSTEM (the plant of a piezoelectric model, modal state space)")
    g.add_argument("--input", default=None, help="driven electrode (default: the first actuator)")
    g.add_argument("--output", default=None, help="sensor electrode or probe output, e.g. tip_uz "
                                                  "(default: the first sensor)")
    g.add_argument("--rayleigh", default=",".join(f"{c:g}" for c in RAYLEIGH), metavar="A,B",
                   help="Rayleigh damping alpha,beta (default Table 11: %(default)s)")
    g.add_argument("--modes", type=count, default=FULL_MODEL_MODES,
                   help=f"modes of the modal state space, with the static correction of the others "
                        f"(default {FULL_MODEL_MODES}, the full model of the design and of avc run)")
    g.add_argument("--electrodes", choices=("open", "short", "thesis"), default="open",
                   help="electrical condition of the other electrodes")


def _pd_options(p):
    p.add_argument("--kp", type=KP, default=None,
                   help="controller proportional gain (default: no controller, the plant alone; 0 with --kd)")
    p.add_argument("--kd", type=KD, default=None, help="controller derivative gain (s; default 0)")
    p.add_argument("--tau", type=TAU, default=None, help="derivative filter (s; default: none, ideal)")
    p.add_argument("--delay", type=DELAY, default=0.0,
                   help=f"loop delay (s; default 0: none; the designs' is {DESIGN['delay']:g})")


def load_system(path, args=None):
    """A fit JSON (TransferFunction), an FRF CSV (FrequencyResponseData) or, for a model file,
    the modal state space (``args.modes`` modes with static correction) of its plant."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".json":
        from avc.io.tfjson import read_tf_json
        return read_tf_json(path)
    if suffix in (".csv", ".uff", ".unv"):
        from avc.io.frf import read_frf
        frd = read_frf(path)
        if len(frd.omega) < MIN_FRF_POINTS:
            raise InvalidRequestError(f"{len(frd.omega)} frequencies: a loop read from an FRF needs at "
                                      f"least {MIN_FRF_POINTS}", file=path)
        return frd
    if suffix == ".toml":
        return _model_plant(path, args)
    raise InvalidRequestError(f"unknown SYSTEM type {suffix or '(no suffix)'!r}; expected a fit "
                              "JSON (.json) or an FRF CSV (.csv)", file=path)


def _model_plant(path, args):
    from avc.cli import split_overrides
    from avc.cuf.structure import load_structure
    from avc.commands.systems import parse_rayleigh
    from avc.systems.plant import PiezoPlant
    rayleigh = parse_rayleigh(args.rayleigh)
    s = load_structure(path, split_overrides(args.overrides))
    plant = PiezoPlant(s, inputs=[args.input] if args.input else None, electrodes=args.electrodes,
                       rayleigh=rayleigh)
    output = args.output or (plant.sensors[0] if plant.sensors else None)
    if output is None:
        raise InvalidRequestError("the model has no sensor electrode: name an --output", file=path)
    return plant.select(plant.part.inputs[:1], [output]).to_statespace(n_modes=args.modes)


def _apply_overrides(args):
    """``--set`` sets model keys for a model file, the command's own options otherwise."""
    if Path(args.system).suffix.lower() != ".toml":
        from avc.cli import apply_option_overrides
        apply_option_overrides(args)


def build_loop(system, gain=1.0, kp=None, kd=None, tau=None, delay=0.0):
    """``K C G`` as a python-control system, or a protocol object with an exact delay."""
    import control
    from avc.tuning.pd import PDController
    from avc.tuning.verify import ControlledLoop
    if kp is None and kd is None and delay == 0:
        return gain * system
    pd = PDController(gain * (kp or 0.0), gain * (kd or 0.0), tau, delay)
    if delay == 0 and not isinstance(system, control.FrequencyResponseData):
        return control.series(pd.transfer_function(), system)
    if isinstance(system, control.FrequencyResponseData):
        from avc.io.frf import frd_arrays
        _, data = frd_arrays(system)
        return control.FrequencyResponseData(pd.response(system.omega) * data,
                                             system.omega)
    return ControlledLoop(system, pd)


def run_margins(args) -> int:
    from avc.analysis import allmargin, sensitivity_peaks
    from avc.analysis.response import LoopResponse

    from avc.io.files import Outputs
    _apply_overrides(args)
    with Outputs(inputs=[args.system]) as out:
        plot = out.file(args.plot, "--plot", (".png",))
        system = load_system(args.system, args)
        loop = LoopResponse(build_loop(system, args.gain, args.kp, args.kd, args.tau, args.delay),
                            args.open_loop_unstable_poles)
        m = allmargin(loop)
        s = sensitivity_peaks(loop)
        if plot:
            from avc.plots.control import plot_margins
            plot_margins(loop, m, s, plot)
    if args.json:
        print(json.dumps({"margins": m.to_dict(), "sensitivity": s.to_dict()}, indent=2))
    else:
        print(_margins_text(args.system, m, s))
    if not m.stable:
        print(f"avc margins: the closed loop is unstable ({m.closed_loop_unstable_poles} pole(s) "
              "in the right half-plane): exit status 3", file=sys.stderr)
        return 3
    return 0


def _headline(name, value, freq, unit, scale=1.0):
    """``name value unit at w rad/s``: the crossover of the table the headline comes from."""
    if not np.isfinite(value):
        return f"{name} inf (no {'phase' if name == 'gain margin' else 'gain'} crossover)"
    text = f"{name} {value * scale:.4g}{unit}"
    if name == "gain margin":
        text += f" ({20 * _log10(value):.2f} dB)"
    return text + f" at {freq:.6g} rad/s ({freq / (2 * np.pi):.5g} Hz)"


def _margins_text(source, m, s) -> str:
    lines = [f"{source}: closed loop {'STABLE' if m.stable else 'UNSTABLE'} "
             f"({m.stability_method}; open-loop RHP poles {m.open_loop_unstable_poles}, "
             f"clockwise encirclements {m.encirclements}, closed-loop RHP poles "
             f"{m.closed_loop_unstable_poles})",
             "nearest to instability: " + ";  ".join((
                 _headline("gain margin", m.gm, m.gm_frequency, ""),
                 _headline("phase margin", m.pm, m.pm_frequency, " deg"),
                 _headline("delay margin", m.dm, m.dm_frequency, " us", 1e6)))]
    if not m.stable:
        lines.append("the loop is unstable: these are the crossings nearest to -1, not margins "
                     "of a stable loop")
    hz = 1 / (2 * np.pi)
    lines.append(f"{'gain crossover (rad/s)':>24} {'(Hz)':>11} {'PM (deg)':>10} {'DM (us)':>10}")
    for w, pm, dm in zip(m.pm_frequencies, m.phase_margins, m.delay_margins):
        lines.append(f"{w:>24.6g} {w * hz:>11.5g} {pm:>10.2f} {dm * 1e6:>10.1f}")
    lines.append(f"{'phase crossover (rad/s)':>24} {'(Hz)':>11} {'GM':>10} {'GM (dB)':>10}")
    for w, gm in zip(m.gm_frequencies, m.gain_margins):
        lines.append(f"{w:>24.6g} {w * hz:>11.5g} {gm:>10.4g} {20 * _log10(gm):>10.2f}")
    lines.append(f"{'|S| peak (rad/s)':>24} {'(Hz)':>11} {'dB':>10} {'1/M':>10}")
    for p in s.peaks:
        lines.append(f"{p.w_rad_s:>24.6g} {p.w_rad_s * hz:>11.5g} {p.dB:>10.2f} {p.radius:>10.3f}")
    lines.append(f"Ms = {s.Ms:.4g} ({20 * _log10(s.Ms):.2f} dB) at {s.w_ms:.6g} rad/s ({s.w_ms * hz:.5g} Hz);  "
                 f"Mt = {s.Mt:.4g} at {s.w_mt:.6g} rad/s ({s.w_mt * hz:.5g} Hz)")
    lines += [f"warning: {w}" for w in m.warnings + s.warnings]
    return "\n".join(lines)


def _log10(x):
    import math
    return math.log10(x) if x > 0 else float("-inf")


def _settling_tuning(args, system) -> bool:
    """Whether ``avc tune`` runs the PD settling tuning: frequency data, or one of its own options,
    and no ``--controller``."""
    import control
    legacy = _settling_options(args)
    if args.controller is not None:
        if legacy:
            raise InvalidRequestError(f"{', '.join(legacy)} belong to the PD settling tuning; the design limits "
                                      f"the actuator with the {DESIGN['rails']:g} V rails and targets modes",
                                      key=legacy[0])
        if isinstance(system, control.FrequencyResponseData):
            raise InvalidRequestError("the damping design needs a rational plant (its closed-loop eigenvalues): "
                                      "fit the FRF first (avc fit) or give the model file", file=args.system)
        return False
    return bool(legacy) or isinstance(system, control.FrequencyResponseData)


def _settling_options(args) -> list:
    """The options of the PD settling tuning that were given: ``--band`` (Hz; from the deprecated
    ``--band-min``/``--band-max`` in rad/s, converted when parsed), ``--wc-max-hz``, ``--v-max``."""
    lo, hi = args.band_min_hz, args.band_max_hz
    if lo is not None or hi is not None:
        if args.band is not None:
            raise InvalidRequestError("give the band once: --band FMIN,FMAX (Hz), not also the deprecated "
                                      "--band-min/--band-max", key="--band")
        if lo is None or hi is None:
            raise InvalidRequestError("give both --band-min and --band-max (or --band FMIN,FMAX in Hz)",
                                      key="--band-min")
        if not lo < hi:
            raise InvalidRequestError(f"expected --band-min below --band-max, got {2 * np.pi * lo:g} and "
                                      f"{2 * np.pi * hi:g} rad/s", key="--band-min")
        args.band, args.band_min_hz, args.band_max_hz = (lo, hi), None, None
    return [o for o, v in (("--v-max", args.v_max), ("--wc-max-hz", args.wc_max_hz), ("--band", args.band))
            if v is not None]


def settling_tuning_options(args) -> dict:
    """The settling tuning's options ``avc tune`` was given (the rest are
    :data:`avc.tuning.defaults.SETTLING_TUNING`'s, as :func:`avc.api.tune_settling` has them)."""
    opt = {"ms_max": args.ms_max}
    lo_kp, hi_kp = SETTLING_TUNING["kp_bounds"]
    lo_kd, hi_kd = SETTLING_TUNING["kd_bounds"]
    if args.kp_min is not None or args.kp_max is not None:
        opt["kp_bounds"] = (lo_kp if args.kp_min is None else args.kp_min, hi_kp if args.kp_max is None else args.kp_max)
    if args.kd_min is not None or args.kd_max is not None:
        opt["kd_bounds"] = (lo_kd if args.kd_min is None else args.kd_min, hi_kd if args.kd_max is None else args.kd_max)
    if args.tau is not None:
        if args.tau_min is not None or args.tau_max is not None:
            raise InvalidRequestError("give --tau, or --tau-min and --tau-max", key="--tau")
        opt["tau"] = args.tau
    elif args.tau_min is not None or args.tau_max is not None:
        lo, hi = SETTLING_TUNING["tau"]
        opt["tau"] = (lo if args.tau_min is None else args.tau_min, hi if args.tau_max is None else args.tau_max)
        if not opt["tau"][0] < opt["tau"][1]:
            raise InvalidRequestError(f"expected --tau-min below --tau-max, got {opt['tau'][0]:g} and "
                                      f"{opt['tau'][1]:g} s", key="--tau-min")
    for name in ("delay", "disturbance", "objective", "v_max"):
        if getattr(args, name) is not None:
            opt[name] = getattr(args, name)
    if args.band is not None:
        opt["band"] = tuple(2 * np.pi * f for f in args.band)
    if args.wc_max_hz is not None:
        opt["wc_max"] = 2 * np.pi * args.wc_max_hz
    return opt


def run_tune(args) -> int:
    from avc import api
    from avc.io.files import Outputs

    _apply_overrides(args)
    if args.gain == 0:
        raise InvalidRequestError("a loop gain of 0 leaves nothing to tune", key="--gain")
    if args.no_prototypes and Path(args.system).suffix.lower() != ".toml":
        raise InvalidRequestError("the diagnosed prototypes join only the design for a model file (.toml) as "
                                  "SYSTEM; a fit JSON or FRF is designed for alone", key="--no-prototypes")
    if Path(args.system).suffix.lower() == ".toml" and args.controller is None and not _settling_options(args):
        return _run_design(args, None)
    system = load_system(args.system, args)
    if not _settling_tuning(args, system):
        return _run_design(args, system)
    if args.objective in ("damping", "settling") or args.target_modes is not None:
        raise InvalidRequestError("the damping and settling objectives and target modes belong to the design (not "
                                  "the PD settling tuning of frequency data or --band/--wc-max-hz/--v-max)",
                                  key="--objective")
    own = [o for o, v in (("--settling-max", args.settling_max), ("--settling-signal", args.settling_signal),
                          ("--settling-band", args.settling_band)) if v is not None]
    if own:
        raise InvalidRequestError(f"{own[0]} belongs to the design (docs/control.md), not the PD settling tuning of "
                                  "frequency data or --band/--wc-max-hz/--v-max", key=own[0])
    options = settling_tuning_options(args)
    with Outputs(inputs=[args.system]) as out:
        plot = out.file(args.plot, "--plot", (".png",))
        system = args.gain * system
        r = api.tune_settling(system, **options)
        if plot:
            from avc.plots.control import plot_closed_loop_bode, plot_disturbance_response
            if isinstance(r.checks[0].stable_eigenvalues, bool):
                plot_disturbance_response(system, r.controller, plot, amplitude=options.get(
                    "disturbance", SETTLING_TUNING["disturbance"]))
            else:
                plot_closed_loop_bode(system, {"tuned PD": r.controller}, plot)
    if args.json:
        print(json.dumps(r.to_dict(), indent=2, default=float))
    else:
        print(_tune_text(args.system, r))
        dc = _static_gain(system)
        if dc < 0:
            print(f"note: the plant's static gain is {dc:.4g}: the loop u = -C y is positive feedback "
                  "at low frequency (pass --gain -1 to tune the other polarity)")
    return 0


def _target_modes(text):
    try:
        modes = tuple(int(x) for x in str(text).split(","))
    except ValueError:
        raise InvalidRequestError(f"expected mode numbers like 2,3, got {text!r}", key="--target-modes") from None
    if not modes or min(modes) < 1:
        raise InvalidRequestError(f"mode numbers start at 1, got {text!r}", key="--target-modes")
    return modes


def design_options(args) -> dict:
    """The design options ``avc tune`` was given (the rest are :data:`avc.tuning.defaults.DESIGN`'s)."""
    controller = args.controller or DESIGN["controller"]
    options = {"controller": controller, "ms_max": args.ms_max, "ts": args.ts or None, "starts": args.starts,
               "scan": args.scan}
    for name in ("objective", "delay", "disturbance", "settling_max", "settling_signal", "settling_band"):
        if getattr(args, name) is not None:
            options[name] = getattr(args, name)
    if args.target_modes is not None:
        options["target_modes"] = _target_modes(args.target_modes)
    bounds = {}
    if controller in ("pd", "d"):
        own = BOUNDS[controller]
        for name, lo, hi in (("kp", args.kp_min, args.kp_max), ("kd", args.kd_min, args.kd_max)):
            if (lo is not None or hi is not None) and name in own:
                bounds[name] = (own[name][0] if lo is None else lo, own[name][1] if hi is None else hi)
        if args.controller == "d" and (args.kp_min is not None or args.kp_max is not None):
            raise InvalidRequestError("the D controller has no Kp", key="--kp-min")
        if args.tau is not None or args.tau_min is not None or args.tau_max is not None:
            if args.tau is not None and (args.tau_min is not None or args.tau_max is not None):
                raise InvalidRequestError("give --tau, or --tau-min and --tau-max", key="--tau")
            lo = args.tau if args.tau is not None else (own["tau"][0] if args.tau_min is None else args.tau_min)
            hi = args.tau if args.tau is not None else (own["tau"][1] if args.tau_max is None else args.tau_max)
            bounds["tau"] = (lo, hi * (1 + 1e-9) if hi == lo else hi)
    elif any(x is not None for x in (args.kp_min, args.kp_max, args.kd_min, args.kd_max, args.tau,
                                     args.tau_min, args.tau_max)):
        raise InvalidRequestError(f"gain bounds --kp/--kd/--tau are for the pd and d controllers, not "
                                  f"{controller}", key="--controller")
    options["bounds"] = bounds
    return options


def _model_design_plants(args):
    """The plants ``avc run`` designs for, from a model file: the full model (``--modes`` modes with
    the static correction) and, for the model the prototypes were diagnosed for with the default
    channels and damping, the diagnosed prototypes (unless ``--no-prototypes``); the analog loop's
    factor."""
    from avc import api
    from avc.cli import split_overrides
    from avc.commands.systems import parse_rayleigh
    model = api.build(args.system, split_overrides(args.overrides))
    rayleigh = parse_rayleigh(args.rayleigh)
    default = args.input is None and args.output is None and args.electrodes == "open" \
        and tuple(rayleigh) == tuple(api.RAYLEIGH) and not args.no_prototypes
    from avc.tuning.plants import scaled
    from avc.tuning.settling import LOOP_SIGNALS
    signal = args.settling_signal
    plants = api.design_plants(model, use_prototypes="auto" if default else False, n_modes=args.modes,
                               rayleigh=rayleigh, input=args.input, output=args.output, electrodes=args.electrodes,
                               signals=() if signal in (None, "modal", *LOOP_SIGNALS) else (signal,))
    if args.gain != 1.0:
        plants.plants = [scaled(p, args.gain) for p in plants.plants]
    return plants


def _run_design(args, system) -> int:
    """:func:`avc.api.tune` on the plant (``system``; ``None``: the model file's design plants), the
    design defaults otherwise."""
    from avc import api
    from avc.io.files import Outputs
    options = design_options(args)
    if args.tradeoff is not None and options["controller"] != "pd":
        raise InvalidRequestError("the trade-off curve is the PD's", key="--tradeoff")
    with Outputs(inputs=[args.system]) as out:
        plot = out.file(args.plot, "--plot", (".png",))
        if system is None:
            plants = _model_design_plants(args)
        else:
            plants = api.DesignPlants([args.gain * system], [Path(args.system).name])
        if args.tradeoff is not None:
            return _run_tradeoff(args, plants, options, plot)
        if options["controller"] == "h2":
            r = api.h2_design(plants, **options)
            if r is None:
                raise InvalidRequestError("no design of the H2 sweep meets the limits (Ms, stability of every "
                                          "loop, the rails)", key="--controller")
        else:
            r = api.tune(plants, **options)
        if plot:
            from avc.plots.control import plot_closed_loop_bode
            loop = api.loop_plant(plants.plants[0]) if DESIGN["polarity"] == "loop" else plants.plants[0]
            plot_closed_loop_bode(loop, {r.to_dict()["law"]: r.controller}, plot)
    if args.json:
        print(json.dumps(r.to_dict(), indent=2, default=float))
    else:
        print(_design_text(args.system, r))
    return 0


def _run_tradeoff(args, plants, options, plot) -> int:
    """``avc tune --tradeoff N``: :func:`avc.api.pd_tradeoff`, a table per curve (and its figure)."""
    from avc import api
    options = {k: v for k, v in options.items() if k not in ("controller", "starts", "scan")}
    curves = api.pd_tradeoff(plants, args.tradeoff, **options)
    if plot:
        from avc.plots.control import plot_tradeoff
        plot_tradeoff({k: [(ms, z) for _, ms, z, _ in c.points()] for k, c in curves.items()}, {}, plot,
                      f"PD on the full model ({Path(args.system).name})")
    if args.json:
        print(json.dumps({k: c.to_dict() for k, c in curves.items()}, indent=2, default=float))
        return 0
    lines = [f"{args.system}: the PD on the full model at each Ms limit"]
    for name, c in curves.items():
        lines += [f"{name}:", f"{'Ms limit':>9} {'Ms':>7} {'worst zeta':>11}  law"]
        for m, ms, z, ctrl in c.points():
            lines.append(f"{m:>9.3g} {ms:>7.4g} {1e3 * z:>8.3f}e-3  {api.describe_controller(ctrl)}")
        lines += [f"{m:>9.3g}  {msg}" for m, msg in c.notes()]
    print("\n".join(lines))
    return 0


def _design_text(source, r) -> str:
    d = r.to_dict()
    lines = [f"{source}: {d['law']}",
             f"{r.objective} design: worst target damping {1e3 * r.worst_zeta:.3f}e-3, Ms {r.worst_ms:.4g}; "
             f"IPOPT {r.status}; active: {', '.join(r.active) or 'none'}"]
    for c in r.checks:
        lines += [f"{c.name}: Ms {c.Ms:.4g} at {c.w_ms:.6g} rad/s ({c.w_ms / 2 / np.pi:.6g} Hz)",
                  f"{'mode (Hz)':>10} {'zeta open':>10} {'zeta':>10} {'f (Hz)':>10} {'zeta sampled':>13} "
                  f"{'peak (dB)':>10}"]
        for m in c.modes:
            sampled = "-" if m.zeta_sampled is None else f"{1e3 * m.zeta_sampled:.3f}e-3"
            lines.append(f"{m.f_open:>10.1f} {1e3 * m.zeta_open:>8.3f}e-3 {1e3 * m.zeta:>8.3f}e-3 {m.f:>10.1f} "
                         f"{sampled:>13} {m.peak_dB:>10.2f}")
        lines.append(f"stable: continuous {c.stable_continuous}, sampled {c.stable_sampled}"
                     + ("" if c.radius is None else f" (largest |z| {c.radius:.6f})")
                     + ("" if c.analog_abscissa is None else f", analog {c.stable_analog}")
                     + ("" if c.peak_actuator is None else f"; peak |u + d| {c.peak_actuator:.3g} V"))
        if c.settling is not None:
            st = c.settling
            lines.append(f"settling of {st.signal} within {st.band:.3g} of its final value {st.final:.4g}: "
                         + (f"{1e3 * st.time:.4g} ms" if np.isfinite(st.time) else "not settled within the record"))
    return "\n".join(lines)


def _static_gain(system) -> float:
    """Static gain of a python-control system; for frequency data, the real part at the lowest
    frequency."""
    import control
    if isinstance(system, control.FrequencyResponseData):
        from avc.io.frf import frd_arrays
        freq_hz, data = frd_arrays(system)
        return float(data[freq_hz.argmin()].real)
    return float(np.real(control.dcgain(system)))


def _tune_text(source, r) -> str:
    c = r.controller
    filt = "ideal derivative" if c.tau is None else f"tau = {c.tau:.4g} s"
    lines = [f"{source}: Kp = {c.kp:.6g}, Kd = {c.kd:.6g} s ({filt}, delay {c.delay:g} s)"]
    if r.decay_rate is not None:
        lines.append(f"slowest decay in {r.band[0] / (2 * np.pi):.5g}-{r.band[1] / (2 * np.pi):.5g} Hz "
                     f"({r.band[0]:.5g}-{r.band[1]:.5g} rad/s): "
                     f"{r.decay_rate:.4g} 1/s (2 % modal settling {1e3 * r.settling_time:.3g} ms)")
    lines.append(f"band peak of |y/d| relative to the open loop: {r.band_peak:.4g}")
    lines.append(f"active: {', '.join(r.active) or 'none'}")
    for ch in r.checks:
        how = "eigenvalues and Nyquist" if ch.stable_eigenvalues else "Nyquist, open loop assumed stable"
        lines.append(f"check: Ms = {ch.Ms:.4g} at {ch.w_ms:.6g} rad/s ({ch.w_ms / (2 * np.pi):.5g} Hz), "
                     f"stable ({how})")
    return "\n".join(lines)
