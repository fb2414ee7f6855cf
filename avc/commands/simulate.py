"""``avc simulate``: the full model (or its modal reduction) in the sampled PD loop (Section 3.6.3)."""

from __future__ import annotations

import json
import sys

import numpy as np

from avc.commands import count, deprecated, number, within
from avc.errors import InvalidRequestError


def register(subparsers, common):
    from avc import defaults as d
    p = subparsers.add_parser(
        "simulate", parents=[common], help="time simulation of a model in the sampled PD loop (HHT-alpha)",
        description="Step disturbance on the actuator voltage, the model in the sampled PD loop with the "
                    "defaults of avc run and avc.api.simulate (the same functions): the PD (with its filter "
                    "--tau) discretised by Tustin's rule, the sensor read with positive polarity, saturation "
                    "at the op-amp rails; the modal path or the full model by HHT-alpha. Writes "
                    "time_s,sensor_V,tip_m,actuator_V.")
    p.add_argument("model", metavar="MODEL", help="model file (TOML) with an actuator and a sensor electrode")
    p.add_argument("--controller", choices=("none", "p", "d", "pd"), default="pd",
                   help="control law: none (open loop), p (--kp only), d (--kd only) or pd (default)")
    p.add_argument("--kp", type=within(-1e9, 1e9, "a gain (V/V)"), default=0.0, help="proportional gain (V/V)")
    p.add_argument("--kd", type=within(-1e3, 1e3, "a derivative gain (s)"), default=0.0,
                   help="derivative gain (V s/V)")
    p.add_argument("--tau", type=within(1e-12, 1.0, "a time constant (s)"), default=None,
                   help="derivative filter time constant (s), as avc tune prints it: C(s) = Kp + Kd s / "
                        "(1 + tau s) (default: none, an ideal derivative)")
    p.add_argument("--law", choices=("tustin", "backward", "thesis"), default=d.LAW,
                   help="tustin (default, as avc run and the design's sampled loop): the PD with its filter "
                        "discretised by Tustin's rule; backward: the textbook backward difference with the "
                        "sensor low-pass at 1/(2 pi tau); thesis: eq. 3.17 as printed")
    p.add_argument("--polarity", choices=("positive", "raw"), default=d.POLARITY,
                   help="read the sensor with the sign that makes its static gain from the actuator positive "
                        f"(default {d.POLARITY}: u = -C y is then negative feedback) or as the model gives it")
    p.add_argument("--step-volts", type=within(-1e3, 1e3, "a voltage (V)"), default=d.STEP_VOLTS,
                   help=f"disturbance step on the actuator (V, default {d.STEP_VOLTS:g})")
    p.add_argument("--duration", type=number, default=d.SIM_STEPS * d.SAMPLE_S,
                   help=f"simulated time (s, default {d.SIM_STEPS * d.SAMPLE_S:g}: {d.SIM_STEPS:,} samples)")
    p.add_argument("--dt", type=number, default=d.SAMPLE_S, help=f"sample time (s, default {d.SAMPLE_S:g})")
    p.add_argument("--method", choices=("modal", "full"), default=d.SIM_METHOD,
                   help=f"modal (default): --modes modes with a static correction, ZOH-exact; full: the "
                        "whole model by HHT-alpha (slower)")
    p.add_argument("--modes", type=count, default=d.SIM_MODES,
                   help=f"modes of the modal path (default {d.SIM_MODES})")
    p.add_argument("--alpha", type=number, default=0.0, help="HHT alpha of the full method (0 = Newmark)")
    p.add_argument("--rayleigh", default=",".join(f"{c:g}" for c in d.RAYLEIGH), metavar="A,B",
                   help="Rayleigh damping alpha_M,beta_K (default Table 11: %(default)s)")
    p.add_argument("-o", "--out", dest="output", metavar="CSV", help="write the records")
    deprecated(p, "--output", "-o/--out", "output")
    p.add_argument("--plot", metavar="PNG", help="plot sensor voltage and tip displacement (Figure 92)")
    p.add_argument("--json", action="store_true", help="print a JSON summary")
    p.set_defaults(func=run_simulate)


#: time of one full-order step per DOF: 2.0 ms for the 5733 DOFs of thesis_plate (docs/benchmarks.md)
_SECONDS_PER_DOF_STEP = 2.0e-3 / 5733


