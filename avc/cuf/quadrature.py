"""Gauss quadrature rules on the interval, the square and the triangle."""

from __future__ import annotations

from functools import lru_cache

import numpy as np


@lru_cache(maxsize=None)
def gauss_1d(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre points and weights on [-1, 1]; exact to degree 2n - 1."""
    if n < 1:
        raise ValueError("a Gauss rule needs at least one point")
    x, w = np.polynomial.legendre.leggauss(n)
    x.flags.writeable = False
    w.flags.writeable = False
    return x, w


def gauss_square(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Tensor Gauss rule on [-1, 1]^2: points (n*n, 2), weights (n*n,)."""
    x, w = gauss_1d(n)
    a, b = np.meshgrid(x, x, indexing="ij")
    wa, wb = np.meshgrid(w, w, indexing="ij")
    return np.column_stack([a.ravel(), b.ravel()]), (wa * wb).ravel()


def gauss_triangle(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Collapsed (Duffy) Gauss rule on the triangle (0,0), (1,0), (0,1).

    With ``n`` points per direction the rule integrates polynomials of total
    degree ``2n - 2`` exactly (the Duffy Jacobian adds one degree).
    """
    x, w = gauss_1d(n)
    u = (x + 1) / 2
    wu = w / 2
    a, b = np.meshgrid(u, u, indexing="ij")
    wa, wb = np.meshgrid(wu, wu, indexing="ij")
    alpha = a * (1 - b)
    beta = b
    weight = wa * wb * (1 - b)
    return np.column_stack([alpha.ravel(), beta.ravel()]), weight.ravel()
