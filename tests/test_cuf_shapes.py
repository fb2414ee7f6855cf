"""Shape and expansion functions: interpolation properties and derivatives.

Derivatives are checked against central finite differences (tolerance 1e-6
relative to the function scale).
"""

import numpy as np
import pytest

from avc.cuf.expansions import TaylorExpansion, parse_expansion
from avc.cuf.quadrature import gauss_1d, gauss_square, gauss_triangle
from avc.cuf.shapes import BEAM_ELEMENTS, SECTION_ELEMENTS

H = 1e-6


@pytest.mark.parametrize("name", ["B2", "B3", "B4"])
def test_beam_shapes_interpolate_and_differentiate(name):
    el = BEAM_ELEMENTS[name]
    N, _ = el.shape(el.nodes)
    assert np.allclose(N, np.eye(el.n_nodes))
    xi = np.linspace(-0.9, 0.9, 7)
    N, dN = el.shape(xi)
    assert np.allclose(N.sum(axis=1), 1.0)
    fd = (el.shape(xi + H)[0] - el.shape(xi - H)[0]) / (2 * H)
    assert np.allclose(dN, fd, atol=1e-6)


@pytest.mark.parametrize("name", list(SECTION_ELEMENTS))
def test_section_shapes_interpolate_and_differentiate(name):
    el = SECTION_ELEMENTS[name]
    N, _ = el.shape(el.nodes)
    assert np.allclose(N, np.eye(el.n_nodes))
    rng = np.random.default_rng(0)
    pts = rng.uniform(-0.8, 0.8, (6, 2)) if el.kind == "quad" else rng.dirichlet([1, 1, 1], 6)[:, :2] * 0.9 + 0.03
    N, dN = el.shape(pts)
    assert np.allclose(N.sum(axis=1), 1.0)
    for d in range(2):
        e = np.zeros(2)
        e[d] = H
        fd = (el.shape(pts + e)[0] - el.shape(pts - e)[0]) / (2 * H)
        assert np.allclose(dN[..., d], fd, atol=1e-6)


@pytest.mark.parametrize("order", [1, 2, 4, 8, 11])
def test_taylor_terms_and_derivatives(order):
    te = TaylorExpansion(order)
    assert te.n_terms == (order + 1) * (order + 2) // 2 == len(te.exponents)
    assert te.exponents[:6] == [(0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2)][:te.n_terms]  # eq. 2.32
    x = np.array([0.013, -0.2, 0.31])
    z = np.array([-0.1, 0.05, 0.2])
    c, s = np.array([0.01, -0.02]), np.array([0.5, 0.25])
    F, Fx, Fz = te.evaluate(x, z, c, s)
    assert np.allclose(Fx, (te.evaluate(x + H, z, c, s)[0] - te.evaluate(x - H, z, c, s)[0]) / (2 * H), atol=1e-5)
    assert np.allclose(Fz, (te.evaluate(x, z + H, c, s)[0] - te.evaluate(x, z - H, c, s)[0]) / (2 * H), atol=1e-5)


def test_parse_expansion():
    assert parse_expansion("te8") == TaylorExpansion(8)
    assert parse_expansion("LE").name == "LE"
    for bad in ("TE0", "TE", "L9", "TE-1"):
        with pytest.raises(ValueError):
            parse_expansion(bad)


@pytest.mark.parametrize("n", [1, 3, 6, 12])
def test_gauss_rules_are_exact(n):
    x, w = gauss_1d(n)
    for deg in range(2 * n):
        assert np.isclose(w @ x**deg, (1 - (-1) ** (deg + 1)) / (deg + 1))
    p, w = gauss_square(n)
    deg = 2 * (n - 1)
    zdeg = 2 if n > 1 else 0
    assert np.isclose(w @ (p[:, 0] ** deg * p[:, 1] ** zdeg), 2 / (deg + 1) * 2 / (zdeg + 1))
    p, w = gauss_triangle(n)
    # int over the unit triangle of a^i b^j = i! j! / (i + j + 2)!
    from math import factorial
    for i, j in [(0, 0), (1, 0), (2, n - 1 if n > 1 else 0), (n - 1, n - 1)]:
        if i + j <= 2 * n - 2:
            assert np.isclose(w @ (p[:, 0] ** i * p[:, 1] ** j), factorial(i) * factorial(j) / factorial(i + j + 2))
