"""Figures of stability analysis and control design.

References
----------
Thesis Figure 65 (Bode diagram with the stability margins), Figure 66
(sensitivity), Figure 67 (Nyquist plot with the robustness circle of every
sensitivity peak), Figure 70 (open and closed loop Bode diagrams), Figure 71
(disturbance step response and actuation).
"""

from __future__ import annotations

import numpy as np

from avc.io.files import atomic_path
from avc.plots import pyplot


def _save(fig, path):
    plt = pyplot()
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)
    return path


def plot_margins(loop, margins, sensitivity, path):
    """Bode with margins marked, ``|S|`` with its peaks, Nyquist with robustness circles.

    Parameters
    ----------
    loop : avc.analysis.LoopResponse
    margins : avc.analysis.Margins
    sensitivity : avc.analysis.SensitivityPeaks
    path : str or Path
        Output PNG (written atomically).
    """
    plt = pyplot()
    w = loop.grid(points_per_decade=200, per_resonance=301) if loop.kind != "frd" else loop.grid()
    h = loop(w)
    fig = plt.figure(figsize=(11, 7))
    ax_m = fig.add_subplot(2, 2, 1)
    ax_p = fig.add_subplot(2, 2, 3, sharex=ax_m)
    ax_s = fig.add_subplot(2, 2, 2)
    ax_n = fig.add_subplot(2, 2, 4)
    ax_m.semilogx(w, 20 * np.log10(np.abs(h)))
    ax_m.axhline(0, color="k", lw=0.6)
    ax_p.semilogx(w, np.degrees(np.unwrap(np.angle(h))))
    notes = []
    for wc, pm, dm in zip(margins.pm_frequencies, margins.phase_margins, margins.delay_margins):
        ax_m.axvline(wc, color="C3", lw=0.6, ls="--")
        notes.append(f"{wc:.5g} rad/s: PM {pm:.1f} deg, DM {dm * 1e6:.0f} us")
    for wp, gm in zip(margins.gm_frequencies, margins.gain_margins):
        ax_p.axvline(wp, color="C2", lw=0.6, ls=":")
        notes.append(f"{wp:.5g} rad/s: GM {20 * np.log10(gm):.1f} dB")
    if notes:
        ax_p.text(0.02, 0.04, "\n".join(notes[:8]), transform=ax_p.transAxes, fontsize=7,
                  va="bottom", bbox={"facecolor": "white", "alpha": 0.8, "lw": 0})
    ax_m.set_ylabel("|L| (dB)")
    ax_p.set_ylabel("phase (deg)")
    ax_p.set_xlabel("frequency (rad/s)")
    ax_m.set_title(f"GM {'inf' if np.isinf(margins.gm) else f'{margins.gm:.3g}'}, "
                   f"PM {margins.pm:.1f} deg, {'stable' if margins.stable else 'UNSTABLE'}")
    ax_s.semilogx(w, -20 * np.log10(np.abs(1 + h)), label="|S|")
    ax_s.semilogx(w, 20 * np.log10(np.abs(h / (1 + h))), label="|T|", alpha=0.7)
    for p in sensitivity.peaks:
        ax_s.plot(p.w_rad_s, p.dB, "o", ms=4, color="C3")
    ax_s.set_xlabel("frequency (rad/s)")
    ax_s.set_ylabel("dB")
    ax_s.set_title(f"Ms = {sensitivity.Ms:.3g} at {sensitivity.w_ms:.4g} rad/s "
                   f"({sensitivity.w_ms / (2 * np.pi):.4g} Hz)")
    ax_s.legend(fontsize=8)
    _nyquist(ax_n, h, sensitivity.peaks)
    for ax in (ax_m, ax_p, ax_s, ax_n):
        ax.grid(True, which="both", alpha=0.3)
    return _save(fig, path)


#: Sensitivity peaks drawn as robustness circles: at least this |S| (smaller ones are ripples, e.g.
#: far above the band where |L| is small) and at most this many, the largest first.
CIRCLE_MIN_M, CIRCLE_COUNT = 1.1, 4


