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


def _zigzag(x0, x1, y, n=6, h=0.13):
    xs = np.linspace(x0, x1, 2 * n + 1)
    ys = [y] + [y + (h if k % 2 else -h) for k in range(1, 2 * n)] + [y]
    return xs, ys


def _draw(ax, item):
    kind, pts = item.kind, item.points
    style = dict(color="k", lw=1.0)
    if kind == "line":
        ax.plot(*zip(*pts), **style)
    elif kind == "dot":
        ax.plot(*pts[0], "o", color="k", ms=2.5)
    elif kind == "label":
        ax.text(*pts[0], item.text, ha=item.align, va="center", fontsize=7, color="tab:blue")
    elif kind in ("resistor", "capacitor", "inductor", "source"):
        (x0, y), (x1, _) = pts
        mid = (x0 + x1) / 2
        if kind == "resistor":
            ax.plot(*_zigzag(x0, x1, y), **style)
        elif kind == "capacitor":
            ax.plot([x0, mid - 0.06], [y, y], **style)
            ax.plot([mid + 0.06, x1], [y, y], **style)
            for xp in (mid - 0.06, mid + 0.06):
                ax.plot([xp, xp], [y - 0.22, y + 0.22], color="k", lw=1.6)
        elif kind == "inductor":
            t = np.linspace(0, np.pi, 20)
            for k in range(4):
                a = x0 + (k + 0.5) * (x1 - x0) / 4
                ax.plot(a - 0.125 * np.cos(t), y + 0.15 * np.sin(t), **style)
        else:
            ax.add_patch(_patches().Circle((mid, y), 0.28, fill=False, lw=1.0))
            ax.plot([x0, mid - 0.28], [y, y], **style)
            ax.plot([mid + 0.28, x1], [y, y], **style)
            ax.text(mid, y, "~", ha="center", va="center", fontsize=9)
        ax.text(mid, y + 0.3, item.text, ha="center", va="bottom", fontsize=6.5,
                linespacing=1.0)
    elif kind == "opamp":
        (x0, y), (x1, _) = pts
        ax.add_patch(_patches().Polygon([(x0, y + 0.65), (x0, y - 0.65), (x1, y)], closed=True,
                                        fill=False, lw=1.0))
        ax.text(x0 + 0.12, y + 0.4, "\u2212", fontsize=8, va="center")
        ax.text(x0 + 0.12, y - 0.4, "+", fontsize=8, va="center")
        ax.text((x0 + x1) / 2 - 0.1, y - 0.85, item.text, ha="center", va="top", fontsize=6.5)
    elif kind == "ground":
        x, y = pts[0]
        ax.plot([x, x], [y, y - 0.2], **style)
        for k, w in enumerate((0.22, 0.14, 0.06)):
            ax.plot([x - w, x + w], [y - 0.2 - 0.08 * k] * 2, **style)


def _patches():
    import matplotlib.patches as patches
    return patches


def plot_schematic(netlist, path, title=None, scale=0.55):
    """Schematic of ``netlist`` (:func:`avc.circuits.schematic.layout`) to a PNG.

    Every part is labelled with its deck name and value; nodes between stages carry their
    names (net labels).
    """
    from avc.circuits.schematic import extent, layout
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    items, _ = layout(netlist)
    x0, x1, y0, y1 = extent(items)
    width, height = x1 - x0 + 2.0, y1 - y0 + 2.0
    fig, ax = plt.subplots(figsize=(max(4.0, width * scale), max(2.5, height * scale)))
    for item in items:
        _draw(ax, item)
    ax.set_xlim(x0 - 1.5, x1 + 1.0)
    ax.set_ylim(y0 - 0.8, y1 + 1.0)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_title(title or netlist.implements, fontsize=8, wrap=True)
    _save(plt, fig, path)
    return path
