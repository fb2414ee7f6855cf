"""Bode diagram of a computed frequency response (thesis Figure 53).

References
----------
Thesis Section 3.2.1, Figure 53; eq. 2.67 (magnitude in dB).
"""

from __future__ import annotations

import numpy as np

from avc.io.files import atomic_path


def plot_bode(frd, path, title=None, resonances_hz=()):
    """Write a PNG Bode diagram (magnitude in dB, phase in degrees) of a SISO FRD.

    ``resonances_hz`` are marked by dotted vertical lines.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    f = np.asarray(frd.omega, float) / (2 * np.pi)
    H = np.asarray(frd.frdata)[0, 0]
    fig, (ax_m, ax_p) = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
    ax_m.semilogx(f, 20 * np.log10(np.abs(H)))
    ax_p.semilogx(f, np.degrees(np.unwrap(np.angle(H))))
    for fr in resonances_hz:
        for ax in (ax_m, ax_p):
            ax.axvline(fr, ls=":", color="0.5", lw=0.8)
    ax_m.set_ylabel("magnitude (dB)")
    ax_p.set_ylabel("phase (deg)")
    ax_p.set_xlabel("frequency (Hz)")
    for ax in (ax_m, ax_p):
        ax.grid(True, which="both", alpha=0.3)
    if title:
        ax_m.set_title(title)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    plt.close(fig)
    return path
