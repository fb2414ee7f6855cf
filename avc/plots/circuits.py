"""Figures of ngspice results (matplotlib, Agg backend, imported lazily)."""

from __future__ import annotations

import numpy as np


def _figure(nrows):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt, plt.subplots(nrows, 1, figsize=(7, 2.6 * nrows), squeeze=False)


def _save(plt, fig, path):
    from avc.io.files import atomic_path
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    plt.close(fig)


def plot_spice_result(result, node, path):
    """Transient and/or AC magnitude of ``v(node)`` from a SpiceResult, to a PNG."""
    plt, (fig, axes) = _figure(len(result.plots))
    for ax, plot in zip(axes[:, 0], result.plots):
        vec = plot[f"v({node})"]
        if plot.complex:
            ax.semilogx(plot.scale, 20 * np.log10(np.abs(vec)))
            ax.set_xlabel("frequency (Hz)")
            ax.set_ylabel(f"|v({node})| (dB)")
        else:
            ax.plot(plot.scale * 1e3, vec)
            ax.set_xlabel("time (ms)")
            ax.set_ylabel(f"v({node}) (V)")
        ax.set_title(plot.name)
        ax.grid(True, which="both", alpha=0.3)
    _save(plt, fig, path)
    return path
