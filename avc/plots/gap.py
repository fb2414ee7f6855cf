"""Figures of the gap diagnosis: FRFs, per-mode errors, the gap curve (matplotlib, Agg)."""

from __future__ import annotations

import numpy as np

from avc.io.files import atomic_path


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _save(fig, path):
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    fig.clear()


def plot_frfs(freq_hz, curves: dict, path, title=""):
    """Bode diagram of measured, nominal and corrected FRFs (``curves``: label -> complex array)."""
    plt = _pyplot()
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
    for (label, H), style in zip(curves.items(), ("k-", "C0--", "C1-")):
        ax1.semilogx(freq_hz, 20 * np.log10(np.abs(H)), style, label=label, lw=1.2)
        ax2.semilogx(freq_hz, np.degrees(np.unwrap(np.angle(H))), style, lw=1.2)
    ax1.set_ylabel("|H| (dB)")
    ax2.set_ylabel("phase (deg)")
    ax2.set_xlabel("frequency (Hz)")
    ax1.legend()
    ax1.set_title(title)
    for ax in (ax1, ax2):
        ax.grid(True, which="both", alpha=0.3)
    _save(fig, path)
    plt.close(fig)


def plot_mode_errors(labels, errors: dict, path, ylabel="frequency error (%)", title=""):
    """Grouped bars of per-mode errors (``errors``: label -> values in %)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    x = np.arange(len(labels))
    width = 0.8 / max(len(errors), 1)
    for k, (name, vals) in enumerate(errors.items()):
        ax.bar(x + (k - (len(errors) - 1) / 2) * width, vals, width, label=name)
    ax.axhline(0, color="k", lw=0.8)
    ax.set_xticks(x, labels)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend()
    ax.grid(True, axis="y", alpha=0.3)
    _save(fig, path)
    plt.close(fig)


def plot_gap_curve(steps, fit, hold, path, ylabel, title=""):
    """The gap as effects are added (forward selection): fit and held-out data."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    x = np.arange(len(steps))
    ax.plot(x, fit, "o-", label="fit data")
    if any(h is not None for h in hold):
        ax.plot(x, [np.nan if h is None else h for h in hold], "s--", label="held-out data")
    ax.set_xticks(x, steps, rotation=15, ha="right")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.set_ylim(bottom=0)
    ax.legend()
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)
