"""Mode-shape pictures."""

from __future__ import annotations

import numpy as np

from avc.io.files import atomic_path
from avc.plots import pyplot


def plot_mode(structure, shape, path, title="", scale=0.2):
    """3D view of a deformed mode shape (outer lattice points, coloured by displacement).

    ``scale`` is the largest displacement as a fraction of the structure's size.
    """
    from avc.cuf.export import lattice_mesh
    plt = pyplot()
    points, _cells, smp = lattice_mesh(structure)
    U = smp.displacements(np.asarray(shape))
    mag = np.linalg.norm(U, axis=1)
    size = np.ptp(points, axis=0).max()
    k = scale * size / max(mag.max(), 1e-300)
    P = points + k * U
    fig = plt.figure(figsize=(7, 5))
    ax = fig.add_subplot(projection="3d")
    sc = ax.scatter(P[:, 0], P[:, 1], P[:, 2], c=mag / max(mag.max(), 1e-300), s=2, cmap="viridis")
    ax.scatter(points[:, 0], points[:, 1], points[:, 2], c="0.8", s=0.3, alpha=0.3)
    lo, hi = np.minimum(P.min(0), points.min(0)), np.maximum(P.max(0), points.max(0))
    mid, half = (lo + hi) / 2, (hi - lo).max() / 2
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_zlim(mid[2] - half, mid[2] + half)
    ax.view_init(elev=18, azim=-20)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(title)
    ax.set_box_aspect(None, zoom=0.85)          # room for the z label beside the colour bar
    fig.colorbar(sc, ax=ax, shrink=0.6, pad=0.12, label="|u| (normalised)")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return path
