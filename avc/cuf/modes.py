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


def _parts(sampling, shapes: np.ndarray):
    """The rigid-section parts of the shapes at the sampling points: {kind: (ux, uy, uz)}, each (npts, k),
    the remainder under ``other``; and the sampled displacements (npts, 3, k)."""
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
    for comp in parts.values():
        for j in range(3):
            rest[j] = rest[j] - comp[j]
    parts["other"] = tuple(rest)
    return parts, U


def _energies(sampling, parts):
    """(k, k) kinetic-energy matrices of every part."""
    w = sampling.weight
    return {kind: sum(np.einsum("p,pa,pb->ab", w, c, c) for c in comp) for kind, comp in parts.items()}


def energy_fractions(sampling, shapes: np.ndarray) -> np.ndarray:
    """(n_modes, 5) kinetic-energy fractions in the order of :data:`KINDS`."""
    parts, U = _parts(sampling, shapes)
    w = sampling.weight
    energies = np.column_stack([sum(np.einsum("p,pk->k", w, c ** 2) for c in parts[kind]) for kind in KINDS])
    total = np.einsum("p,pdk->k", w, U ** 2)
    return energies / np.maximum(total, 1e-300)[:, None]


def separate_degenerate(sampling, frequencies, shapes: np.ndarray, rtol: float = 1e-6) -> np.ndarray:
    """Within each group of equal frequencies (``rtol``) the modes are any orthonormal mix of the
    group's eigenspace (a square box bends about both axes at one frequency): rotate them to the mix
    whose kinds are separated: the eigenvectors of ``sum_j c_j E_j`` over the kinetic-energy matrices
    ``E_j`` of the kinds in the group (generic weights ``c_j``), an orthogonal rotation."""
    import scipy.linalg as sla
    freqs = np.asarray(frequencies, float)
    shapes = np.array(shapes, float)
    i = 0
    while i < len(freqs):
        j = i + 1
        while j < len(freqs) and abs(freqs[j] - freqs[i]) <= rtol * max(abs(freqs[i]), 1e-300):
            j += 1
        if j - i > 1:
            parts, U = _parts(sampling, shapes[:, i:j])
            E = _energies(sampling, parts)
            mix = sum(c * E[k] for c, k in zip((1.0, 0.61, 0.37, 0.23), KINDS[:4]))
            _, R = sla.eigh(mix)                    # orthogonal: the shapes stay mass-orthonormal
            shapes[:, i:j] = shapes[:, i:j] @ R
        i = j
    return shapes


def classify(structure, shapes: np.ndarray, frequencies=None):
    """Kind of each mode (list of str), its energy fractions (n_modes, 5), and the shapes, with modes of
    equal ``frequencies`` rotated within their eigenspace to separate their kinds
    (:func:`separate_degenerate`; unchanged without ``frequencies``)."""
    sampling = sample(structure, "gauss", n_beam=structure.beam.etype.n_nodes, n_cell=3)
    if frequencies is not None:
        shapes = separate_degenerate(sampling, frequencies, shapes)
    frac = energy_fractions(sampling, shapes)
    return [KINDS[i] for i in np.argmax(frac, axis=1)], frac, shapes