def run_simulate(args) -> int:
    from avc import api
    from avc.cli import split_overrides
    from avc.commands.systems import parse_rayleigh
    from avc.io import limits
    from avc.io.files import Outputs, atomic_write
    from avc.tuning import PDController
    if args.duration <= 0 or args.dt <= 0 or args.duration < 10 * args.dt:
        raise InvalidRequestError("need --duration >= 10 --dt > 0", key="--duration")
    if not 0 <= args.alpha <= 1 / 3:
        raise InvalidRequestError(f"HHT alpha must lie in [0, 1/3], got {args.alpha:g}", key="--alpha")
    n = int(round(args.duration / args.dt))
    limits.check("steps", n, f"--duration {args.duration:g} at --dt {args.dt:g}", key="--duration/--dt")
    if args.method == "modal":
        limits.check("modes", args.modes, "the modal path", key="--modes")
    rayleigh = parse_rayleigh(args.rayleigh)
    kp = args.kp if args.controller in ("p", "pd") else 0.0
    kd = args.kd if args.controller in ("d", "pd") else 0.0
    controller = None if args.controller == "none" else PDController(kp, kd, args.tau if kd else None)
    with Outputs(inputs=[args.model]) as out:
        output = out.file(args.output, "-o", (".csv",))
        plot = out.file(args.plot, "--plot", (".png",))
        model = api.build(args.model, split_overrides(args.overrides))
        s = model.structure
        sampled = api.sampled_plant(model, args.method, args.dt, args.modes, rayleigh, args.polarity, args.alpha)
        if args.method == "full" and n * s.n_dofs * _SECONDS_PER_DOF_STEP > 60:
            print(f"avc simulate: {n:,} steps of the full model ({s.n_dofs:,} DOFs) take about "
                  f"{n * s.n_dofs * _SECONDS_PER_DOF_STEP / 60:.0f} min (--method modal is much faster)",
                  file=sys.stderr, flush=True)
        sim = api.simulate(sampled, controller, n, args.step_volts, args.law)
        if output:
            cols = sim.columns()
            rows = np.column_stack([cols[k] for k in ("time_s", "sensor_V", "tip_m", "actuator_V")])
            lines = ["time_s,sensor_V,tip_m,actuator_V"] + [",".join(f"{v:.10g}" for v in row) for row in rows]
            atomic_write(output, "\n".join(lines) + "\n")
        if plot:
            _plot(sim.result, sampled.sensor, sim.metrics, plot)
    pd = sim.controller
    summary = {"model": s.spec["model"]["name"], "dofs": s.n_dofs, "method": args.method, "steps": n,
               "controller": {"kind": args.controller, "kp": kp, "kd": kd, "tau": controller.tau if controller else None,
                              "law": args.law, "cutoff_hz": getattr(pd, "cutoff_hz", None)},
               "polarity": args.polarity, "sensor_sign": sampled.sensor_sign,
               "peak_actuator_V": float(np.max(np.abs(sim.result.actuator))),
               "signals": {name: {"settling_s": m["settling_s"] if np.isfinite(m["settling_s"]) else None,
                                  "settled": bool(np.isfinite(m["settling_s"])), "mse": m["mse"],
                                  "peaks": m["peaks"]}
                           for name, m in sim.metrics.items()}}
    if args.json:
        json.dump(summary, sys.stdout, indent=2, default=float)
        sys.stdout.write("\n")
    else:
        print(f"{summary['model']}: {n} steps of {args.dt:g} s ({args.method}); peak actuator "
              f"{summary['peak_actuator_V']:.3g} V")
        for name, m in summary["signals"].items():
            ts = f"{m['settling_s'] * 1e3:.1f} ms" if m["settled"] else "not settled within the record"
            print(f"{name:>10s}: settling {ts}, MSE {m['mse']:.3g} (200 Hz high-passed)")
    return 0


def _plot(r, sensor, metrics, path):
    from avc.io.files import atomic_path
    from avc.plots import pyplot
    plt = pyplot()
    fig, ax = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    ax[0].plot(r.t, r.output(sensor))
    ax[0].set_ylabel("sensor (V)")
    ax[1].plot(r.t, r.output("tip") * 1e6, label="tip")
    ax[1].plot(r.t, metrics["tip"]["filtered"] * 1e6, label="tip, 200 Hz high-pass")
    ax[1].set_ylabel("tip (um)")
    ax[1].legend()
    ax[2].plot(r.t, r.actuator)
    ax[2].set_ylabel("actuator (V)")
    ax[2].set_xlabel("time (s)")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
