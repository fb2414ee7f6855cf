"""Cross-section expansions F_tau(x, z): Taylor (TE) and Lagrange (LE) classes.

* :class:`TaylorExpansion` of order N: the full set of monomials
  ``x^p z^q`` with ``p + q <= N``, ``(N + 1)(N + 2) / 2`` terms (thesis
  eqs. 2.29-2.32).  They are evaluated in centred, scaled coordinates
  ``((x - xc) / hx, (z - zc) / hz)``, which spans the same polynomial space
  and keeps high orders well conditioned.
* :class:`LagrangeExpansion`: each section element uses its own Lagrange
  shape functions (L3, L4, L6, L9, L16; thesis eqs. 2.36-2.39) and its nodes
  are physical points of the cross-section.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TaylorExpansion:
    """Full Taylor expansion of order ``order`` >= 1 (TE-N)."""

    order: int

    @property
    def name(self) -> str:
        return f"TE{self.order}"

    @property
    def exponents(self) -> list[tuple[int, int]]:
        """``(p, q)`` of each term ``x^p z^q``, in the thesis's order (1, x, z, x^2, xz, z^2, ...)."""
        return [(n - q, q) for n in range(self.order + 1) for q in range(n + 1)]

    @property
    def n_terms(self) -> int:
        return (self.order + 1) * (self.order + 2) // 2

    def evaluate(self, x, z, center, scale):
        """Values and physical derivatives F, dF/dx, dF/dz at points: each (npts, n_terms)."""
        xi = (np.asarray(x, float) - center[0]) / scale[0]
        ze = (np.asarray(z, float) - center[1]) / scale[1]
        exps = np.array(self.exponents)
        p, q = exps[:, 0], exps[:, 1]
        px = np.power.outer(xi, np.arange(self.order + 1))
        pz = np.power.outer(ze, np.arange(self.order + 1))
        F = px[:, p] * pz[:, q]
        Fx = np.where(p > 0, p * px[:, np.maximum(p - 1, 0)], 0.0) * pz[:, q] / scale[0]
        Fz = px[:, p] * np.where(q > 0, q * pz[:, np.maximum(q - 1, 0)], 0.0) / scale[1]
        return F, Fx, Fz

    def quadrature_degree(self) -> int:
        """Per-direction degree of F_s F_tau: 2N (exact Gauss needs N + 1 points)."""
        return 2 * self.order


@dataclass(frozen=True)
class LagrangeExpansion:
    """Lagrange expansion: the section elements' own shape functions."""

    @property
    def name(self) -> str:
        return "LE"


def parse_expansion(text: str):
    """``"TE<N>"`` (N >= 1) or ``"LE"``; ``ValueError`` otherwise."""
    text = str(text).strip().upper()
    if text == "LE":
        return LagrangeExpansion()
    m = re.fullmatch(r"TE(\d+)", text)
    if m and int(m.group(1)) >= 1:
        return TaylorExpansion(int(m.group(1)))
    raise ValueError("expected 'LE' or 'TE<N>' with N >= 1 (e.g. 'TE4')")
