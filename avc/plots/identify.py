"""Figures of transfer-function estimation: data against fit (Bode magnitude and phase).

References
----------
Thesis Figure 62 (magnitude Bode diagram of data and estimates).
"""

from __future__ import annotations

import numpy as np

from avc.io.files import atomic_path


def plot_fit(frd, result, path, title=None):
    """Write a PNG with the measured FRF and the fitted model of ``result``.

    Parameters
    ----------
    frd : control.FrequencyResponseData
        Data that was fitted (one output; every input is drawn).
    result : avc.identify.TfestResult
        The estimate.
    path : str or Path
        Output PNG (written atomically).
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    omega = np.asarray(frd.omega, float)
    data = np.asarray(frd.frdata)[0]
    fine = np.geomspace(omega.min() if omega.min() > 0 else omega[1], omega.max(), 2000)
    fit = np.asarray(result.tf(1j * fine)).reshape(data.shape[0], -1)
    fig, (ax_m, ax_p) = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
    for i in range(data.shape[0]):
        label = "" if data.shape[0] == 1 else f" (input {i + 1})"
        ax_m.semilogx(omega / (2 * np.pi), 20 * np.log10(np.abs(data[i])), ".", ms=3,
                      label="data" + label)
        ax_m.semilogx(fine / (2 * np.pi), 20 * np.log10(np.abs(fit[i])), "-",
                      label=f"fit, {result.n_poles} poles / {result.n_zeros} zeros" + label)
        ax_p.semilogx(omega / (2 * np.pi), np.degrees(np.unwrap(np.angle(data[i]))), ".", ms=3)
        ax_p.semilogx(fine / (2 * np.pi), np.degrees(np.unwrap(np.angle(fit[i]))), "-")
    ax_m.set_ylabel("magnitude (dB)")
    ax_p.set_ylabel("phase (deg)")
    ax_p.set_xlabel("frequency (Hz)")
    fits = ", ".join(f"{f:.2f} %" for f in np.atleast_1d(result.fit_percent))
    ax_m.set_title(title or f"Fit {fits}, MSE {result.mse:.3g}")
    ax_m.legend(fontsize=8)
    for ax in (ax_m, ax_p):
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)
    return path
