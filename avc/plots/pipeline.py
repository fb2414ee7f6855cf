"""Figures of ``avc run`` that no single-step command draws.

References
----------
Thesis Figure 71 (disturbance step response and actuation), Figure 92 (the sampled loop on the
full model), Figure 64 (RLC circuit against the transfer function).
"""

from __future__ import annotations

import numpy as np

from avc.io.files import atomic_path
from avc.plots import pyplot


def _save(plt, fig, path):
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    plt.close(fig)
    return path


def plot_step_responses(responses, path):
    """Output and actuator voltage of the reduced loop for ``{label: api.StepResponse}``."""
    plt = pyplot()
    fig, (ax_y, ax_u) = plt.subplots(2, 1, sharex=True, figsize=(7, 5.5))
    for label, r in responses.items():
        ax_y.plot(r.t * 1e3, r.y, lw=0.8, label=label)
        ax_u.plot(r.t * 1e3, r.u, lw=0.8, label=label)
    ax_y.set_ylabel("sensor (V)")
    ax_u.set_ylabel("controller output (V)")
    ax_u.set_xlabel("time (ms)")
    ax_y.legend(fontsize=8)
    for ax in (ax_y, ax_u):
        ax.grid(True, alpha=0.3)
    return _save(plt, fig, path)


def plot_simulation(sim, path, full=None):
    """Sensor, tip and actuator of the sampled loop (modal path), the full-order check over it."""
    plt = pyplot()
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(7, 7))
    runs = [(sim, "modal path", 0.8)] + ([(full, "full order", 0.8)] if full is not None else [])
    for run, label, lw in runs:
        c = run.columns()
        for ax, key, scale in zip(axes, ("sensor_V", "tip_m", "actuator_V"), (1.0, 1e6, 1.0)):
            ax.plot(c["time_s"] * 1e3, c[key] * scale, lw=lw, label=label)
    for ax, name in zip(axes, ("sensor (V)", "tip uz (um)", "actuator (V)")):
        ax.set_ylabel(name)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("time (ms)")
    return _save(plt, fig, path)


def plot_spice(check, nets, path, controllers=None, exact=None):
    """ngspice against python-control: PD and RLC AC magnitude, RLC unit-step response, and the AC
    magnitude of every other controller's circuit (``controllers``: ``{name: (f_hz, V(out))}``,
    ``exact``: ``{name: controller}`` whose delay-free ``tf`` is the python-control curve)."""
    import control

    from avc.circuits.compare import tf_response, tf_step
    plt = pyplot()
    curves = check["curves"]
    panels = [("pd", nets.pd_values.transfer_function(), "PD controller")] if "pd" in curves else []
    panels.append(("rlc_ac", nets.plant, "RLC plant"))
    fig, axes = plt.subplots(len(panels) + 2 if controllers else len(panels) + 1, 1,
                             figsize=(7, 2.7 * (len(panels) + (2 if controllers else 1))))
    for ax, (key, tf, title) in zip(axes, panels):
        f, v = curves[key]
        ax.loglog(f, np.abs(v), lw=1.5, label="ngspice")
        ax.loglog(f, np.abs(tf_response(tf, f)), "--", lw=1, label="python-control")
        ax.set_ylabel(f"|{title}|")
        ax.set_xlabel("frequency (Hz)")
    if controllers:
        ax = axes[len(panels)]
        for name, (f, v) in controllers.items():
            line, = ax.loglog(f, np.abs(v), lw=1.5, label=f"{name}: ngspice")
            ref = control.frequency_response(exact[name].tf, 2 * np.pi * np.asarray(f)).magnitude.ravel()
            ax.loglog(f, ref, "--", lw=1, color="k", label=None)
        ax.plot([], [], "--", color="k", lw=1, label="python-control")
        ax.set_ylabel("|C| of the other designs")
        ax.set_xlabel("frequency (Hz)")
    t, y = curves["rlc_step"]
    axes[-1].plot(t * 1e3, y, lw=1.5, label="ngspice")
    axes[-1].plot(t * 1e3, tf_step(nets.plant, t), "--", lw=1, label="python-control")
    axes[-1].set_ylabel("RLC unit step (V)")
    axes[-1].set_xlabel("time (ms)")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    return _save(plt, fig, path)
