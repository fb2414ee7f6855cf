"""Figure of a tolerance Monte Carlo: histograms and pairwise scatter of the first three bending modes."""

from __future__ import annotations

import numpy as np

from avc.gap.tolerance import PROTOTYPES, TABLE8_HZ


def plot_tolerance(scenarios: dict, path) -> None:
    """Top row: a histogram per mode and scenario, Table 8 rows as vertical lines.

    Bottom row: the samples in the planes (f1, f2), (f1, f3), (f2, f3) with the prototypes.
    ``scenarios`` is :attr:`avc.gap.tolerance.MonteCarlo.scenarios` (``{name: Scenario}``).
    """
    from avc.io.files import atomic_path
    from avc.plots import pyplot
    plt = pyplot()
    fig, ax = plt.subplots(2, 3, figsize=(13, 7.5))
    colours = dict(zip(scenarios, ("tab:blue", "tab:orange", "tab:green")))
    for j in range(3):
        a = ax[0, j]
        bins = np.histogram_bin_edges(np.concatenate([sc.f_hz[:, j] for sc in scenarios.values()]), 40)
        for name, sc in scenarios.items():
            a.hist(sc.f_hz[:, j], bins=bins, alpha=0.5, color=colours[name], label=name)
        for k, label in enumerate(TABLE8_HZ):
            style = "-" if label in PROTOTYPES else "--"
            a.axvline(TABLE8_HZ[label][j], color=f"C{k + 2}", ls=style, lw=1.2, label=label)
        a.set_xlabel(f"bending mode {j + 1} (Hz)")
        a.set_ylabel("samples")
    ax[0, 0].legend(fontsize=7)
    for a, (i, j) in zip(ax[1], ((0, 1), (0, 2), (1, 2))):
        for name, sc in scenarios.items():
            a.scatter(sc.f_hz[:, i], sc.f_hz[:, j], s=6, alpha=0.5, color=colours[name], label=name)
        for k, label in enumerate(TABLE8_HZ):
            hz = np.asarray(TABLE8_HZ[label])
            a.scatter(hz[i], hz[j], marker="*" if label in PROTOTYPES else "x", s=90, color=f"C{k + 2}",
                      label=label, zorder=3)
        a.set_xlabel(f"mode {i + 1} (Hz)")
        a.set_ylabel(f"mode {j + 1} (Hz)")
    ax[1, 0].legend(fontsize=7)
    fig.suptitle("Manufacturing tolerance (Table 5) against Table 8")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