def _nyquist(ax, h, peaks):
    ax.plot(h.real, h.imag, "C0", lw=0.8)
    ax.plot(h.real, -h.imag, "C0", lw=0.5, ls="--")
    t = np.linspace(0, 2 * np.pi, 200)
    shown = sorted((p for p in peaks if p.magnitude >= CIRCLE_MIN_M), key=lambda p: -p.magnitude)
    for p in shown[:CIRCLE_COUNT]:
        ax.plot(-1 + p.radius * np.cos(t), p.radius * np.sin(t), lw=0.7,
                label=f"|S| peak at {p.w_rad_s / (2 * np.pi):.4g} Hz: 1/M = {p.radius:.2f}")
    ax.plot(-1, 0, "r+", ms=10)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlim(-2.5, 1.5)
    ax.set_ylim(-2, 2)
    ax.set_xlabel("Re L")
    ax.set_ylabel("Im L")
    if len(shown) > CIRCLE_COUNT:
        ax.plot([], [], " ", label=f"{len(shown) - CIRCLE_COUNT} smaller peaks not drawn")
    if shown:
        ax.legend(fontsize=7, loc="upper right")


def plot_disturbance_response(plant, controller, path, amplitude=1.0, duration=None):
    """Output and actuator voltage for a step disturbance, open and closed loop (Figure 71)."""
    from avc.tuning.pd import PDController, disturbance_response
    plt = pyplot()
    if duration is None:
        from avc.analysis.response import LoopResponse
        poles = LoopResponse(plant).poles
        duration = 8.0 / np.min(-poles.real[poles.real < 0])
    t = np.linspace(0, duration, 20001)
    _, y0, _ = disturbance_response(plant, PDController(0.0, 0.0, tau=1.0), t, amplitude)
    _, y, u = disturbance_response(plant, controller, t, amplitude)
    fig, (ax_y, ax_u) = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
    ax_y.plot(t * 1e3, y0, lw=0.7, label="open loop")
    ax_y.plot(t * 1e3, y, lw=0.9, label=f"PD {controller.kp:.4g} + {controller.kd:.4g} s")
    ax_u.plot(t * 1e3, u, lw=0.9, color="C1")
    ax_y.set_ylabel("output (V)")
    ax_u.set_ylabel("actuation (V)")
    ax_u.set_xlabel("time (ms)")
    ax_y.legend(fontsize=8)
    for ax in (ax_y, ax_u):
        ax.grid(True, alpha=0.3)
    return _save(fig, path)


def plot_closed_loop_bode(plant, controllers, path):
    """``|G / (1 + C G)|`` for a dict ``{label: PDController}`` beside the open loop (Figure 70)."""
    from avc.analysis.response import LoopResponse
    plt = pyplot()
    g = LoopResponse(plant)
    w = g.grid()
    gw = g(w)
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.semilogx(w, 20 * np.log10(np.abs(gw)), label="open loop")
    for label, pd in controllers.items():
        ax.semilogx(w, 20 * np.log10(np.abs(gw / (1 + pd.response(w) * gw))),
                    label=label)
    ax.set_xlabel("frequency (rad/s)")
    ax.set_ylabel("|y/d| (dB)")
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    return _save(fig, path)


def plot_closed_loop_frf(w, open_loop, closed, path, title=""):
    """``|y/d|`` in dB, open loop against each controller (``closed``: ``{label: complex array}``),
    on the frequency grid ``w`` (rad/s), plotted in Hz."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.5))
    f = w / (2 * np.pi)
    ax.semilogx(f, 20 * np.log10(np.abs(open_loop)), color="k", lw=1.2, label="open loop")
    for label, h in closed.items():
        ax.semilogx(f, 20 * np.log10(np.abs(h)), lw=0.9, label=label)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("|y/d| (dB)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(True, which="both", alpha=0.3)
    return _save(fig, path)


def plot_tradeoff(curves, marks, path, title=""):
    """Worst target damping against Ms: designed curves (``{label: [(Ms, zeta)]}``) and marked
    designs (``{label: (Ms, zeta)}``)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for k, (label, curve) in enumerate(curves.items()):
        if curve:
            ms, z = zip(*sorted(curve))
            ax.plot(ms, 1e3 * np.array(z), "o-" if k == 0 else "o--", color=f"C{k}", lw=1.2, ms=4,
                    label=f"PD designed at each Ms limit: {label}")
    styles = iter(["s", "^", "D", "v", "P", "X"])
    for k, (label, (ms, z)) in enumerate(marks.items()):
        ax.plot(ms, 1e3 * z, next(styles, "o"), color=f"C{k + len(curves)}", ms=8, label=label)
    from matplotlib.ticker import NullFormatter, ScalarFormatter
    ax.set_xscale("log")
    ax.xaxis.set_major_formatter(ScalarFormatter())
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xticks([1, 1.5, 2, 3, 5, 8, 12])
    ax.set_xlabel("Ms")
    ax.set_ylabel("worst target-mode damping zeta (1e-3)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(True, which="both", alpha=0.3)
    return _save(fig, path)
