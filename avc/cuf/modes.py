"""Mode classification from the mode shapes.

Each cross-section slice (a beam Gauss point) of a mode shape is split,
mass-weighted, into the rigid motions of the section about its mass
centroid -- axial (u_y), out-of-plane bending (u_z and rotation about x),
lateral bending (u_x and rotation about z), torsion (rotation about y) --
and the remainder (section distortion).  The kinetic-energy fractions of
these parts over the whole beam name the mode: ``bending`` (out-of-plane,
about x), ``lateral``, ``axial``, ``torsion`` or ``other``.
"""

from __future__ import annotations

import numpy as np

from avc.cuf.sampling import sample

KINDS = ("bending", "lateral", "axial", "torsion", "other")


def energy_fractions(sampling, shapes: np.ndarray) -> np.ndarray:
    """(n_modes, 5) kinetic-energy fractions in the order of :data:`KINDS`."""
    U = sampling.displacements(shapes)              # (npts, 3, k)
    w = sampling.weight
    s = sampling.slice_id
    ns = s.max() + 1

    def smean(v):
        num = np.zeros((ns,) + v.shape[1:])
        np.add.at(num, s, w.reshape((-1,) + (1,) * (v.ndim - 1)) * v)
        den = np.bincount(s, w, ns).reshape((ns,) + (1,) * (v.ndim - 1))
        return num / den

    x, z = sampling.xyz[:, 0], sampling.xyz[:, 2]
    xp = x - smean(x)[s]
    zp = z - smean(z)[s]
    ux, uy, uz = U[:, 0], U[:, 1], U[:, 2]
    k = U.shape[2]
    zero = np.zeros_like(ux)
    mx, my, mz = smean(ux)[s], smean(uy)[s], smean(uz)[s]
    thx = -smean(uy * zp[:, None])[s] / smean(zp ** 2)[s][:, None]
    thz = smean(uy * xp[:, None])[s] / smean(xp ** 2)[s][:, None]
    thy = smean(ux * zp[:, None] - uz * xp[:, None])[s] / smean(xp ** 2 + zp ** 2)[s][:, None]
    parts = {
        "bending": (zero, -thx * zp[:, None], mz),
        "lateral": (mx, thz * xp[:, None], zero),
        "axial": (zero, my, zero),
        "torsion": (thy * zp[:, None], zero, -thy * xp[:, None]),
    }
    rest = [ux.copy(), uy.copy(), uz.copy()]
    energies = np.zeros((k, len(KINDS)))
    for i, (kind, comp) in enumerate(parts.items()):
        energies[:, i] = sum(np.einsum("p,pk->k", w, c ** 2) for c in comp)
        for j in range(3):
            rest[j] = rest[j] - comp[j]
    energies[:, 4] = sum(np.einsum("p,pk->k", w, c ** 2) for c in rest)
    total = np.einsum("p,pdk->k", w, U ** 2)
    return energies / np.maximum(total, 1e-300)[:, None]


def classify(structure, shapes: np.ndarray):
    """Kind of each mode (list of str) and its energy fractions (n_modes, 5)."""
    sampling = sample(structure, "gauss", n_beam=structure.beam.etype.n_nodes, n_cell=3)
    frac = energy_fractions(sampling, shapes)
    return [KINDS[i] for i in np.argmax(frac, axis=1)], frac
