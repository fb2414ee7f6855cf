"""``avc simulate``: the full model (or its modal reduction) in the sampled PD loop (Section 3.6.3)."""

from __future__ import annotations

import json
import sys

import numpy as np

from avc.commands import count, deprecated, number, within
from avc.errors import InvalidRequestError


def register(subparsers, common):
    p = subparsers.add_parser(
        "simulate", parents=[common], help="time simulation of a model in the sampled PD loop (HHT-alpha)",
        description="Step disturbance on the actuator voltage, the sensor voltage filtered (eq. 3.15), the "
                    "PD law (eq. 3.17 or a backward difference), saturation at the op-amp rails; the full "
                    "model by HHT-alpha or its modal reduction. Writes time_s,sensor_V,tip_m,actuator_V.")
    p.add_argument("model", metavar="MODEL", help="model file (TOML) with an actuator and a sensor electrode")
    p.add_argument("--controller", choices=("none", "p", "d", "pd"), default="pd",
                   help="control law: none (open loop), p (--kp only), d (--kd only) or pd (default)")
    p.add_argument("--kp", type=within(-1e9, 1e9, "a gain (V/V)"), default=0.0, help="proportional gain (V/V)")
    p.add_argument("--kd", type=within(-1e3, 1e3, "a derivative gain (s)"), default=0.0, help="derivative gain (V s/V)")
    p.add_argument("--law", choices=("thesis", "backward"), default="thesis",
                   help="eq. 3.17 as printed (default) or the textbook backward difference")
    p.add_argument("--polarity", choices=("raw", "positive"), default="raw",
                   help="read the sensor potential as the model gives it (default) or with the sign that makes "
                        "its static gain from the actuator positive; decides the sign of the loop")
    p.add_argument("--step-volts", type=within(-1e3, 1e3, "a voltage (V)"), default=8.0, help="disturbance step on the actuator (V)")
    p.add_argument("--duration", type=number, default=0.2, help="simulated time (s)")
    p.add_argument("--dt", type=number, default=20e-6, help="sample time (s)")
    p.add_argument("--method", choices=("full", "modal"), default="full",
                   help="full: the whole model by HHT-alpha (default); modal: --modes modes with a static "
                        "correction, ZOH-exact (much faster)")
    p.add_argument("--modes", type=count, default=40, help="modes of the modal path")
    p.add_argument("--alpha", type=number, default=0.0, help="HHT alpha (0 = Newmark)")
    p.add_argument("--rayleigh", default="4.5,2.25e-6", metavar="A,B", help="Rayleigh damping (Table 11)")
    p.add_argument("-o", "--out", dest="output", metavar="CSV", help="write the records")
    deprecated(p, "--output", "-o/--out", "output")
    p.add_argument("--plot", metavar="PNG", help="plot sensor voltage and tip displacement (Figure 92)")
    p.add_argument("--json", action="store_true", help="print a JSON summary")
    p.set_defaults(func=run_simulate)


#: time of one full-order step per DOF: 6.3 ms for the 5733 DOFs of thesis_plate (docs/simulate.md)
_SECONDS_PER_DOF_STEP = 6.3e-3 / 5733


def run_simulate(args) -> int:
    from avc.cli import split_overrides
    from avc.cuf.structure import load_structure
    from avc.simulate import DiscretePD, loop_system, simulate_loop
    from avc.simulate.post import loop_metrics
    from avc.systems.plant import PiezoPlant
    from avc.commands.systems import parse_rayleigh
    from avc.io import limits
    from avc.io.files import Outputs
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
    with Outputs(inputs=[args.model]) as out:
        output = out.file(args.output, "-o", (".csv",))
        plot = out.file(args.plot, "--plot", (".png",))
        s = load_structure(args.model, split_overrides(args.overrides))
        piezo = PiezoPlant(s, rayleigh=rayleigh)
        if not piezo.part.inputs or not piezo.sensors:
            raise InvalidRequestError("the model needs an actuator and a sensor electrode", file=args.model)
        ls = loop_system(piezo, polarity=args.polarity)
        plant = ls.modal_plant(args.dt, args.modes) if args.method == "modal" else ls.plant(args.dt, args.alpha)
        pd = None if args.controller == "none" else DiscretePD(kp, kd, args.dt, args.law)
        sensor = ls.sensor
        if args.method == "full" and n * s.n_dofs * _SECONDS_PER_DOF_STEP > 60:
            print(f"avc simulate: {n:,} steps of the full model ({s.n_dofs:,} DOFs) take about "
                  f"{n * s.n_dofs * _SECONDS_PER_DOF_STEP / 60:.0f} min (--method modal is much faster)",
                  file=sys.stderr, flush=True)
        r = simulate_loop(plant, pd, n, args.step_volts, sensor=sensor, actuator=ls.actuator)
        tip = r.output("tip")
        if output:
            from avc.io.files import atomic_write
            rows = np.column_stack([r.t, r.output(sensor), tip, r.actuator])
            lines = ["time_s,sensor_V,tip_m,actuator_V"] + [",".join(f"{v:.10g}" for v in row) for row in rows]
            atomic_write(output, "\n".join(lines) + "\n")
        metrics = loop_metrics(r, signals=(sensor, "tip"))
        if plot:
            _plot(r, sensor, metrics, plot)
    summary = {"model": s.spec["model"]["name"], "dofs": s.n_dofs, "method": args.method, "steps": n,
               "controller": {"kind": args.controller, "kp": kp, "kd": kd, "law": args.law},
               "polarity": args.polarity, "sensor_sign": ls.sign,
               "peak_actuator_V": float(np.max(np.abs(r.actuator))),
               "signals": {name: {"settling_s": m["settling_s"] if np.isfinite(m["settling_s"]) else None,
                                  "settled": bool(np.isfinite(m["settling_s"])), "mse": m["mse"],
                                  "peaks": m["peaks"]}
                           for name, m in metrics.items()}}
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
