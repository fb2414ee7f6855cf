"""Classical beam models (thesis Section 2.2.3) as closed forms, for comparison.

Section properties are integrated over the section cells with each cell's
material, so that the same CUF section gives the Euler-Bernoulli (EBBT) and
Timoshenko (TBT) references.

References
----------
Carrera et al. (2014), ch. 3; Timoshenko and Gere; Blevins, *Formulas for
natural frequency and mode shape* (cantilever roots beta_n L).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: beta_n L of a clamped-free Euler-Bernoulli beam.
CANTILEVER_BETA_L = (1.8751040687, 4.6940911330, 7.8547574382, 10.9955407349, 14.1371683910)


@dataclass
class SectionProperties:
    area: float
    EA: float
    EI_x: float      # bending in the yz plane (deflection u_z), int E (z - zc)^2 dA
    EI_z: float      # bending in the xy plane (deflection u_x), int E (x - xc)^2 dA
    GA: float
    rhoA: float
    centroid: tuple


def section_properties(section, materials) -> SectionProperties:
    """Modulus-weighted properties of a section made of isotropic cells."""
    A = EA = GA = rhoA = Ex = Ez = 0.0
    cells = []
    for cell in section.cells:
        mat = materials[cell.material]
        if "E" not in mat.meta:
            raise ValueError(f"classical properties need isotropic materials; {mat.name!r} is not")
        pts, w = cell.quadrature(2 * cell.etype.order + 2)
        X, det, *_ = cell.map(pts)
        cells.append((mat, X, w * det))
    for mat, X, wq in cells:
        E, nu = mat.meta["E"], mat.meta["nu"]
        A += wq.sum()
        EA += E * wq.sum()
        GA += E / (2 * (1 + nu)) * wq.sum()
        rhoA += mat.rho * wq.sum()
        Ex += E * wq @ X[:, 0]
        Ez += E * wq @ X[:, 1]
    xc, zc = Ex / EA, Ez / EA
    EIx = sum(m.meta["E"] * wq @ (X[:, 1] - zc) ** 2 for m, X, wq in cells)
    EIz = sum(m.meta["E"] * wq @ (X[:, 0] - xc) ** 2 for m, X, wq in cells)
    return SectionProperties(A, EA, EIx, EIz, GA, rhoA, (xc, zc))


def cantilever_tip_deflection(P, L, EI, kGA=None):
    """Tip deflection under a tip load: P L^3 / (3 EI) (+ P L / (k G A) with Timoshenko's shear)."""
    return P * L**3 / (3 * EI) + (P * L / kGA if kGA else 0.0)


def clamped_clamped_center_deflection(P, L, EI, kGA=None):
    """Mid-span deflection of a clamped-clamped beam under a central load: P L^3 / (192 EI) (+ P L / (4 k G A))."""
    return P * L**3 / (192 * EI) + (P * L / (4 * kGA) if kGA else 0.0)


def cantilever_frequencies(n, L, EI, rhoA) -> np.ndarray:
    """First ``n`` Euler-Bernoulli bending frequencies of a cantilever, Hz."""
    bl = np.array(CANTILEVER_BETA_L[:n])
    return bl**2 / (2 * np.pi * L**2) * np.sqrt(EI / rhoA)
